# deixis on one machine with Docker (a laptop): the Zenoh router and the services on the
# simulated cell (the five of the pipeline, the Foxglove view on :8765 and the ROS 2 node), each service a Zenoh client of the router. Needs a Docker engine; the
# project's CI machines have none and only check this file's structure.
#   docker compose -p deixis -f deploy/docker-compose.yml up --build
#   docker compose -p deixis -f deploy/docker-compose.yml ps   (health from each ServiceStatus)
#   curl -s http://localhost:8000/deixis/demo/workspace   (the REST plugin, port 8000)
# From the host, deixis tools join as clients of localhost:7447:
#   deixis echo 'deixis/demo/pointer/cam0/*' --set zenoh.mode=client \
#     --set 'zenoh.connect=["tcp/127.0.0.1:7447"]'
x-deixis: &deixis
  image: deixis:latest
  build:
    context: ..
    dockerfile: Dockerfile
  init: true
  restart: on-failure
  stop_grace_period: 5s
  depends_on:
    - zenohd
  networks:
    - cell
  # Your own cell file: mount it over the image's, e.g.
  #   volumes: ["./cells/my-cell.toml:/etc/deixis/cell.toml:ro"]
  # A cell file that is not there stops the service at start with its path in the log.
  environment: &environment
    DEIXIS_CELL: /etc/deixis/cell.toml
    # Docker networks carry no multicast: the router is named, scouting is off.
    DEIXIS_ZENOH__MODE: client
    DEIXIS_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
    DEIXIS_ZENOH__LISTEN: "[]"
    DEIXIS_ZENOH__MULTICAST_SCOUTING: "false"
    # Containers do not share /dev/shm: frames go over TCP.
    DEIXIS_ZENOH__SHARED_MEMORY: "false"

x-health: &health
  interval: 10s
  timeout: 8s
  retries: 3
  start_period: 60s

services:
  zenohd:
    # The same Zenoh release as the Python wheel (eclipse-zenoh 1.10).
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    volumes:
      - ./zenoh/router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "7447:7447"
      - "8000:8000"
    networks:
      - cell
    restart: unless-stopped

  camera:
    <<: *deixis
    command: ["run", "camera"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "camera"]

  pose:
    <<: *deixis
    command: ["run", "pose"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "pose"]

  pointer:
    <<: *deixis
    command: ["run", "pointer"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "pointer"]

  snap:
    <<: *deixis
    command: ["run", "snap"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "snap"]

  orchestrator:
    <<: *deixis
    command: ["run", "orchestrator"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "orchestrator"]

  # Open ws://localhost:8765 in Foxglove or Lichtblick.
  view:
    <<: *deixis
    command: ["run", "view"]
    environment:
      <<: *environment
      DEIXIS_VIEW__HOST: "0.0.0.0"
    ports:
      - "8765:8765"
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "view"]

  # A ROS 2 Jazzy machine with rmw_zenoh_cpp sees it through zenohd (its router on :7447).
  ros2:
    <<: *deixis
    command: ["run", "ros2"]
    healthcheck:
      <<: *health
      test: ["CMD", "deixis", "health", "ros2"]

networks:
  cell:
    driver: bridge
