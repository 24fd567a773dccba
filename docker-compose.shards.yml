# A sharded fleet (docs/sharding.md): two MAVLink networks, each with its own sitl-mock and its
# own daemon, joined by one Zenoh router. Each daemon flies only its own network's vehicles and
# avoids the other shard's, whose states it hears on drca/lab/shard/<id>/states; each keeps its
# telemetry and operator commands under drca/<id>/ (both networks use system ids 1 and 2).
#   docker compose -f docker-compose.shards.yml up --build
# CI checks this file statically like docker-compose.yml (tests/unit/test_compose.py); the
# same topology flies without Docker on loopback in tests/integration/test_shards.py.

name: drca-shards

x-drca-image: &drca-image
  build: .
  image: drca-gcs:local
  init: true

services:
  router:
    image: eclipse/zenoh:${ZENOH_VERSION:-1.10.2}   # keep in step with eclipse-zenoh (pyproject)
    init: true
    ports:
      - "7447:7447"
    restart: unless-stopped
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O /dev/null 'http://127.0.0.1:8000/@/*/router' || exit 1"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 5s

  sitl-west:
    <<: *drca-image
    command: ["sitl-mock", "--mission", "missions/shard_west.mission",
              "--base-port", "18570", "--gcs", "none", "--mocap", "127.0.0.1:25000", "--ideal"]
    restart: "no"

  sitl-east:
    <<: *drca-image
    command: ["sitl-mock", "--mission", "missions/shard_east.mission",
              "--base-port", "18570", "--gcs", "none", "--mocap", "127.0.0.1:25000", "--ideal"]
    restart: "no"

  daemon-west:
    <<: *drca-image
    network_mode: "service:sitl-west"      # its network's MAVLink and mocap on 127.0.0.1
    command: ["drca-gcs", "serve", "--config", "config/shard_west.toml", "--verbose",
              "--log-format", "json"]
    volumes:
      - ./logs:/app/logs
    depends_on:
      router:
        condition: service_started
      sitl-west:
        condition: service_started
    stop_signal: SIGINT
    stop_grace_period: 90s
    restart: on-failure:5
    healthcheck:
      test: ["CMD", "drca-gcs", "status", "--config", "config/shard_west.toml"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 30s

  daemon-east:
    <<: *drca-image
    network_mode: "service:sitl-east"
    command: ["drca-gcs", "serve", "--config", "config/shard_east.toml", "--verbose",
              "--log-format", "json"]
    volumes:
      - ./logs:/app/logs
    depends_on:
      router:
        condition: service_started
      sitl-east:
        condition: service_started
    stop_signal: SIGINT
    stop_grace_period: 90s
    restart: on-failure:5
    healthcheck:
      test: ["CMD", "drca-gcs", "status", "--config", "config/shard_east.toml"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 30s

  # each shard's mission, submitted to its own service once both answer: the two flows meet
  # head-on at the border (east = 0)
  mission-west:
    <<: *drca-image
    network_mode: "service:sitl-west"
    command: ["drca-gcs", "fly", "missions/shard_west.mission", "--config",
              "config/shard_west.toml"]
    depends_on:
      daemon-west:
        condition: service_healthy
      daemon-east:
        condition: service_healthy
    restart: "no"

  mission-east:
    <<: *drca-image
    network_mode: "service:sitl-east"
    command: ["drca-gcs", "fly", "missions/shard_east.mission", "--config",
              "config/shard_east.toml"]
    depends_on:
      daemon-west:
        condition: service_healthy
      daemon-east:
        condition: service_healthy
    restart: "no"
