# One image for every vaeloco service; compose picks the service by its command.
#   docker build -t vaeloco:latest .     # users: python:3.11-slim and the package indexes
#   docker/build-offline.sh              # machines without a registry: a Debian-bootstrapped
#                                        # base and the host's wheels, served on loopback
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}

# The default adds torch's CPU index: the registry's default torch wheel drags in GBs of CUDA.
# docker/build-offline.sh passes `--no-index --find-links <the host's wheelhouse on loopback>`.
ARG PIP_INDEX_ARGS="--extra-index-url https://download.pytorch.org/whl/cpu"

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MUJOCO_GL=osmesa \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin

# OSMesa renders MuJoCo off-screen; pinocchio needs the OpenMP runtime. The Debian-bootstrapped
# base has both, python:3.11-slim gets them from apt.
RUN missing=""; \
    for package in libosmesa6 libgomp1; do \
        dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "ok installed" \
            || missing="$missing $package"; \
    done; \
    if [ -n "$missing" ]; then \
        apt-get update && apt-get install -y --no-install-recommends $missing \
        && rm -rf /var/lib/apt/lists/*; \
    fi \
    && python3 -m venv /opt/venv

WORKDIR /opt/vaeloco
# Dependencies first, in their own layer: a change to the sources does not reinstall torch.
COPY docker/requirements.py pyproject.toml ./
RUN python3 requirements.py pyproject.toml > /tmp/requirements.txt \
    && pip install --quiet $PIP_INDEX_ARGS -r /tmp/requirements.txt "setuptools>=68" wheel \
    && rm /tmp/requirements.txt

COPY README.md ./
COPY shared ./shared
COPY services ./services
COPY models ./models
COPY vaeloco ./vaeloco
RUN pip install --quiet --no-deps --no-build-isolation . \
    && cd / && vaeloco --help >/dev/null \
    && python3 -c "from vaeloco.shared.model_paths import DEFAULT_MODEL; assert DEFAULT_MODEL.exists(), DEFAULT_MODEL"

WORKDIR /
STOPSIGNAL SIGTERM
CMD ["vaeloco", "--help"]
