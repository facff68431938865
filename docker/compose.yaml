# The demo in containers: the SITL and the learning ground station on one private network.
#   docker compose -f docker/compose.yaml up --build --exit-code-from gcs
# The GCS listens on UDP 14550; the SITL sends to it by service name (udpout:gcs:14550) and
# replies to what it hears. The run folder is /runs/demo in the gcs container: by default on the
# named volume `runs`; FERRY_RUNS=/abs/host/dir puts it on the host (a bind mount: the folder
# must be writable by uid 1000, the image's user). Podman: docker/run-containers.sh
# (`make containers`) builds the image and runs this file with podman-compose.
name: ferry

services:
  sitl:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: ferry:latest
    command:
      - ferry-sitl
      - serve
      - /opt/ferry/missions/single_node/world.yaml
      - --link
      - udpout:gcs:14550
      - --speedup
      - max
      - --seed
      - "1"
    depends_on:
      - gcs
    networks: [ferrynet]

  gcs:
    image: ferry:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command:
      - ferry-gcs
      - run
      - /opt/ferry/missions/single_node/mission.yaml
      - --connect
      - udpin:0.0.0.0:14550
      - --algorithm
      - transfer
      - --trials
      - "40"
      - --out
      - /runs/demo
      - --seed
      - "1"
    expose:
      - "14550/udp"
    volumes:
      - ${FERRY_RUNS:-runs}:/runs
    networks: [ferrynet]

volumes:
  runs:

networks:
  ferrynet:
