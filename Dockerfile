# c2g planning service: the serving path only (no torch, no dev extras), with the shipped model store.
# The base is pinned by digest (the multi-arch index of python:3.11-slim; a tag can move): to update it, run
# `docker buildx imagetools inspect python:3.11-slim` and replace the digest below (docs/deployment.md, "Docker").
FROM python:3.11-slim@sha256:a630a63cdb314e2d138a2fca3e375e319e8568346ffafac5b980f888630ac4f1

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    OMP_NUM_THREADS=1

RUN groupadd --gid 10001 c2g \
    && useradd --uid 10001 --gid 10001 --create-home --shell /usr/sbin/nologin c2g

# only what `pip install .` builds from: the packages (training and benchmarks too, so that c2g-train and
# c2g-bench say which extra they need) and the shipped model store, installed as package data beside service/
WORKDIR /app
COPY pyproject.toml README.md ./
COPY service ./service
COPY training ./training
COPY benchmarks ./benchmarks
COPY clients ./clients
COPY model_store ./model_store
RUN pip install --no-cache-dir .
# Compile every numba kernel (fast checker, descent, shortcutting, roadmap repair) into the image by building the
# service's start-up state once: start-up then loads them, seconds, instead of compiling for minutes. `-P` keeps
# /app's source copy off sys.path: the cache is numba's for the installed files, the ones c2g-serve runs. The cache
# folder is the service user's so numba may add to it.
ENV NUMBA_CACHE_DIR=/app/.numba-cache
RUN python -P -c "from service.app.metrics import ServiceMetrics; from service.app.settings import ServiceSettings; from service.app.state import build_state; build_state(ServiceSettings(), ServiceMetrics()).close()" \
    && chown -R 10001:10001 /app/.numba-cache

USER 10001:10001
ENV C2G_HOST=0.0.0.0 \
    C2G_PORT=8000
EXPOSE 8000

# ready = every model in the store verified against its manifest and loaded
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('C2G_PORT', '8000')}/readyz\", timeout=4)"]

CMD ["c2g-serve"]
