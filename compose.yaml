# Flyalong across several hosts: a Zenoh router and one container per service, every service a
# Zenoh client of the router. `docker compose up`, then from any host on the network:
#   FLYALONG_ZENOH_MODE=client FLYALONG_ZENOH_CONNECT=tcp/<router host>:7447 flyalong submit MISSION
# Ray's token authentication (on by default since Ray 2.61): every node of the sweeps' Ray
# cluster, and the API that joins it, share one token. Its default is for one machine only (the
# head's port is published on loopback): set FLYALONG_RAY_TOKEN (compose.secure.yaml requires
# it) before publishing the port to other hosts.
x-ray-auth: &ray-auth
  RAY_AUTH_MODE: token
  RAY_AUTH_TOKEN: ${FLYALONG_RAY_TOKEN:-flyalong-local-only}

# Planner, kinematics, collision and recorder scale: `docker compose up --scale kinematics=3`
# (each mission is still handled by one instance of each: docs/architecture.md). Their
# instance names are <hostname>-<pid>, and each container has a hostname of its own: so they
# set no `hostname`, `container_name` or host `ports` (tests/unit/top/test_compose.py checks it).
x-flyalong: &flyalong
  build: .
  image: flyalong:latest
  restart: unless-stopped
  depends_on: [router]
  environment: &client-env
    FLYALONG_ZENOH_MODE: client
    FLYALONG_ZENOH_CONNECT: tcp/router:7447
    FLYALONG_PREFIX: flyalong

services:
  router:
    build: .
    image: flyalong:latest
    restart: unless-stopped
    command: ["flyalong", "router", "--listen", "tcp/0.0.0.0:7447"]
    ports: ["7447:7447"]

  planner:
    <<: *flyalong
    command: ["flyalong", "service", "planner"]

  kinematics:
    <<: *flyalong
    command: ["flyalong", "service", "kinematics"]

  monitor:
    <<: *flyalong
    command: ["flyalong", "service", "monitor"]

  collision:
    <<: *flyalong
    command: ["flyalong", "service", "collision"]

  recorder:
    <<: *flyalong
    command: ["flyalong", "service", "recorder"]
    environment:
      <<: *client-env
      FLYALONG_RECORDINGS: /data/recordings
    volumes: ["./recordings:/data/recordings"]

  viewer:
    <<: *flyalong
    command: ["flyalong", "service", "viewer"]
    environment:
      <<: *client-env
      FLYALONG_VIEWER_HOST: 0.0.0.0
      FLYALONG_VIEWER_PORT: "8080"
    ports: ["8080:8080"]

  api:
    <<: *flyalong
    command: ["flyalong", "service", "api"]
    depends_on: [router, postgres, ray-head]
    environment:
      <<: [*client-env, *ray-auth]
      FLYALONG_API_HOST: 0.0.0.0
      FLYALONG_API_PORT: "8000"
      FLYALONG_DATABASE_URL: postgresql://flyalong:flyalong@postgres:5432/flyalong
      # Beyond this machine the API needs a token: set one (`openssl rand -hex 32`).
      FLYALONG_API_TOKEN: ${FLYALONG_API_TOKEN:?set FLYALONG_API_TOKEN for the API}
      # The recorder's folder, shared: the API serves the recordings from it.
      FLYALONG_RECORDINGS: /data/recordings
      # POST /sweeps: the runs go to the Ray cluster below (docs/sweeps.md).
      RAY_ADDRESS: ray-head:6379
    volumes: ["./recordings:/data/recordings"]
    ports: ["8000:8000"]

  # The API's database across hosts (on one machine it is SQLite in var/).
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: flyalong
      POSTGRES_PASSWORD: flyalong
      POSTGRES_DB: flyalong
    volumes: ["./var/postgres:/var/lib/postgresql/data"]

  foxglove:  # the live Foxglove view (`flyalong up --foxglove` on one machine)
    <<: *flyalong
    command: ["flyalong", "service", "foxglove"]
    environment:
      <<: *client-env
      FLYALONG_FOXGLOVE_HOST: 0.0.0.0
      FLYALONG_FOXGLOVE_PORT: "8765"
    ports: ["8765:8765"]

  # Parameter sweeps (`flyalong sweep`, POST /sweeps) run on Ray: a head (no CPUs of its own:
  # it schedules) and workers, `docker compose up --scale ray-worker=4` for more. Each run is a
  # Ray task that writes its recording into the shared recordings folder (the same path in
  # every container: on several hosts, a shared filesystem) and publishes on the bus.
  # From a host outside: RAY_ADDRESS=<head host>:6379 flyalong sweep SWEEP.yaml
  ray-head:
    <<: *flyalong
    command: ["ray", "start", "--head", "--port=6379", "--num-cpus=0", "--include-dashboard=false",
              "--block"]
    environment:
      <<: [*client-env, *ray-auth]
      FLYALONG_RECORDINGS: /data/recordings
    volumes: ["./recordings:/data/recordings"]
    ports: ["127.0.0.1:6379:6379"]

  ray-worker:
    <<: *flyalong
    command: ["ray", "start", "--address=ray-head:6379", "--block"]
    depends_on: [router, ray-head]
    environment:
      <<: [*client-env, *ray-auth]
      FLYALONG_RECORDINGS: /data/recordings
    volumes: ["./recordings:/data/recordings"]
