# A simulated session in containers: `docker compose up` (or `podman-compose up`) builds the
# image from this repository on first use (deploy/Dockerfile: the project from the build
# context, its dependencies from the package index), then open http://localhost:9090 (Rerun web
# viewer). Offline: BLIMP_WHEELHOUSE=1 installs from build/wheelhouse instead (made by
# deploy/container/wheelhouse.sh); no registry for the base image: BLIMP_BASE_IMAGE (see
# deploy/container/base-image.sh). Multicast scouting does not cross container networks, so
# every service connects to the router explicitly. The controller flies the default flight mode,
# as `blimp sim` does (`blimp param` or the controller's --flight-mode change it).
# Host ports: BLIMP_ROUTER_PORT (7447), BLIMP_WEB_PORT (9090), BLIMP_GRPC_PORT (9876); the web
# viewer's page connects the browser to the gRPC port 9876, so change that one only for tests.
# Shutdown: `docker compose down` stops in reverse dependency order (pilot, controller,
# telemetry, driver, router) with SIGTERM; each service's own exit path leaves the motors
# neutral (pilot neutral command, controller disarmed neutral MotorCommand, driver neutral).
x-blimp: &blimp
  build:
    context: .
    dockerfile: deploy/Dockerfile
    args:
      BASE_IMAGE: ${BLIMP_BASE_IMAGE:-docker.io/library/python:3.11-slim}
      WHEELHOUSE: ${BLIMP_WHEELHOUSE:-0}
  image: ${BLIMP_IMAGE:-localhost/blimp-assist:latest}
  restart: on-failure
  stop_signal: SIGTERM
  stop_grace_period: 10s
  depends_on:
    - router

x-health: &health
  interval: 10s
  timeout: 8s
  retries: 3
  start_period: 20s

services:
  router:
    <<: *blimp
    restart: unless-stopped
    depends_on: []
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]
    ports:
      - "${BLIMP_ROUTER_PORT:-7447}:7447"
    healthcheck:
      <<: *health
      test: ["CMD", "python3", "deploy/container/healthcheck.py", "router",
             "--connect", "tcp/127.0.0.1:7447"]
  driver:
    <<: *blimp
    command: ["driver", "--zenoh-mode", "client", "--connect", "tcp/router:7447", "--backend", "sim",
              "--wait-for", "controller", "--wait-for", "telemetry"]
    healthcheck:
      <<: *health
      test: ["CMD", "python3", "deploy/container/healthcheck.py", "driver"]
  controller:
    <<: *blimp
    depends_on:
      - router
      - driver
    command: ["controller", "--zenoh-mode", "client", "--connect", "tcp/router:7447"]
    healthcheck:
      <<: *health
      test: ["CMD", "python3", "deploy/container/healthcheck.py", "controller"]
  pilot:
    <<: *blimp
    depends_on:
      - router
      - controller
    command: ["pilot", "--zenoh-mode", "client", "--connect", "tcp/router:7447",
              "--input", "script:deploy/maneuvers/default.txt", "--set", "wait_for_vehicle=true"]
    healthcheck:
      <<: *health
      test: ["CMD", "python3", "deploy/container/healthcheck.py", "pilot"]
  telemetry:
    <<: *blimp
    command: ["telemetry", "--zenoh-mode", "client", "--connect", "tcp/router:7447", "--web",
              "--web-port", "9090", "--grpc-port", "9876"]
    ports:
      - "${BLIMP_WEB_PORT:-9090}:9090"
      - "${BLIMP_GRPC_PORT:-9876}:9876"
    healthcheck:
      <<: *health
      test: ["CMD", "python3", "deploy/container/healthcheck.py", "telemetry"]
