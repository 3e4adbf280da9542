# For machines without registry access (the eclipse/zenoh image cannot be fetched) and without a
# container network: the router is `vaeloco router` in the vaeloco image, and every container uses
# host networking, so all traffic stays on loopback. (Host networking cannot publish ports and an
# override cannot drop the router's `ports`, so the router is scaled to 0 and `local-router`
# takes its place.)
#   docker/build-offline.sh
#   docker-compose -f compose.yaml -f compose.offline.yaml up
# VAELOCO_PORT picks the router's port on 127.0.0.1 (default 7447), VAELOCO_FOXGLOVE_PORT the live
# view's (default 8765). The REST plugin is not there. The logins are compose.yaml's
# (./credentials, made by `vaeloco credentials make credentials`).
version: "2.4"

x-offline: &offline
  network_mode: host
  depends_on: [local-router]
  environment:
    VAELOCO_ZENOH_CONNECT: tcp/127.0.0.1:${VAELOCO_PORT:-7447}

services:
  router:
    image: vaeloco:latest  # nothing to pull
    scale: 0
  local-router:
    image: vaeloco:latest
    restart: unless-stopped
    network_mode: host
    command: ["vaeloco", "router", "--listen", "tcp/127.0.0.1:${VAELOCO_PORT:-7447}",
              "--credentials", "/credentials"]
    volumes:
      - ${VAELOCO_CREDENTIALS_DIR:-./credentials}:/credentials:ro
  recorder: *offline
  foxglove:  # publishes a port, so it cannot go on host networking: local-foxglove replaces it
    image: vaeloco:latest
    scale: 0
  local-foxglove:
    <<: *offline
    image: vaeloco:latest
    restart: unless-stopped
    command: ["vaeloco", "run", "foxglove", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--ws-port", "${VAELOCO_FOXGLOVE_PORT:-8765}"]
    environment:
      VAELOCO_ZENOH_MODE: client
      VAELOCO_ZENOH_CONNECT: tcp/127.0.0.1:${VAELOCO_PORT:-7447}
      VAELOCO_FOXGLOVE_HOST: 127.0.0.1
      VAELOCO_CREDENTIALS: /credentials
      MUJOCO_GL: osmesa
    volumes:
      - ${VAELOCO_CREDENTIALS_DIR:-./credentials}:/credentials:ro
  operator: *offline
  wbc: *offline
  planner: *offline
  monitor: *offline
  scenario: *offline
  sim: *offline
