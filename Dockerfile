# One image for every drca-gcs service of docker-compose.yml (sitl-mock, daemon, dashboard).
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY gcs gcs
COPY sitl_mock sitl_mock
COPY drca_common drca_common
RUN pip install --no-cache-dir .
COPY missions missions
COPY config config
