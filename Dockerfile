# c2g planning service: the serving path only (no torch, no dev extras), with the shipped model store.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    OMP_NUM_THREADS=1

RUN groupadd --gid 10001 c2g \
    && useradd --uid 10001 --gid 10001 --create-home --shell /usr/sbin/nologin c2g

WORKDIR /app
COPY . .
RUN pip install --no-cache-dir .

USER 10001:10001
ENV C2G_HOST=0.0.0.0 \
    C2G_PORT=8000 \
    C2G_MODEL_STORE=/app/model_store
EXPOSE 8000

# ready = every model in the store verified against its manifest and loaded
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('C2G_PORT', '8000')}/readyz\", timeout=4)"]

CMD ["c2g-serve"]
