"""End to end: the real service, ``/viewer`` in headless Chromium (Debian's package, driven by Playwright), plans
made through the page, and what it drew checked pixel by pixel. Screenshots go to each test's temporary folder."""

from __future__ import annotations

import io
import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Browser, Page, sync_playwright

from service.app.viewer.browser import PLAN_DONE_JS, VIEWPORT, find_chromium, launch_chromium, random_scene_and_plan

from .conftest import RunningServer

BACKGROUND = (243, 244, 246)  # #f3f4f6, the views' background
DESCENT_GREEN = (26, 152, 80)  # PLANNER_COLORS.c2g
KEY = "viewer-key"


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    path = find_chromium()
    if path is None:
        pytest.skip("no Chromium here: the README's test command installs Debian's chromium with "
                    "tools/install_chromium.sh, which needs root and apt-get (install it and rerun)")
    with sync_playwright() as playwright:
        browser = launch_chromium(playwright, path)
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    page.errors = []
    page.on("pageerror", lambda error: page.errors.append(str(error)))
    yield page
    context.close()


def open_viewer(page: Page, server: RunningServer, robot: str) -> None:
    page.goto(f"{server.base_url}/viewer?robot={robot}")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)


def pixels(page: Page, selector: str) -> np.ndarray:
    """The element as drawn, (H, W, 3) uint8."""
    return np.asarray(Image.open(io.BytesIO(page.locator(selector).screenshot())).convert("RGB"))


def share_near(image: np.ndarray, color: tuple[int, int, int], tolerance: int = 30) -> float:
    return float((np.abs(image.astype(int) - color).max(axis=2) <= tolerance).mean())


def test_gen3_random_scene_streams_a_plan_through_the_page(page: Page, api_server: RunningServer,
                                                            tmp_path: Path) -> None:
    open_viewer(page, api_server, "gen3")
    assert page.is_checked("#opt-stream")  # the WebSocket: the path grows as waypoints arrive
    status = random_scene_and_plan(page, seed=3)
    page.screenshot(path=tmp_path / "viewer-gen3.png")
    assert status == "success", page.inner_text("#error")
    table = page.inner_text("#result")
    assert "planner" in table and "total time" in table and "rad" in table
    assert page.inner_text("#legend").strip().startswith("c2g descent")
    drawn = pixels(page, "#scene-3d")
    assert 1 - share_near(drawn, BACKGROUND, 6) > 0.2, "the 3-D canvas is mostly background"
    assert share_near(drawn, DESCENT_GREEN) > 1e-4, "no trace in the descent's colour"
    assert page.locator("#scrub").is_enabled()
    assert not page.errors
    assert (tmp_path / "viewer-gen3.png").stat().st_size > 10_000


def test_planar2_over_http_draws_the_cost_map_and_the_path(page: Page, api_server: RunningServer,
                                                            tmp_path: Path) -> None:
    open_viewer(page, api_server, "planar2")
    page.uncheck("#opt-stream")
    status = random_scene_and_plan(page, seed=3)
    page.screenshot(path=tmp_path / "viewer-planar2.png")
    assert status in ("success", "no_path"), page.inner_text("#error")
    page.wait_for_function("document.getElementById('cost-info').textContent.includes('cells')")
    assert "9216 cells" in page.inner_text("#cost-info")
    cost_map = pixels(page, "#cost-canvas")
    colours = {tuple(c) for c in cost_map.reshape(-1, 3)[::7]}
    assert len(colours) > 50, "the cost map is not a heatmap"
    assert share_near(cost_map, (43, 43, 48), 4) > 0.01, "no C-space obstacles (FCL collisions) drawn"
    top_view = pixels(page, "#scene-2d")
    assert share_near(top_view, (176, 65, 62), 10) > 0.002, "no obstacle circles drawn"
    if status == "success":
        assert share_near(cost_map, DESCENT_GREEN, 25) + share_near(cost_map, (230, 97, 1), 25) > 1e-4
    # a click on the map moves the goal there: a quarter of the way in from the top-left corner (-π/2, π/2)
    size = min(440 - 46 - 12, 500 - 12 - 64)  # the canvas less costmap.js's MARGIN
    page.click("#cost-canvas", position={"x": 46 + size / 4, "y": 12 + size / 4})
    page.wait_for_selector("#status[data-status=ready]", timeout=30_000)
    assert json.loads(page.input_value("#goal")) == pytest.approx([-math.pi / 2, math.pi / 2], abs=0.02)
    assert pixels(page, "#cost-canvas").tobytes() != cost_map.tobytes()  # recomputed for the new goal
    assert not page.errors


