"""The FastAPI application: ``create_app`` wires settings, start-up state, routers and error handlers."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from service import __version__
from service.app.errors import register_exception_handlers
from service.app.routers import health, robots
from service.app.settings import ServiceSettings
from service.robots import available_robot_names, load_robot

TITLE = "c2g motion planning service"


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Build the heavy state once, before the first request: every robot model."""
    app.state.robots = {name: load_robot(name) for name in available_robot_names()}
    yield


def create_app(settings: ServiceSettings | None = None) -> FastAPI:
    """A new application; ``settings`` default to the ``C2G_*`` environment."""
    app = FastAPI(
        title=TITLE,
        version=__version__,
        description="Motion planning for robot arms with cost-to-go function generating networks (c2g-HOF).",
        docs_url="/docs",
        lifespan=lifespan,
    )
    app.state.settings = settings if settings is not None else ServiceSettings()
    register_exception_handlers(app)
    app.include_router(health.router)
    app.include_router(robots.router)
    return app


app = create_app()
