"""Service settings, read from ``C2G_*`` environment variables at the edge (CLI and app factory)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

LogLevel = Literal["critical", "error", "warning", "info", "debug", "trace"]


class ServiceSettings(BaseSettings):
    """How the HTTP service is served. Every field can be set as ``C2G_<FIELD>`` (e.g. ``C2G_PORT``)."""

    model_config = SettingsConfigDict(env_prefix="C2G_", extra="ignore", frozen=True)

    host: str = Field(default="127.0.0.1", min_length=1, description="Interface to bind.")
    port: int = Field(default=8000, ge=1, le=65535, description="TCP port to listen on.")
    workers: int = Field(default=1, ge=1, description="Number of uvicorn worker processes.")
    log_level: LogLevel = Field(default="info", description="uvicorn log level.")

    @field_validator("log_level", mode="before")
    @classmethod
    def _lowercase_log_level(cls, value: object) -> object:
        return value.lower() if isinstance(value, str) else value
