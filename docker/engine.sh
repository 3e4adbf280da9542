#!/usr/bin/env bash
# Make sure a Docker engine answers on this machine (root): install Debian's docker.io,
# docker-compose and debootstrap when missing, then start dockerd without its bridge, so that
# containers use host networking only and all traffic stays on loopback.
set -euo pipefail

if docker info >/dev/null 2>&1; then
    exit 0
fi
if [ "$(id -u)" != 0 ]; then
    echo "docker/engine.sh: no Docker engine answers and this is not root: start one yourself" >&2
    exit 1
fi
missing=()
command -v dockerd >/dev/null 2>&1 || missing+=(docker.io)
command -v docker-compose >/dev/null 2>&1 || missing+=(docker-compose)
command -v debootstrap >/dev/null 2>&1 || missing+=(debootstrap)
if [ ${#missing[@]} -gt 0 ]; then
    echo "docker/engine.sh: installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# An engine that was killed leaves its pid file behind, and a new one refuses to start over it.
pid_file=/var/run/docker.pid
if [ -f "$pid_file" ] && ! kill -0 "$(cat "$pid_file")" 2>/dev/null; then
    rm -f "$pid_file"
fi
log="${DOCKERD_LOG:-/var/log/vaeloco-dockerd.log}"
echo "docker/engine.sh: starting dockerd (log: $log)"
nohup dockerd --bridge=none --iptables=false --ip6tables=false >"$log" 2>&1 &
for _ in $(seq 1 60); do
    if docker info >/dev/null 2>&1; then
        exit 0
    fi
    sleep 1
done
echo "docker/engine.sh: dockerd did not answer within 60 s; its log:" >&2
tail -20 "$log" >&2
exit 1
