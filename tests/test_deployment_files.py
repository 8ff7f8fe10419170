"""The scale-out examples, parsed and cross-checked (no container engine or cluster runs here): docker-compose.yml
with deploy/nginx.conf, and deploy/kubernetes.yaml. Every name and port one part refers to must be another's."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import yaml

from service.app.settings import ServiceSettings

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = ROOT / "docker-compose.yml"
NGINX = ROOT / "deploy" / "nginx.conf"
KUBERNETES = ROOT / "deploy" / "kubernetes.yaml"


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load(COMPOSE.read_text())["services"]


def _c2g_services(services: dict) -> dict[str, dict]:
    return {name: service for name, service in services.items() if service.get("image", "").startswith("c2g")}


def _redis_command_port(command: list[str]) -> int:
    return int(command[command.index("--port") + 1])


def test_compose_runs_two_c2g_replicas_on_one_redis(compose: dict) -> None:
    replicas = _c2g_services(compose)
    assert len(replicas) == 2
    redis_port = _redis_command_port(compose["redis"]["command"])
    assert compose["redis"]["expose"] == [str(redis_port)]
    assert str(redis_port) in compose["redis"]["healthcheck"]["test"]
    for name, service in replicas.items():
        env = service["environment"]
        settings = ServiceSettings(**{key.removeprefix("C2G_").lower(): value for key, value in env.items()})
        store = urlsplit(settings.redis_url.get_secret_value())
        assert (store.scheme, store.hostname, store.port) == ("redis", "redis", redis_port), name
        assert settings.workers >= 2 and settings.host == "0.0.0.0"
        assert service["expose"] == [str(settings.port)]
        assert service["depends_on"]["redis"]["condition"] == "service_healthy"
        assert service["build"] == "." and (ROOT / "Dockerfile").is_file()
        probe = " ".join(service["healthcheck"]["test"])
        assert f"127.0.0.1:{settings.port}/readyz" in probe, name


def test_nginx_spreads_over_the_replicas_and_passes_websockets(compose: dict) -> None:
    nginx = compose["nginx"]
    source, target, _ = nginx["volumes"][0].split(":")
    assert (ROOT / source).resolve() == NGINX and target == "/etc/nginx/nginx.conf"
    conf = NGINX.read_text()
    upstream = re.search(r"upstream c2g \{(.*?)\}", conf, re.S).group(1)
    servers = set(re.findall(r"^\s*server\s+(\S+?:\d+)", upstream, re.M))
    replicas = _c2g_services(compose)
    assert servers == {f"{name}:{service['environment']['C2G_PORT']}" for name, service in replicas.items()}
    listen = int(re.search(r"listen\s+(\d+);", conf).group(1))
    host_port, container_port = nginx["ports"][0].split(":")
    assert int(container_port) == listen and host_port == "8000"
    assert f"127.0.0.1:{listen}/readyz" in " ".join(nginx["healthcheck"]["test"])
    assert set(nginx["depends_on"]) == set(replicas)
    assert all(d["condition"] == "service_healthy" for d in nginx["depends_on"].values())
    assert "proxy_pass http://c2g;" in conf and "proxy_set_header Upgrade $http_upgrade;" in conf
    body_limit = re.search(r"client_max_body_size (\d+)m;", conf).group(1)
    assert int(body_limit) * 2**20 >= ServiceSettings().max_body_bytes


@pytest.fixture(scope="module")
def kubernetes() -> dict[tuple[str, str], dict]:
    return {(doc["kind"], doc["metadata"]["name"]): doc for doc in yaml.safe_load_all(KUBERNETES.read_text())}


def _container(deployment: dict) -> dict:
    (container,) = deployment["spec"]["template"]["spec"]["containers"]
    return container


def _port(container: dict, name_or_number: str | int) -> int:
    if isinstance(name_or_number, int):
        return name_or_number
    return next(p["containerPort"] for p in container["ports"] if p["name"] == name_or_number)


def _selects(service: dict, deployment: dict) -> bool:
    labels = deployment["spec"]["template"]["metadata"]["labels"]
    return (service["spec"]["selector"].items() <= labels.items()
            and deployment["spec"]["selector"]["matchLabels"].items() <= labels.items())


def test_kubernetes_c2g_reaches_redis_through_its_service(kubernetes: dict) -> None:
    c2g, redis = kubernetes["Deployment", "c2g"], kubernetes["Deployment", "redis"]
    assert c2g["spec"]["replicas"] >= 2
    container = _container(c2g)
    env = {item["name"]: item["value"] for item in container["env"]}
    settings = ServiceSettings(**{key.removeprefix("C2G_").lower(): value for key, value in env.items()})
    store = urlsplit(settings.redis_url.get_secret_value())
    redis_service = kubernetes["Service", store.hostname]
    assert _selects(redis_service, redis)
    (redis_port,) = redis_service["spec"]["ports"]
    assert redis_port["port"] == store.port
    redis_container = _container(redis)
    assert _port(redis_container, redis_port["targetPort"]) == _redis_command_port(redis_container["args"])
    assert str(store.port) in redis_container["readinessProbe"]["exec"]["command"]
    policy = kubernetes["NetworkPolicy", "redis-from-c2g-only"]
    assert policy["spec"]["podSelector"]["matchLabels"].items() <= redis["spec"]["template"]["metadata"][
        "labels"].items()
    allowed = policy["spec"]["ingress"][0]
    assert allowed["from"][0]["podSelector"]["matchLabels"].items() <= c2g["spec"]["template"]["metadata"][
        "labels"].items()
    assert allowed["ports"][0]["port"] == store.port


def test_kubernetes_probes_and_service_point_at_the_c2g_port(kubernetes: dict) -> None:
    c2g = kubernetes["Deployment", "c2g"]
    container = _container(c2g)
    env = {item["name"]: item["value"] for item in container["env"]}
    port = int(env["C2G_PORT"])
    assert env["C2G_HOST"] == "0.0.0.0" and int(env["C2G_WORKERS"]) >= 2
    for probe, path in (("startupProbe", "/readyz"), ("readinessProbe", "/readyz"), ("livenessProbe", "/healthz")):
        get = container[probe]["httpGet"]
        assert get["path"] == path and _port(container, get["port"]) == port, probe
    service = kubernetes["Service", "c2g"]
    assert _selects(service, c2g)
    (exposed,) = service["spec"]["ports"]
    assert _port(container, exposed["targetPort"]) == port
    annotations = c2g["spec"]["template"]["metadata"]["annotations"]
    assert annotations["prometheus.io/port"] == str(port) and annotations["prometheus.io/path"] == "/metrics"
