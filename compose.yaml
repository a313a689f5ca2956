# Flyalong across several hosts: a Zenoh router and one container per service, every service a
# Zenoh client of the router. `docker compose up`, then from any host on the network:
#   FLYALONG_ZENOH_MODE=client FLYALONG_ZENOH_CONNECT=tcp/<router host>:7447 flyalong submit MISSION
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

  foxglove:  # the live Foxglove view (`flyalong up --foxglove` on one machine)
    <<: *flyalong
    command: ["flyalong", "service", "foxglove"]
    environment:
      <<: *client-env
      FLYALONG_FOXGLOVE_HOST: 0.0.0.0
      FLYALONG_FOXGLOVE_PORT: "8765"
    ports: ["8765:8765"]
