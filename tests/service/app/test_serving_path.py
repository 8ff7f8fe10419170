"""The serving path never imports torch (docs/architecture.md, "Layers"); checked in a clean interpreter."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]

# Import the app and CLI, run the lifespan (robots, models), plan, then look for torch.
PROBE = """
import sys
from fastapi.testclient import TestClient
import service.app.cli
from service.app.main import app
with TestClient(app) as client:
    assert client.get("/robots/gen3").status_code == 200
    body = {"robot": "planar2", "workspace": {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]},
            "start": [0.0, 0.0], "goal": [2.0, -1.0], "options": {"time_parameterize": True}}
    assert client.post("/plan", json=body).json()["status"] == "success"
    assert client.get("/metrics").status_code == 200
loaded = sorted(m for m in sys.modules if m == "torch" or m.startswith("torch."))
assert not loaded, loaded
print("no torch")
"""


def test_serving_path_does_not_import_torch() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO_ROOT), env.get("PYTHONPATH")]))
    result = subprocess.run([sys.executable, "-c", PROBE], cwd=REPO_ROOT, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "no torch"
