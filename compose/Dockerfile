# One image for every co-simulation process (world-sim, uav-observer, ugv-planner,
# cosim record). Build from the repository root:
#   docker build -f compose/Dockerfile -t uav-ugv-cosim .
# (docker compose -f compose/docker-compose.yml build does the same.)
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg

WORKDIR /app
# The dependencies (pyproject.toml) are manylinux wheels or pure Python (filterpy): no
# compiler needed.
COPY pyproject.toml README.md ./
COPY protocol ./protocol
COPY world_sim ./world_sim
COPY uav_observer ./uav_observer
COPY ugv_planner ./ugv_planner
COPY compose ./compose
RUN pip install .

# Recordings go to a mounted volume; scenarios and Zenoh configs are mounted too.
WORKDIR /data
CMD ["cosim", "--help"]
