# grfsim API and worker image.  CPU by default; for GPU workers build with a CUDA base:
#   docker build -f docker/Dockerfile -t grfsim .
#   docker build -f docker/Dockerfile --build-arg BASE=nvidia/cuda:12.6.3-runtime-ubuntu24.04 -t grfsim:cuda .
# (Warp's wheel carries its own CUDA runtime pieces; the base only needs the driver libraries,
#  which the NVIDIA container toolkit mounts.)
ARG BASE=python:3.12-slim
FROM ${BASE}
ENV DEBIAN_FRONTEND=noninteractive PIP_NO_CACHE_DIR=1 PYTHONUNBUFFERED=1
RUN if ! command -v python3 >/dev/null; then \
        apt-get update && apt-get install -y --no-install-recommends python3 python3-venv && \
        rm -rf /var/lib/apt/lists/*; fi
WORKDIR /app
COPY pyproject.toml README.md ./
COPY grfsim ./grfsim
COPY service ./service
COPY examples ./examples
RUN python3 -m venv /venv && /venv/bin/pip install ".[service]"
ENV PATH=/venv/bin:$PATH GRFSIM_DATA_DIR=/data
VOLUME /data
EXPOSE 8000
# the API with its local worker pool; the compose file runs the Dask variant.  Beyond loopback
# the service needs API tokens: mount a tokens file (`name token` a line) and point
# GRFSIM_API_TOKENS_FILE at it, e.g. docker run -v $PWD/tokens:/run/tokens:ro
# -e GRFSIM_API_TOKENS_FILE=/run/tokens ...
CMD ["grfsim", "serve", "--host", "0.0.0.0", "--port", "8000"]
