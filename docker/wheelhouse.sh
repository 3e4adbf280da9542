#!/usr/bin/env bash
# Fill docker/wheelhouse/ with every wheel the image needs (torch's CPU build, vaeloco's
# dependencies from pyproject.toml, the build backend), so that `docker build` installs with
# `pip install --no-index` on a machine whose builds cannot reach a package index.
#   docker/wheelhouse.sh [PYTHON]      # the pip of PYTHON (default python3) downloads
set -euo pipefail
cd "$(dirname "$0")/.."
python="${1:-python3}"
mkdir -p docker/wheelhouse
requirements="docker/wheelhouse/requirements.txt"
"$python" docker/requirements.py > "$requirements"
"$python" -m pip download --quiet --only-binary :all: --dest docker/wheelhouse \
    -r "$requirements" "setuptools>=68" wheel
echo "docker/wheelhouse.sh: $(ls docker/wheelhouse/*.whl | wc -l) wheels," \
     "$(du -sh docker/wheelhouse | cut -f1)"
