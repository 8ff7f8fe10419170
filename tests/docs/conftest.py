"""The doc examples run against real servers, started like the API tests' (see tests/service/app/conftest.py)."""

from __future__ import annotations

import pytest

from tests.service.app.conftest import RunningServer, launch_server  # noqa: F401  (a fixture)

DOCS_API_KEY = "secret"
"""The key of the ``server=keyed`` examples (the docs start that server with ``C2G_API_KEY=secret``)."""


@pytest.fixture(scope="session")
def docs_server(launch_server) -> RunningServer:  # noqa: F811
    """Default settings, as the docs describe them (the roadmap repair on, whatever the suite sets)."""
    return launch_server(C2G_ROADMAP_REPAIR="1")


@pytest.fixture(scope="session")
def keyed_server(launch_server) -> RunningServer:  # noqa: F811
    """Default settings and an API key."""
    return launch_server(C2G_API_KEY=DOCS_API_KEY, C2G_ROADMAP_REPAIR="1")
