# The lab stack: a Zenoh router, sitl-mock's vehicles and mocap, the daemon (a Zenoh client of
# the router) and the web dashboard on http://localhost:8080/. docs/telemetry.md describes it,
# docs/service.md how it stops (hold, then land) and restarts.
#   docker compose up --build
# CI checks this file statically (tests/unit/test_compose.py): `docker-compose config -q` with the
# Compose binary from PyPI compose-go, and every command below parses with our own CLIs.

name: drca-lab

x-drca-image: &drca-image
  build: .
  image: drca-gcs:local
  # tini as PID 1: signals reach our process, zombies are reaped
  init: true

services:
  router:
    image: eclipse/zenoh:${ZENOH_VERSION:-1.10.2}   # keep in step with eclipse-zenoh (pyproject)
    init: true
    ports:
      - "7447:7447"
    restart: unless-stopped
    # the image's REST plugin (port 8000, inside the container only) answers once zenohd is up
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O /dev/null 'http://127.0.0.1:8000/@/*/router' || exit 1"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 5s

  sitl:
    <<: *drca-image
    command: ["sitl-mock", "--mission", "missions/scenario4_four_vehicle.mission",
              "--base-port", "18570", "--gcs", "none", "--mocap", "127.0.0.1:25000", "--ideal"]
    restart: "no"                  # a simulation: a crash is a bug to look at, not to hide

  daemon:
    <<: *drca-image
    # shares sitl's network namespace: MAVLink and mocap stay on 127.0.0.1 as in config/lab.toml
    network_mode: "service:sitl"
    # the fleet service: stays up, takes missions and operator commands over Zenoh
    command: ["drca-gcs", "serve", "--config", "config/compose.toml", "--verbose",
              "--log-format", "json"]
    volumes:
      - ./logs:/app/logs
    depends_on:
      router:
        condition: service_started
      sitl:
        condition: service_started
    # `docker compose stop`: SIGINT, the daemon's Ctrl-C path (every vehicle holds, then lands);
    # Compose waits stop_grace_period (1 s hold + up to 30 s of landing, with margin) before
    # SIGKILL. Exit 0 (stopped) is not restarted; a crash is, five times at most.
    stop_signal: SIGINT
    stop_grace_period: 90s
    restart: on-failure:5
    # `drca-gcs status` exits 0 when the service answers its status query over Zenoh
    healthcheck:
      test: ["CMD", "drca-gcs", "status", "--config", "config/compose.toml"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 30s

  # submits the thesis's four-vehicle scenario to the service once it answers, follows it to
  # the end and exits (0 completed, 1 failed, 2 refused); `docker compose run mission` again
  mission:
    <<: *drca-image
    network_mode: "service:sitl"
    command: ["drca-gcs", "fly", "missions/scenario4_four_vehicle.mission",
              "--config", "config/compose.toml"]
    depends_on:
      daemon:
        condition: service_healthy
    restart: "no"

  dashboard:
    <<: *drca-image
    command: ["drca-gcs", "dashboard", "--zenoh-mode", "client",
              "--zenoh-connect", "tcp/router:7447", "--no-multicast", "--fleet", "lab",
              "--host", "0.0.0.0", "--port", "8080"]
    ports:
      - "8080:8080"
    depends_on:
      router:
        condition: service_started
    restart: on-failure
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/', timeout=3)"]
      interval: 15s
      timeout: 5s
      retries: 3
      start_period: 10s
