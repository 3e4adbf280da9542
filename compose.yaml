# vaeloco over Docker: the eclipse/zenoh router and one container per service, each running the
# same `vaeloco run <service>` command that `vaeloco up` starts as a local process.
# Access control: the router checks every login and enforces the ACL (shared/zenoh_access.py);
# make the logins once, into ./credentials (mounted read-only at /credentials everywhere):
#   vaeloco credentials make credentials --mount-path /credentials
#   docker compose up --build          # ANYmal B in real time, the demo square, logs in ./runs
#   VAELOCO_ROBOT=anymal_c docker compose up          # ANYmal C
#   VAELOCO_RECIPE=paper docker compose up            # the VAE planner writes z[d] only
#   VAELOCO_TWIST_FEEDBACK_PER_S=1 docker compose up  # our deviations, read by `run planner`:
#     also VAELOCO_CADENCE_MAP=1, VAELOCO_JOINT_LEAD_S=0.015, VAELOCO_STAND_AT_ZERO_AMPLITUDE=1,
#     VAELOCO_LATENT_CUTOFF_HZ=40
#   VAELOCO_LOCKSTEP=1 docker compose up --scale scenario=0   # lockstep, no scenario
#   zenoh --config credentials/user.json5 put -k vaeloco/anymal_b/operator/gait/set -v '{"swing_s": 0.3}'
#   VAELOCO_CREDENTIALS=credentials vaeloco gait set --swing 0.3
# (No REST plugin: it would take requests from anyone, past the login and the ACL.)
#   Foxglove -> Open connection -> ws://127.0.0.1:8765 (the live view, foxglove/vaeloco.json layout)
# Without registry access: docker/build-offline.sh, then add `-f compose.offline.yaml` (see it).
# Format 2.4 so that both `docker compose` and the older `docker-compose` read it.
version: "2.4"

x-vaeloco: &vaeloco
  build: .
  image: vaeloco:latest
  restart: unless-stopped
  depends_on: [router]
  volumes: &credentials-volume
    - ${VAELOCO_CREDENTIALS_DIR:-./credentials}:/credentials:ro
  environment: &vaeloco-environment
    VAELOCO_ZENOH_MODE: client  # every container talks through the router
    VAELOCO_ZENOH_CONNECT: tcp/router:7447
    VAELOCO_CREDENTIALS: /credentials  # each service logs in as itself
    VAELOCO_LOCKSTEP: ${VAELOCO_LOCKSTEP:-}
    # the VAE planner's deviations from the paper (ours; empty: off, as on `vaeloco up`)
    VAELOCO_CADENCE_MAP: ${VAELOCO_CADENCE_MAP:-}
    VAELOCO_JOINT_LEAD_S: ${VAELOCO_JOINT_LEAD_S:-}
    VAELOCO_TWIST_FEEDBACK_PER_S: ${VAELOCO_TWIST_FEEDBACK_PER_S:-}
    VAELOCO_STAND_AT_ZERO_AMPLITUDE: ${VAELOCO_STAND_AT_ZERO_AMPLITUDE:-}
    VAELOCO_LATENT_CUTOFF_HZ: ${VAELOCO_LATENT_CUTOFF_HZ:-}
    MUJOCO_GL: osmesa

services:
  router:
    image: eclipse/zenoh:1.10.2
    restart: unless-stopped
    command: ["-c", "/credentials/router.json5"]  # the logins' dictionary and the ACL
    volumes: *credentials-volume
    ports:
      - "7447:7447"

  recorder:
    <<: *vaeloco
    command: ["vaeloco", "run", "recorder", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--out", "/runs"]
    volumes:
      - ${VAELOCO_RUNS_DIR:-./runs}:/runs
      - ${VAELOCO_CREDENTIALS_DIR:-./credentials}:/credentials:ro
    stop_grace_period: 60s  # SIGTERM writes out the backlog and finishes the MCAP file

  foxglove:  # the live view: Foxglove -> Open connection -> ws://127.0.0.1:8765
    <<: *vaeloco
    command: ["vaeloco", "run", "foxglove", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--ws-port", "${VAELOCO_FOXGLOVE_PORT:-8765}"]
    environment:
      <<: *vaeloco-environment
      VAELOCO_FOXGLOVE_HOST: 0.0.0.0  # inside the container; the port is published on loopback
    ports:
      - "127.0.0.1:${VAELOCO_FOXGLOVE_PORT:-8765}:${VAELOCO_FOXGLOVE_PORT:-8765}"

  operator:
    <<: *vaeloco
    command: ["vaeloco", "run", "operator", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--planner-mode", "vae", "--recipe", "${VAELOCO_RECIPE:-quadrature}"]

  wbc:
    <<: *vaeloco
    command: ["vaeloco", "run", "wbc", "--robot", "${VAELOCO_ROBOT:-anymal_b}"]

  planner:
    <<: *vaeloco
    command: ["vaeloco", "run", "planner", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--planner-mode", "vae", "--recipe", "${VAELOCO_RECIPE:-quadrature}"]

  monitor:
    <<: *vaeloco
    command: ["vaeloco", "run", "monitor", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--no-respond"]

  scenario:  # the demo's timed gait requests; runs once (restarting would replay them)
    <<: *vaeloco
    restart: "no"
    command: ["vaeloco", "run", "scenario", "--robot", "${VAELOCO_ROBOT:-anymal_b}", "--scenario", "square"]

  sim:
    <<: *vaeloco
    depends_on: [router, recorder, wbc, planner, scenario]
    command: ["vaeloco", "run", "sim", "--robot", "${VAELOCO_ROBOT:-anymal_b}"]
