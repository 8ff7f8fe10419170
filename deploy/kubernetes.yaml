# c2g on Kubernetes (docs/deployment.md, "Scaling out"): Redis as the shared workspace store, c2g replicas that
# share it behind one Service. Build and push the image (Dockerfile) and set `image:` below, then
#   kubectl apply -f deploy/kubernetes.yaml
# tests/test_deployment_files.py checks this wiring (no cluster runs where c2g is tested).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: redis
  labels: {app: c2g-redis}
spec:
  replicas: 1
  selector:
    matchLabels: {app: c2g-redis}
  template:
    metadata:
      labels: {app: c2g-redis}
    spec:
      containers:
        - name: redis
          image: redis:7.0-alpine
          # a cache: no persistence, bounded memory, only keys with a TTL (every c2g record has one) evicted
          args: ["--port", "6379", "--save", "", "--appendonly", "no", "--maxmemory", "1gb",
                 "--maxmemory-policy", "volatile-lru"]
          ports:
            - {name: redis, containerPort: 6379}
          readinessProbe:
            exec: {command: ["redis-cli", "-p", "6379", "ping"]}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: redis}
            periodSeconds: 10
          resources:
            requests: {cpu: 100m, memory: 1200Mi}
            limits: {memory: 1500Mi}
---
apiVersion: v1
kind: Service
metadata:
  name: redis
spec:
  selector: {app: c2g-redis}
  ports:
    - {name: redis, port: 6379, targetPort: redis}
---
# Redis has no password here: only the c2g pods may reach it (stored weights are trusted once their checksum
# matches, so keep the store private; or add a password to C2G_REDIS_URL from a Secret)
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: redis-from-c2g-only
spec:
  podSelector:
    matchLabels: {app: c2g-redis}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels: {app: c2g}
      ports:
        - {protocol: TCP, port: 6379}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: c2g
  labels: {app: c2g}
spec:
  replicas: 2
  selector:
    matchLabels: {app: c2g}
  template:
    metadata:
      labels: {app: c2g}
      annotations:  # scrape every pod: each pod's /metrics sums its own workers
        prometheus.io/scrape: "true"
        prometheus.io/port: "8000"
        prometheus.io/path: /metrics
    spec:
      containers:
        - name: c2g
          image: c2g:latest
          env:
            - {name: C2G_REDIS_URL, value: "redis://redis:6379/0"}
            - {name: C2G_WORKSPACE_TTL_S, value: "86400"}
            - {name: C2G_WORKERS, value: "2"}
            - {name: C2G_HOST, value: 0.0.0.0}
            - {name: C2G_PORT, value: "8000"}
          ports:
            - {name: http, containerPort: 8000}
          startupProbe:  # models verified and kernels loaded (about a minute on a first, uncached start)
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
            failureThreshold: 36
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
          resources:  # one core per worker
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 3Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: c2g
spec:
  selector: {app: c2g}
  ports:
    - {name: http, port: 80, targetPort: http}
