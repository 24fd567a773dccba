# One image for every drca-gcs service of docker-compose.yml (sitl-mock, daemon, dashboard).
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY gcs gcs
COPY sitl_mock sitl_mock
COPY drca_common drca_common
RUN pip install --no-cache-dir .
# Compile the numba DRCA kernels into the image's cache (~/.cache/drca-gcs/numba), so that a
# daemon start loads them in about a second instead of compiling (docs/drca.md).
RUN python -m gcs.kernels
COPY missions missions
COPY config config