def test_bad_input_shows_the_services_reason_and_the_page_keeps_working(page: Page,
                                                                         api_server: RunningServer) -> None:
    open_viewer(page, api_server, "planar2")
    page.click("#workspace-details summary")
    page.fill("#workspace-json", '{"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]}')
    page.fill("#goal", "[1.0, 2.0, 3.0]")
    page.click("#plan")
    page.wait_for_selector("#status[data-status=error]", timeout=30_000)
    assert "2 joint values" in page.inner_text("#error")
    page.fill("#goal", "[1.0, ")
    page.click("#plan")
    assert "goal is not valid JSON" in page.inner_text("#error")
    page.fill("#goal", "[2.0, -1.0]")
    page.click("#plan")
    page.wait_for_function(PLAN_DONE_JS, timeout=30_000)
    assert page.inner_text("#status") == "success"
    assert not page.errors


def test_with_an_api_key_the_page_asks_for_it_and_streams_with_it(page: Page, launch_server) -> None:
    guarded = launch_server(C2G_API_KEY=KEY)
    page.goto(f"{guarded.base_url}/viewer?robot=planar2")
    page.wait_for_selector("#status[data-status=error]", timeout=30_000)
    assert "missing or wrong API key" in page.inner_text("#error")
    page.click("#api-key-details summary")
    page.fill("#api-key", KEY)
    page.dispatch_event("#api-key", "change")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    assert random_scene_and_plan(page, seed=5) in ("success", "no_path")
    assert "API key" not in page.inner_text("#error")
    assert not page.errors


def test_a_point_cloud_workspace_is_drawn_from_the_services_points(page: Page, api_server: RunningServer) -> None:
    open_viewer(page, api_server, "planar2")
    page.click("#workspace-details summary")
    ring = [[0.7 + 0.08 * math.cos(a), 0.7 + 0.08 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 200)]
    page.fill("#workspace-json", json.dumps({"points": ring}))
    page.fill("#start", "[0.0, 0.0]")
    page.fill("#goal", "[2.0, -1.0]")
    page.uncheck("#opt-stream")
    before = share_near(pixels(page, "#scene-2d"), (176, 65, 62), 10)
    page.click("#plan")
    page.wait_for_function(PLAN_DONE_JS, timeout=30_000)
    assert page.inner_text("#status") == "success", page.inner_text("#error")
    assert before == 0.0 and share_near(pixels(page, "#scene-2d"), (176, 65, 62), 10) > 1e-4  # the ring's points
    assert not page.errors


def red_mask(image: np.ndarray) -> np.ndarray:
    """(H, W) pixels in the obstacles' red (#b0413e) under any lighting: red well above green and blue."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return (r - g > 50) & (r - b > 50)


def reddish(image: np.ndarray) -> float:
    return float(red_mask(image).mean())


def test_a_cylinder_workspace_is_drawn_as_a_cylinder(page: Page, api_server: RunningServer, tmp_path: Path) -> None:
    open_viewer(page, api_server, "arm3")
    page.click("#workspace-details summary")
    page.fill("#workspace-json", json.dumps({"cylinders": [{"center": [0.45, 0.0, 0.3], "radius": 0.06,
                                                             "height": 0.6}]}))
    page.fill("#start", "[-1.0, 1.0, 0.8]")
    page.fill("#goal", "[1.0, 1.0, 0.8]")
    page.uncheck("#opt-stream")
    before = reddish(pixels(page, "#scene-3d"))
    page.click("#plan")
    page.wait_for_function(PLAN_DONE_JS, timeout=30_000)
    page.screenshot(path=tmp_path / "viewer-cylinder.png")
    assert page.inner_text("#status") == "success", page.inner_text("#error")
    drawn = pixels(page, "#scene-3d")
    assert before < 1e-3 and reddish(drawn) > 10 * max(before, 1e-3), (before, reddish(drawn))
    rows, cols = np.nonzero(red_mask(drawn))
    assert np.ptp(rows) > 1.5 * np.ptp(cols), (np.ptp(rows), np.ptp(cols))  # upright: taller than wide on screen
    assert not page.errors
