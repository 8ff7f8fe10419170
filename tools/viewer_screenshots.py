"""Screenshots of the viewer for the docs: a gen3 random scene with its planned path, and planar2's learned
cost-to-go map with the path on it, made by planning through the page against the shipped models.

    python tools/viewer_screenshots.py [--gen3-seed 3] [--planar2-seed 3] [--out docs/images]

Starts ``c2g-serve`` on a free port, drives /viewer in headless Chromium (service.app.viewer.browser), prints each
plan's status and the page's timing table, and writes viewer-gen3.png and viewer-planar2-costmap.png.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

from service.app.viewer.browser import VIEWPORT, find_chromium, launch_chromium, random_scene_and_plan

REPO_ROOT = Path(__file__).resolve().parents[1]


def start_server() -> tuple[subprocess.Popen, str]:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = {**os.environ, "C2G_PORT": str(port), "C2G_LOG_LEVEL": "warning", "OMP_NUM_THREADS": "1",
           "PYTHONPATH": str(REPO_ROOT)}
    server = subprocess.Popen([sys.executable, "-m", "service.app.cli"], cwd=REPO_ROOT, env=env)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{base}/readyz", timeout=1).status_code == 200:
                return server, base
        except httpx.TransportError:
            time.sleep(0.3)
    server.terminate()
    raise SystemExit(f"c2g-serve did not become ready at {base}")


def capture(page, base: str, robot: str, seed: int, path: Path, scrub_fraction: float) -> None:
    page.goto(f"{base}/viewer?robot={robot}")
    page.wait_for_selector("body[data-ready=true]", timeout=30_000)
    status = random_scene_and_plan(page, seed)
    page.wait_for_function("document.getElementById('play').textContent === 'Play'", timeout=30_000)
    page.evaluate("""(fraction) => {
        const scrub = document.getElementById('scrub');
        scrub.value = String(Math.round(fraction * Number(scrub.max)));
        scrub.dispatchEvent(new Event('input'));
    }""", scrub_fraction)
    time.sleep(0.5)  # a few animation frames
    page.screenshot(path=path)
    table = " · ".join(page.inner_text("#result").split("\n"))
    cost_map = page.inner_text("#cost-info") if page.is_visible("#cost-info") else ""
    print(f"{robot} seed {seed}: {status}; {table}; {cost_map} -> {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gen3-seed", type=int, default=3)
    parser.add_argument("--planar2-seed", type=int, default=3)
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "images")
    args = parser.parse_args()
    chromium = find_chromium()
    if chromium is None:
        raise SystemExit("no Chromium found: run tools/install_chromium.sh (Debian's chromium package)")
    args.out.mkdir(parents=True, exist_ok=True)
    server, base = start_server()
    try:
        with sync_playwright() as playwright:
            browser = launch_chromium(playwright, chromium)
            page = browser.new_page(viewport=VIEWPORT)
            capture(page, base, "gen3", args.gen3_seed, args.out / "viewer-gen3.png", 0.45)
            capture(page, base, "planar2", args.planar2_seed, args.out / "viewer-planar2-costmap.png", 0.5)
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=20)


if __name__ == "__main__":
    main()
