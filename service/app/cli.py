"""``c2g-serve``: serve ``service.app.main:app`` with uvicorn, configured by ``C2G_*`` and flags."""

from __future__ import annotations

import argparse
import copy
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import uvicorn
import uvicorn.config
from pydantic import ValidationError

from service.app.model_store import ModelStoreError, load_model_store
from service.app.settings import ServiceSettings

APP_IMPORT_PATH = "service.app.main:app"
WS_FRAME_LIMIT_FACTOR = 4
MULTIPROC_ENV = "PROMETHEUS_MULTIPROC_DIR"  # service.app.metrics reads it in each worker


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Command-line overrides of the environment; an omitted flag keeps the ``C2G_*`` value."""
    parser = argparse.ArgumentParser(prog="c2g-serve", description="Run the c2g motion-planning service.")
    parser.add_argument("--host", help="interface to bind (env C2G_HOST, default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="TCP port (env C2G_PORT, default 8000)")
    parser.add_argument("--workers", type=int, help="worker processes (env C2G_WORKERS, default 1)")
    parser.add_argument("--log-level", help="uvicorn log level (env C2G_LOG_LEVEL, default info)")
    parser.add_argument("--model-store", help="model store folders joined by ':' (env C2G_MODEL_STORE, default: "
                        "the shipped model_store/); each <robot>/ folder holds robot.urdf and, once trained, the model")
    return parser.parse_args(argv)


def load_settings(args: argparse.Namespace) -> ServiceSettings:
    """ServiceSettings from the environment, with the flags that were given taking precedence."""
    overrides = {key: value for key, value in vars(args).items() if value is not None}
    return ServiceSettings(**overrides)


def prepare_metrics_dir(workers: int) -> Path | None:
    """Set up Prometheus's multi-process folder so that /metrics sums over workers: ``$PROMETHEUS_MULTIPROC_DIR``
    when set (emptied of an earlier run's files), else, for more than one worker, a new temporary folder (returned,
    for removal at exit); None when the metrics stay in-process."""
    given = os.environ.get(MULTIPROC_ENV)
    if given:
        folder = Path(given)
        folder.mkdir(parents=True, exist_ok=True)
        for stale in folder.glob("*.db"):
            stale.unlink()
        return None
    if workers <= 1:
        return None
    folder = Path(tempfile.mkdtemp(prefix="c2g-metrics-"))
    os.environ[MULTIPROC_ENV] = str(folder)
    return folder


def log_config(level: str) -> dict:
    """uvicorn's logging set-up, with the service's own loggers (``service.*``: start-up, kernels ready, store) on
    its stderr handler at ``level``, which uvicorn's set-up would leave at the root logger's WARNING."""
    config = copy.deepcopy(uvicorn.config.LOGGING_CONFIG)
    config["loggers"]["service"] = {"handlers": ["default"], "level": uvicorn.config.LOG_LEVELS[level],
                                    "propagate": False}
    return config


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of the ``c2g-serve`` console script."""
    args = parse_args(argv)
    try:
        settings = load_settings(args)
    except ValidationError as error:
        sys.exit(f"c2g-serve: invalid settings:\n{error}")
    try:  # refuse to start on a bad model before binding the port (each worker verifies again)
        load_model_store(settings.model_stores, expected=settings.expected_models)
    except ModelStoreError as error:
        sys.exit(f"c2g-serve: refusing to start: {error}")
    for key, value in vars(args).items():  # the app (in each worker) reads its settings from the environment
        if value is not None:
            os.environ[f"C2G_{key.upper()}"] = str(value)
    metrics_dir = prepare_metrics_dir(settings.workers)
    try:
        uvicorn.run(
            APP_IMPORT_PATH,
            host=settings.host,
            port=settings.port,
            workers=settings.workers,
            log_level=settings.log_level,
            access_log=settings.access_log,
            log_config=log_config(settings.log_level),
            # larger than the body limit, so that /plan/stream answers an oversized message with a 413 error
            # message and stays open; beyond this uvicorn closes the connection (1009)
            ws_max_size=WS_FRAME_LIMIT_FACTOR * settings.max_body_bytes,
        )
    finally:
        if metrics_dir is not None:
            shutil.rmtree(metrics_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
