"""The client tests run against a real server, started like the API tests' (see tests/service/app/conftest.py)."""

from __future__ import annotations

import pytest

from tests.service.app.conftest import RunningServer, launch_server  # noqa: F401  (a fixture)


@pytest.fixture(scope="session")
def client_server(launch_server) -> RunningServer:  # noqa: F811
    """A server with an API key, so every client call also proves it sends the key."""
    return launch_server(C2G_API_KEY="client-key", C2G_MAX_TIMEOUT_MS="5000")
