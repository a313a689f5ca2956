# The same deployment with the bus secured: TLS on every link, a username and password per
# process, and the router's access control (deploy/bus/router-secure.yaml). Run it on top of
# compose.yaml:
#   docker compose -f compose.yaml -f compose.secure.yaml up
# with ./secrets holding certs/{ca.pem,router.pem,router.key} and users.txt, and the service
# password in FLYALONG_SERVICE_PASSWORD (docs/security.md makes them).
x-secure-client: &secure-client
  FLYALONG_CONFIG: /etc/flyalong/bus/client-secure.yaml
  FLYALONG_ZENOH_MODE: client
  FLYALONG_ZENOH_CONNECT: tls/router:7447
  FLYALONG_ZENOH_USER: flyalong-service
  FLYALONG_ZENOH_PASSWORD: ${FLYALONG_SERVICE_PASSWORD:?set the services' bus password}
  FLYALONG_PREFIX: flyalong
x-secure-volumes: &secure-volumes
  - ./deploy/bus:/etc/flyalong/bus:ro
  - ./secrets/certs:/etc/flyalong/certs:ro

services:
  router:
    command: ["flyalong", "router", "--listen", "tls/0.0.0.0:7447"]
    environment:
      FLYALONG_CONFIG: /etc/flyalong/bus/router-secure.yaml
    volumes:
      - ./deploy/bus:/etc/flyalong/bus:ro
      - ./secrets/certs:/etc/flyalong/certs:ro
      - ./secrets/users.txt:/etc/flyalong/users.txt:ro
  planner: {environment: *secure-client, volumes: *secure-volumes}
  kinematics: {environment: *secure-client, volumes: *secure-volumes}
  monitor: {environment: *secure-client, volumes: *secure-volumes}
  collision: {environment: *secure-client, volumes: *secure-volumes}
  recorder:
    environment:
      <<: *secure-client
      FLYALONG_RECORDINGS: /data/recordings
    volumes: [./deploy/bus:/etc/flyalong/bus:ro, ./secrets/certs:/etc/flyalong/certs:ro,
              ./recordings:/data/recordings]
  viewer:
    environment:
      <<: *secure-client
      FLYALONG_VIEWER_HOST: 0.0.0.0
      FLYALONG_VIEWER_PORT: "8080"
    volumes: *secure-volumes
  api:
    environment:
      <<: *secure-client
      FLYALONG_API_HOST: 0.0.0.0
      FLYALONG_API_PORT: "8000"
      FLYALONG_DATABASE_URL: postgresql://flyalong:flyalong@postgres:5432/flyalong
      FLYALONG_API_TOKEN: ${FLYALONG_API_TOKEN:?set FLYALONG_API_TOKEN for the API}
      RAY_AUTH_TOKEN: ${FLYALONG_RAY_TOKEN:?set FLYALONG_RAY_TOKEN for the Ray cluster}
      FLYALONG_RECORDINGS: /data/recordings
    volumes: [./deploy/bus:/etc/flyalong/bus:ro, ./secrets/certs:/etc/flyalong/certs:ro,
              ./recordings:/data/recordings]
  ray-head:
    environment:
      <<: *secure-client
      FLYALONG_RECORDINGS: /data/recordings
      RAY_AUTH_TOKEN: ${FLYALONG_RAY_TOKEN:?set FLYALONG_RAY_TOKEN for the Ray cluster}
    volumes: [./deploy/bus:/etc/flyalong/bus:ro, ./secrets/certs:/etc/flyalong/certs:ro,
              ./recordings:/data/recordings]
  ray-worker:
    environment:
      <<: *secure-client
      FLYALONG_RECORDINGS: /data/recordings
      RAY_AUTH_TOKEN: ${FLYALONG_RAY_TOKEN:?set FLYALONG_RAY_TOKEN for the Ray cluster}
    volumes: [./deploy/bus:/etc/flyalong/bus:ro, ./secrets/certs:/etc/flyalong/certs:ro,
              ./recordings:/data/recordings]
  foxglove:
    environment:
      <<: *secure-client
      FLYALONG_FOXGLOVE_HOST: 0.0.0.0
      FLYALONG_FOXGLOVE_PORT: "8765"
    volumes: *secure-volumes
