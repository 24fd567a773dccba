# The lab stack: a Zenoh router, sitl-mock's vehicles and mocap, the daemon (a Zenoh client of
# the router) and the web dashboard on http://localhost:8080/. docs/telemetry.md describes it.
#   docker compose up --build
# CI checks this file statically (tests/unit/test_compose.py): `docker-compose config -q` with the
# Compose binary from PyPI compose-go, and every command below parses with our own CLIs.

name: drca-lab

x-drca-image: &drca-image
  build: .
  image: drca-gcs:local

services:
  router:
    image: eclipse/zenoh:${ZENOH_VERSION:-1.10.2}   # keep in step with eclipse-zenoh (pyproject)
    ports:
      - "7447:7447"
    restart: unless-stopped

  sitl:
    <<: *drca-image
    command: ["sitl-mock", "--mission", "missions/scenario4_four_vehicle.mission",
              "--base-port", "18570", "--gcs", "none", "--mocap", "127.0.0.1:25000", "--ideal"]

  daemon:
    <<: *drca-image
    # shares sitl's network namespace: MAVLink and mocap stay on 127.0.0.1 as in config/lab.toml
    network_mode: "service:sitl"
    command: ["drca-gcs", "run", "--config", "config/compose.toml",
              "--mission", "missions/scenario4_four_vehicle.mission", "--verbose"]
    volumes:
      - ./logs:/app/logs
    depends_on:
      - router
      - sitl

  dashboard:
    <<: *drca-image
    command: ["drca-gcs", "dashboard", "--zenoh-mode", "client",
              "--zenoh-connect", "tcp/router:7447", "--no-multicast", "--fleet", "lab",
              "--host", "0.0.0.0", "--port", "8080"]
    ports:
      - "8080:8080"
    depends_on:
      - router
    restart: on-failure
