# One image for every vaeloco service; compose picks the service by its command.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MUJOCO_GL=osmesa

RUN apt-get update \
    && apt-get install -y --no-install-recommends libosmesa6 libgl1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/vaeloco
# The CPU build of torch: the default wheel on x86_64 drags in several GB of CUDA.
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY pyproject.toml README.md ./
COPY shared ./shared
COPY services ./services
COPY vaeloco ./vaeloco
RUN pip install .

STOPSIGNAL SIGTERM
CMD ["vaeloco", "--help"]
