"""Service settings, read from ``C2G_*`` environment variables at the edge (CLI and app factory)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from service.robots import SHIPPED_MODEL_STORE, parse_stores

LogLevel = Literal["critical", "error", "warning", "info", "debug", "trace"]



class ServiceSettings(BaseSettings):
    """How the HTTP service is served. Every field can be set as ``C2G_<FIELD>`` (e.g. ``C2G_PORT``)."""

    model_config = SettingsConfigDict(env_prefix="C2G_", extra="ignore", frozen=True)

    host: str = Field(default="127.0.0.1", min_length=1, description="Interface to bind.")
    port: int = Field(default=8000, ge=1, le=65535, description="TCP port to listen on.")
    workers: int = Field(default=1, ge=1, description="Number of uvicorn worker processes (each has its own cache).")
    log_level: LogLevel = Field(default="info", description="uvicorn log level.")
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
    max_body_bytes: int = Field(default=16 * 1024 * 1024, ge=1024,
                                description="Largest request body (and WebSocket message) in bytes; beyond: 413.")
    max_timeout_ms: float = Field(default=30_000.0, gt=0, le=600_000, description="Largest accepted timeout_ms.")
    scene_copies: int = Field(default=4, ge=1, description="Plans that may run at once in one workspace (each "
                              "copy has its own FCL checker; clouds over 20,000 points plan one at a time).")
    retry_after_s: int = Field(default=1, ge=1, description="Retry-After (s) sent with 503 when every slot is busy.")
    api_key: SecretStr | None = Field(default=None, description="When set, every route but /healthz, /readyz and "
                                      "the viewer page needs 'Authorization: Bearer <key>'.")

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

    @field_validator("api_key", mode="before")
    @classmethod
    def _empty_api_key_is_none(cls, value: object) -> object:
        return None if value == "" else value
