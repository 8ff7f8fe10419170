"""Service settings, read from ``C2G_*`` environment variables at the edge (CLI and app factory)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Literal
from urllib.parse import urlsplit

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from service.planner.options import MAX_TIMEOUT_MS
from service.robots import SHIPPED_MODEL_STORE, parse_stores

LogLevel = Literal["critical", "error", "warning", "info", "debug", "trace"]
MODEL_VERSION = re.compile(r"[0-9a-f]{16}")
"""A model version as /models and /readyz report it: the first 16 hex digits of manifest.json's sha256."""
REDIS_SCHEMES = ("redis", "rediss", "unix")


class ServiceSettings(BaseSettings):
    """How the HTTP service is served. Every field can be set as ``C2G_<FIELD>`` (e.g. ``C2G_PORT``)."""

    model_config = SettingsConfigDict(env_prefix="C2G_", extra="ignore", frozen=True)

    host: str = Field(default="127.0.0.1", min_length=1, description="Interface to bind.")
    port: int = Field(default=8000, ge=1, le=65535, description="TCP port to listen on.")
    workers: int = Field(default=1, ge=1, description="Number of uvicorn worker processes (each has its own cache).")
    log_level: LogLevel = Field(default="info", description="uvicorn log level.")
    access_log: bool = Field(default=True, description="uvicorn's line per request (at log level info); the "
                             "request metrics count every request either way.")
    model_store: str = Field(default=str(SHIPPED_MODEL_STORE), min_length=1,
                             description="Model store folders joined by os.pathsep (':' on Linux): one <robot>/ "
                             "folder each with robot.urdf (optional robot.json) and, once trained, manifest.json; "
                             "the first store wins a name held twice.")
    cache_size: int = Field(default=64, ge=1, description="Workspaces kept (LRU) with their weights and checkers.")
    cache_max_points: int = Field(default=2_000_000, ge=1, description="Points the cached workspaces may hold "
                                  "together (about 1 KiB of memory each); beyond it the least recently used go.")
    max_points: int = Field(default=200_000, ge=1, le=200_000, description="Largest accepted point cloud (rows).")
    max_concurrent_plans: int = Field(default=8, ge=1, description="Plans (and encodings) running at once; "
                                      "beyond it requests get 503 with Retry-After.")
    plan_threads: int = Field(default=0, ge=0, description="Threads that run the admitted plans and encodings "
                              "(lanes); 0: one per CPU this process may use. A job that waits C2G_PLAN_SPILL_MS for "
                              "a lane starts on an extra thread (at most C2G_MAX_CONCURRENT_PLANS run at once).")
    plan_spill_ms: float = Field(default=20.0, ge=0, le=60_000, description="How long an admitted job waits for a "
                                 "lane before it starts on an extra thread (ms).")
    max_body_bytes: int = Field(default=16 * 1024 * 1024, ge=1024,
                                description="Largest request body (and WebSocket message) in bytes; beyond: 413.")
    max_timeout_ms: float = Field(default=30_000.0, gt=0, le=MAX_TIMEOUT_MS, description="Largest accepted timeout_ms "
                                  "(at most the planner's MAX_TIMEOUT_MS, 600000).")
    scene_copies: int = Field(default=4, ge=1, description="Plans that may run at once in one workspace (each "
                              "copy has its own FCL checker; clouds over 20,000 points plan one at a time).")
    retry_after_s: int = Field(default=1, ge=1, description="Retry-After (s) sent with 503 when every slot is busy "
                               "or the shared store is unreachable.")
    redis_url: SecretStr | None = Field(default=None, description="Shared workspace store, e.g. "
                                        "'redis://redis:6379/0': every worker and replica stores the workspaces it "
                                        "builds there and fetches the ids it does not hold. Unset: each worker "
                                        "keeps its own workspaces (ids are per worker).")
    workspace_ttl_s: int = Field(default=86_400, ge=1, description="How long the shared store keeps a workspace "
                                 "after its last use (s).")
    store_max_record_bytes: int = Field(default=16 * 1024 * 1024, ge=1024, description="Largest workspace record "
                                        "(points and weights, bytes) put in the shared store; larger workspaces "
                                        "stay on the worker that built them.")
    store_timeout_s: float = Field(default=0.25, gt=0, le=10, description="Socket connect and read timeout of "
                                   "each shared store call (s); after a failure the store is skipped for "
                                   "C2G_RETRY_AFTER_S.")
    api_key: SecretStr | None = Field(default=None, description="When set, every route but /healthz, /readyz and "
                                      "the viewer page needs 'Authorization: Bearer <key>'.")
    expected_models: Annotated[dict[str, str], NoDecode] = Field(
        default_factory=dict, description="Pinned model versions, 'robot:version,robot:version' (version: the 16 "
        "hex digits /models and /readyz report): start-up is refused when a pinned robot's model has another "
        "version or none; robots not named are served as found.")

    @property
    def model_stores(self) -> tuple[Path, ...]:
        """The model store folders, in order (RobotStoreError when none is given)."""
        return parse_stores(self.model_store)

    @field_validator("model_store", mode="before")
    @classmethod
    def _store_as_text(cls, value: object) -> object:
        return str(value) if isinstance(value, Path) else value

    @field_validator("log_level", mode="before")
    @classmethod
    def _lowercase_log_level(cls, value: object) -> object:
        return value.lower() if isinstance(value, str) else value

    @field_validator("api_key", "redis_url", mode="before")
    @classmethod
    def _empty_is_none(cls, value: object) -> object:
        return None if value == "" else value

    @field_validator("redis_url")
    @classmethod
    def _redis_scheme(cls, value: SecretStr | None) -> SecretStr | None:
        if value is not None and urlsplit(value.get_secret_value()).scheme not in REDIS_SCHEMES:
            raise ValueError(f"expected a Redis URL ({', '.join(f'{s}://' for s in REDIS_SCHEMES)}), e.g. "
                             f"'redis://redis:6379/0'")
        return value

    @field_validator("expected_models", mode="before")
    @classmethod
    def _parse_expected_models(cls, value: object) -> object:
        """``robot:version`` pairs joined by ',' (or a mapping) -> {robot: version}; a clear error otherwise."""
        if isinstance(value, str):
            pairs = [part.strip() for part in value.split(",") if part.strip()]
            wrong = [pair for pair in pairs if pair.count(":") != 1]
            if wrong:
                raise ValueError(f"expected 'robot:version' pairs joined by ','; got {wrong[0]!r}")
            pairs = [tuple(part.strip() for part in pair.split(":")) for pair in pairs]
            robots = [robot for robot, _ in pairs]
            twice = sorted({robot for robot in robots if robots.count(robot) > 1})
            if twice:
                raise ValueError(f"robot {twice[0]!r} is pinned more than once; expected one version per robot")
            value = dict(pairs)
        if isinstance(value, Mapping):
            pins = {str(robot).strip(): str(version).strip().lower() for robot, version in value.items()}
            for robot, version in pins.items():
                if not robot:
                    raise ValueError(f"empty robot name pinned to {version!r}; expected 'robot:version'")
                if not MODEL_VERSION.fullmatch(version):
                    raise ValueError(f"robot {robot!r}: version {version!r} is not a model version; expected the "
                                     f"16 hex digits that /models and /readyz report")
            return pins
        return value
