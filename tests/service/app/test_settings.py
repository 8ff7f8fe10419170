"""ServiceSettings from ``C2G_*``: defaults, the shipped model store, limits and the optional API key."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from service.app.settings import ServiceSettings
from service.robots import SHIPPED_MODEL_STORE

from .conftest import REPO_ROOT


@pytest.fixture(autouse=True)
def clean_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    for key in list(os.environ):
        if key.startswith("C2G_"):
            monkeypatch.delenv(key)


def test_defaults() -> None:
    settings = ServiceSettings()
    assert settings.model_stores == (SHIPPED_MODEL_STORE,) and SHIPPED_MODEL_STORE == REPO_ROOT / "model_store"
    assert (settings.cache_size, settings.max_points, settings.max_concurrent_plans) == (64, 200_000, 8)
    assert settings.max_body_bytes == 16 * 1024 * 1024
    assert settings.api_key is None
    assert (settings.plan_threads, settings.plan_spill_ms) == (0, 20.0)  # 0: one lane per available CPU


def test_environment_overrides(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setenv("C2G_MODEL_STORE", f"{tmp_path}:{tmp_path / 'second'}")
    monkeypatch.setenv("C2G_CACHE_SIZE", "3")
    monkeypatch.setenv("C2G_API_KEY", "c2g-test-secret")
    settings = ServiceSettings()
    assert settings.model_stores == (tmp_path, tmp_path / "second") and settings.cache_size == 3
    assert settings.api_key.get_secret_value() == "c2g-test-secret"
    assert "c2g-test-secret" not in repr(settings)  # the key never shows in logs


def test_an_empty_api_key_means_none(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("C2G_API_KEY", "")
    assert ServiceSettings().api_key is None


@pytest.mark.parametrize(("name", "value"), [("C2G_MAX_POINTS", "200001"), ("C2G_CACHE_SIZE", "0"),
                                             ("C2G_MAX_CONCURRENT_PLANS", "0"), ("C2G_MAX_BODY_BYTES", "10"),
                                             ("C2G_PLAN_THREADS", "-1"), ("C2G_PLAN_SPILL_MS", "-5"),
                                             ("C2G_PLAN_SPILL_MS", "nan"), ("C2G_PLAN_SPILL_MS", "60001"),
                                             ("C2G_ACCESS_LOG", "maybe")])
def test_out_of_range_values_are_refused(monkeypatch: pytest.MonkeyPatch, name: str, value: str) -> None:
    monkeypatch.setenv(name, value)
    with pytest.raises(ValidationError, match=name.removeprefix("C2G_").lower()):
        ServiceSettings()


def test_expected_models_are_pairs_of_robot_and_version(monkeypatch: pytest.MonkeyPatch) -> None:
    assert ServiceSettings().expected_models == {}
    monkeypatch.setenv("C2G_EXPECTED_MODELS", " planar2:0123456789ABCDEF, gen3:fedcba9876543210 ,")
    assert ServiceSettings().expected_models == {"planar2": "0123456789abcdef", "gen3": "fedcba9876543210"}
    monkeypatch.setenv("C2G_EXPECTED_MODELS", "")
    assert ServiceSettings().expected_models == {}
    assert ServiceSettings(expected_models={"arm3": "0123456789abcdef"}).expected_models == {
        "arm3": "0123456789abcdef"}


@pytest.mark.parametrize(("value", "message"), [
    ("planar2", "expected 'robot:version' pairs joined by ','; got 'planar2'"),
    ("planar2=0123456789abcdef", "expected 'robot:version' pairs joined by ','; got 'planar2=0123456789abcdef'"),
    ("planar2:0123:4567", "expected 'robot:version' pairs joined by ','; got 'planar2:0123:4567'"),
    ("planar2:0123456789abcde", "robot 'planar2': version '0123456789abcde' is not a model version; expected the 16 "
                                "hex digits that /models and /readyz report"),
    ("planar2:0123456789abcdeg", "version '0123456789abcdeg' is not a model version"),
    (":0123456789abcdef", "empty robot name pinned to '0123456789abcdef'"),
    ("gen3:0123456789abcdef,gen3:fedcba9876543210", "robot 'gen3' is pinned more than once"),
])
def test_malformed_expected_models_are_refused(monkeypatch: pytest.MonkeyPatch, value: str, message: str) -> None:
    monkeypatch.setenv("C2G_EXPECTED_MODELS", value)
    with pytest.raises(ValidationError, match="expected_models") as refused:
        ServiceSettings()
    assert message in str(refused.value)


def test_the_shared_store_is_off_by_default_and_takes_only_redis_urls(monkeypatch: pytest.MonkeyPatch) -> None:
    settings = ServiceSettings()
    assert settings.redis_url is None and settings.workspace_ttl_s == 86_400
    monkeypatch.setenv("C2G_REDIS_URL", "")
    assert ServiceSettings().redis_url is None  # empty = unset
    monkeypatch.setenv("C2G_REDIS_URL", "redis://:pw@redis:6379/0")
    assert "pw" not in repr(ServiceSettings())  # a password in the URL never shows in logs
    monkeypatch.setenv("C2G_REDIS_URL", "http://redis:6379")
    with pytest.raises(ValidationError, match="expected a Redis URL"):
        ServiceSettings()
    monkeypatch.setenv("C2G_REDIS_URL", "redis://redis:6379/0")
    monkeypatch.setenv("C2G_WORKSPACE_TTL_S", "0")
    with pytest.raises(ValidationError, match="workspace_ttl_s"):
        ServiceSettings()
