# c2g scaled out on one host (docs/deployment.md, "Scaling out"): Redis holds the shared workspace store, two c2g
# replicas (two workers each) share it, nginx spreads requests over them on port 8000.
#   docker compose up --build    then    curl http://127.0.0.1:8000/readyz
# tests/test_deployment_files.py checks this wiring (no container engine runs where c2g is tested).
name: c2g

x-c2g: &c2g
  build: .
  image: c2g:latest
  environment:
    C2G_REDIS_URL: redis://redis:6379/0
    C2G_WORKSPACE_TTL_S: "86400"
    C2G_WORKERS: "2"
    C2G_HOST: 0.0.0.0
    C2G_PORT: "8000"
  expose: ["8000"]
  depends_on:
    redis:
      condition: service_healthy
  healthcheck:
    test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=4)"]
    interval: 10s
    timeout: 5s
    retries: 3
    start_period: 60s
  restart: unless-stopped

services:
  redis:
    image: redis:7.0-alpine
    # a cache, not a database: no persistence (c2g stores a workspace again on its next use after a restart),
    # bounded memory, and only keys with a TTL (every c2g record has one) are evicted when it is full
    command: ["redis-server", "--port", "6379", "--save", "", "--appendonly", "no",
              "--maxmemory", "1gb", "--maxmemory-policy", "volatile-lru"]
    expose: ["6379"]
    healthcheck:
      test: ["CMD", "redis-cli", "-p", "6379", "ping"]
      interval: 5s
      timeout: 2s
      retries: 5
    restart: unless-stopped

  c2g-1: *c2g

  c2g-2: *c2g

  nginx:
    image: nginx:1.27-alpine
    ports: ["8000:8080"]
    volumes:
      - ./deploy/nginx.conf:/etc/nginx/nginx.conf:ro
    depends_on:
      c2g-1:
        condition: service_healthy
      c2g-2:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8080/readyz"]
      interval: 10s
      timeout: 5s
      retries: 3
    restart: unless-stopped
