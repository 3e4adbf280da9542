#!/usr/bin/env bash
# Build the base image from Debian's packages, for machines that reach Debian's archive but no
# image registry: debootstrap a minimal bookworm with Python, OSMesa (MuJoCo's off-screen
# renderer) and the OpenMP runtime (pinocchio), then `docker import` it.
#   docker/base-image.sh [NAME]        # default vaeloco-base:bookworm; skipped if it exists
# The Debian mirror is the one this machine's apt uses (DEBIAN_MIRROR overrides it).
set -euo pipefail

name="${1:-vaeloco-base:bookworm}"
if docker image inspect "$name" >/dev/null 2>&1; then
    echo "docker/base-image.sh: $name exists"
    exit 0
fi
mirror="${DEBIAN_MIRROR:-}"
if [ -z "$mirror" ]; then
    mirror="$(grep -h -m1 -E '^URIs:' /etc/apt/sources.list.d/*.sources 2>/dev/null | awk '{print $2}' || true)"
fi
if [ -z "$mirror" ]; then
    mirror="$(grep -h -m1 -E '^deb ' /etc/apt/sources.list 2>/dev/null | awk '{print $2}' || true)"
fi
if [ -z "$mirror" ]; then
    echo "docker/base-image.sh: no Debian mirror found in apt's sources; set DEBIAN_MIRROR" >&2
    exit 1
fi
root="$(mktemp -d)"
trap 'rm -rf "$root"' EXIT
echo "docker/base-image.sh: debootstrap bookworm from $mirror"
debootstrap --variant=minbase \
    --include=python3,python3-venv,libosmesa6,libgomp1,ca-certificates \
    bookworm "$root" "$mirror" >/dev/null
rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/*
tar -C "$root" -c . | docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["/bin/bash"]' - "$name" >/dev/null
echo "docker/base-image.sh: imported $name ($(docker image inspect -f '{{.Size}}' "$name") bytes)"
