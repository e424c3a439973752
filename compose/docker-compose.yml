# The co-simulation as containers around one Zenoh router:
#   docker compose -f compose/docker-compose.yml up --build
#   RUN=exp42 docker compose -f compose/docker-compose.yml up     # a fresh run name
#   docker compose -f compose/docker-compose.yml down             # stops the recorder cleanly
#
# Every process is a Zenoh client of the router "zenoh-router" (compose/zenoh/client.json5,
# tcp/zenoh-router:7447); the router is the official image with compose/zenoh/router.json5.
# Scenarios come from the shared ./scenarios volume; the recorder writes to ./recordings.
name: uav-ugv-cosim

x-cosim: &cosim
  build:
    context: ..
    dockerfile: compose/Dockerfile
  image: uav-ugv-cosim:latest
  init: true
  depends_on:
    - zenoh-router
  volumes:
    - ./scenarios:/scenarios:ro
    - ./zenoh:/zenoh:ro

services:
  zenoh-router:
    image: eclipse/zenoh:1.10.2
    init: true
    command: ["-c", "/zenoh/router.json5"]
    ports:
      - "7447:7447"   # processes on other hosts connect here: tcp/DOCKER_HOST:7447
    volumes:
      - ./zenoh:/zenoh:ro

  world-sim:
    <<: *cosim
    # Waits for the recorder too, so frame 0 is recorded.
    command: ["world-sim", "--scenario", "/scenarios/${SCENARIO:-paper.toml}",
              "--run", "${RUN:-compose}", "--zenoh-config", "/zenoh/client.json5",
              "--wait-for", "uav_observer,ugv_planner,recorder"]

  uav-observer:
    <<: *cosim
    command: ["uav-observer", "--scenario", "/scenarios/${SCENARIO:-paper.toml}",
              "--run", "${RUN:-compose}", "--zenoh-config", "/zenoh/client.json5"]

  ugv-planner:
    <<: *cosim
    command: ["ugv-planner", "--scenario", "/scenarios/${SCENARIO:-paper.toml}",
              "--run", "${RUN:-compose}", "--zenoh-config", "/zenoh/client.json5"]

  recorder:
    <<: *cosim
    # SIGTERM (docker compose stop/down) closes the MCAP and the tlog properly.
    command: ["cosim", "record", "--scenario", "/scenarios/${SCENARIO:-paper.toml}",
              "--run", "${RUN:-compose}", "--zenoh-config", "/zenoh/client.json5",
              "--out", "/recordings/${RUN:-compose}.mcap"]
    volumes:
      - ./scenarios:/scenarios:ro
      - ./zenoh:/zenoh:ro
      - ./recordings:/recordings
