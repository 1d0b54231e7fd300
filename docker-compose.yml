# A simulated session in containers: `docker compose up`, then open http://localhost:9090
# (Rerun web viewer). Multicast scouting does not cross Docker networks, so every service
# connects to the router explicitly.
x-blimp: &blimp
  build:
    context: .
    dockerfile: deploy/Dockerfile
  image: blimp-assist:latest
  restart: "no"
  stop_signal: SIGTERM
  stop_grace_period: 5s
  depends_on:
    - router

services:
  router:
    <<: *blimp
    depends_on: []
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]
    ports:
      - "7447:7447"
  driver:
    <<: *blimp
    command: ["driver", "--zenoh-mode", "client", "--connect", "tcp/router:7447", "--backend", "sim"]
  controller:
    <<: *blimp
    command: ["controller", "--zenoh-mode", "client", "--connect", "tcp/router:7447",
              "--flight-mode", "assist"]
  pilot:
    <<: *blimp
    command: ["pilot", "--zenoh-mode", "client", "--connect", "tcp/router:7447",
              "--input", "script:deploy/maneuvers/default.txt"]
  telemetry:
    <<: *blimp
    command: ["telemetry", "--zenoh-mode", "client", "--connect", "tcp/router:7447", "--web",
              "--web-port", "9090", "--grpc-port", "9876"]
    ports:
      - "9090:9090"
      - "9876:9876"
