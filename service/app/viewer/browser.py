"""Headless Chromium for the viewer's browser tests and its documentation screenshots (not the serving path).

Debian's ``chromium`` package, driven by Playwright's Python package (a dev extra) through ``executable_path``:
Playwright's own browser download does not work on machines without a network, and WebGL runs on SwiftShader.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = (
    "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",  # WebGL on the CPU
    "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
    "--disable-quic",  # no background connections: offline machines refuse them
)
VIEWPORT = {"width": 1400, "height": 900}
PLAN_DONE_JS = ("!['planning', 'streaming', 'loading scene']"
                ".includes(document.getElementById('status').dataset.status)")
"""True once the page's status left the in-progress states."""


def find_chromium() -> str | None:
    """The Chromium executable (Debian's /usr/bin/chromium first), or None."""
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def launch_chromium(playwright: Any, executable: str) -> Any:
    """A headless Playwright Browser on ``executable``."""
    return playwright.chromium.launch(executable_path=executable, headless=True, args=list(CHROMIUM_ARGS))


def random_scene_and_plan(page: Any, seed: int, timeout_ms: float = 30_000) -> str:
    """Through the page: load the random scene ``seed``, press Plan, wait for the outcome; the status text."""
    page.fill("#seed", str(seed))
    page.click("#random-scene")
    page.wait_for_selector("#status[data-status=ready]", timeout=timeout_ms)
    page.click("#plan")
    page.wait_for_function(PLAN_DONE_JS, timeout=timeout_ms)
    return page.inner_text("#status")
