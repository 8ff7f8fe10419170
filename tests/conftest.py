"""Suite-wide settings: the roadmap repair is off (``C2G_ROADMAP_REPAIR=0``) except where a test turns it on, and the
compiled kernels are in numba's cache before the first test.

Every gen3 scene would otherwise invalidate the shipped roadmap on a background thread and every server would
compile its kernels at start-up, which costs the 2-core CI machine minutes; the repair's own tests
(tests/service/planner/test_roadmap_repair.py and the gen3 planner test) turn it on.
"""

import os

os.environ.setdefault("C2G_ROADMAP_REPAIR", "0")


def pytest_configure(config) -> None:
    """Before any test (in the xdist controller, or the only process): compile every numba kernel of the serving
    path into numba's cache, as a server's start-up would. Otherwise each test process and each server started by a
    test compiles the same kernels at once on a cold cache (a fresh clone), and a server may not be up within its
    start-up timeout."""
    if hasattr(config, "workerinput") or config.option.collectonly:
        return
    import subprocess
    import sys

    warm_up = ("from service.app.metrics import ServiceMetrics; from service.app.settings import ServiceSettings; "
               "from service.app.state import build_state; build_state(ServiceSettings(), ServiceMetrics()).close()")
    subprocess.run([sys.executable, "-c", warm_up], check=True, timeout=900)


def pytest_collection_modifyitems(config, items) -> None:
    """Tests marked ``slow_first`` (a minute or more each: the image's build in a fresh venv) run before the rest, so
    that pytest-xdist spreads the short tests over the other worker meanwhile instead of one long test finishing the
    run alone. (Marking a test of a module with costly module fixtures would build them twice.)"""
    items.sort(key=lambda item: item.get_closest_marker("slow_first") is None)  # stable: the rest keep their order
