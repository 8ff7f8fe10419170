"""clients/python installs on its own: its wheel holds the package and the ``c2g-client`` script, nothing else."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def test_the_client_builds_a_standalone_wheel(tmp_path: Path) -> None:
    source = tmp_path / "python"
    shutil.copytree(REPO_ROOT / "clients" / "python", source, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info",
                                                                                            "build"))
    result = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                             "-w", str(tmp_path / "dist"), str(source)], capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr
    (wheel,) = (tmp_path / "dist").glob("c2g_client-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
        entry_points = next(archive.read(n).decode() for n in names if n.endswith("entry_points.txt"))
        metadata = next(archive.read(n).decode() for n in names if n.endswith("METADATA"))
    modules = {n for n in names if n.endswith(".py")}
    assert {"c2g_client/__init__.py", "c2g_client/client.py", "c2g_client/cli.py", "c2g_client/bench.py"} <= modules
    assert all(n.startswith("c2g_client/") for n in modules)  # no service code: the client stands alone
    assert "c2g-client = c2g_client.cli:main" in entry_points
    requires = sorted(line.split()[1] for line in metadata.splitlines() if line.startswith("Requires-Dist:"))
    assert [r.split(">")[0] for r in requires] == ["aiohttp", "httpx", "websockets"]


def test_the_client_imports_nothing_of_the_service() -> None:
    probe = "import sys, c2g_client, c2g_client.cli; print(sorted(m for m in sys.modules if m.split('.')[0] in " \
            "('service', 'numpy', 'torch', 'onnxruntime')))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
