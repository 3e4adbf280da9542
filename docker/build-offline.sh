#!/usr/bin/env bash
# Build vaeloco:latest where no image registry and no package index can be reached from inside a
# build: the Debian-bootstrapped base (docker/base-image.sh) and the host's wheels
# (docker/wheelhouse.sh), served to the build over loopback (`docker build --network host`).
#   docker/build-offline.sh [TAG]        # default vaeloco:latest
set -euo pipefail
cd "$(dirname "$0")/.."
tag="${1:-vaeloco:latest}"
bash docker/base-image.sh vaeloco-base:bookworm
# (Re)fill the wheelhouse when it is empty or was made for other requirements than today's.
if ! ls docker/wheelhouse/*.whl >/dev/null 2>&1 \
        || ! python3 docker/requirements.py | cmp -s - docker/wheelhouse/requirements.txt; then
    bash docker/wheelhouse.sh
fi
# A fixed port keeps the build argument, and so the cached dependency layer, the same between
# builds; another one is taken only when it is busy.
port="${WHEELHOUSE_PORT:-8790}"
if ! python3 -c "import socket, sys; s = socket.socket(); s.bind(('127.0.0.1', int(sys.argv[1])))" "$port" 2>/dev/null; then
    port="$(python3 -c "import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")"
fi
python3 -m http.server --bind 127.0.0.1 --directory docker/wheelhouse "$port" >/dev/null 2>&1 &
server=$!
trap 'kill "$server" 2>/dev/null || true' EXIT
for _ in $(seq 1 50); do
    python3 -c "import urllib.request, sys; urllib.request.urlopen(sys.argv[1], timeout=1)" \
        "http://127.0.0.1:$port/" 2>/dev/null && break
    sleep 0.1
done
previous="$(docker image inspect -f '{{.Id}}' "$tag" 2>/dev/null || true)"
DOCKER_BUILDKIT=0 docker build --network host --tag "$tag" \
    --build-arg BASE_IMAGE=vaeloco-base:bookworm \
    --build-arg PIP_INDEX_ARGS="--no-index --find-links http://127.0.0.1:$port/ --trusted-host 127.0.0.1" \
    .
# The image this build replaced, now untagged, is not kept (a container still using it keeps it).
if [ -n "$previous" ] && [ "$previous" != "$(docker image inspect -f '{{.Id}}' "$tag")" ]; then
    docker image rm "$previous" >/dev/null 2>&1 || true
fi
echo "docker/build-offline.sh: $tag, $(docker image inspect -f '{{.Size}}' "$tag") bytes"
