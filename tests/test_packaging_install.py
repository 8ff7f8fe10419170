"""A non-editable install (``pip install .``, as the image does) without extras: it carries the shipped model store
as package data, and ``c2g-train`` / ``c2g-bench`` name the extra they need instead of ending in a traceback. (That
``c2g-serve`` serves the shipped models from such an install is tests/test_dockerfile.py's start-up test: one
fresh install compiles the numba kernels, not two.)

The install goes into a fresh venv that sees this environment's packages through a .pth (no network here), with
the optional modules of the ``train`` extra hidden (``sys.modules[name] = None``), as an install without it has them
(the ``bench`` extra's matplotlib comes with toppra, a base dependency).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sysconfig
import venv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "service", "training", "benchmarks", "clients", "model_store")
EXTRA_MODULES = ("torch", "h5py", "onnx", "ray")
"""What the train extra brings (pyproject.toml); hidden in the venv. The bench extra's matplotlib is not among them:
toppra, a base dependency (time parameterisation, imported at start-up), requires it, so every install has it."""


@dataclass(frozen=True)
class Install:
    python: Path
    venv: Path
    elsewhere: Path  # a working folder with no model store in it

    def script(self, name: str) -> str:
        return str(self.python.parent / name)

    def env(self, **extra: str) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith(("C2G_", "PYTHONPATH", "VIRTUAL_ENV"))}
        env.update(PATH=f"{self.python.parent}{os.pathsep}{env['PATH']}", OMP_NUM_THREADS="1", **extra)
        return env

    def run(self, *command: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run([self.script(command[0]), *command[1:]], cwd=self.elsewhere, env=self.env(),
                              capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Install]:
    root = tmp_path_factory.mktemp("install")
    source = root / "source"
    for name in SOURCES:
        origin = REPO_ROOT / name
        if origin.is_dir():
            shutil.copytree(origin, source / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info",
                                                                                  "build", "bench-results"))
        else:
            source.mkdir(exist_ok=True)
            shutil.copy2(origin, source / name)
    venv.EnvBuilder(with_pip=False).create(root / "venv")
    python = root / "venv" / "bin" / "python"
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    ours = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (Path(site) / "zz_parent_environment.pth").write_text("\n".join(ours) + "\n")
    hide = "; ".join(f"sys.modules.setdefault({name!r}, None)" for name in EXTRA_MODULES)
    (Path(site) / "zz_no_extras.pth").write_text(f"import sys; {hide}\n")  # as if the extras were not installed
    result = subprocess.run([python, "-m", "pip", "install", "--no-deps", "--no-cache-dir", "-q", str(source)],
                            cwd=root, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    shutil.rmtree(source)  # nothing of the source tree is left to find
    elsewhere = root / "elsewhere"
    elsewhere.mkdir()
    yield Install(python, root / "venv", elsewhere)


def test_the_install_is_not_editable_and_has_no_extras(install: Install) -> None:
    probe = ("import importlib.util, service; print(service.__file__); "
             f"print([m for m in {EXTRA_MODULES!r} if importlib.util.find_spec(m) is not None])")
    where, found = install.run("python", "-c", probe).stdout.split()
    assert Path(where).is_relative_to(install.venv)
    assert found == "[]"


def test_the_install_carries_the_shipped_model_store(install: Install) -> None:
    # serving from it, with no C2G_MODEL_STORE and these extras hidden, is tests/test_dockerfile.py's start-up test
    probe = "from service.robots import SHIPPED_MODEL_STORE as s; print(s)"
    store = Path(install.run("python", "-c", probe).stdout.strip())
    assert store.is_relative_to(install.venv)
    assert {path.parent.name for path in store.glob("*/manifest.json")} == {"planar2", "arm3", "gen3"}


def test_c2g_train_says_which_extra_it_needs(install: Install) -> None:
    helped = install.run("c2g-train", "--help")
    assert helped.returncode == 0, helped.stderr
    assert "c2g-train needs the 'train' extra: pip install 'c2g[train]'" in " ".join(helped.stdout.split())
    for command in (["inspect", str(install.elsewhere)],
                    ["fit", "--data", str(install.elsewhere), "--out", str(install.elsewhere / "run")]):
        result = install.run("c2g-train", *command)
        assert result.returncode == 2, result.stdout + result.stderr
        assert "Traceback" not in result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith("c2g-train needs the 'train' extra: pip install 'c2g[train]' (module ")


def test_c2g_bench_says_which_extra_it_needs(install: Install) -> None:
    expected = {"train": ["dataset", "--robots", "planar2", "--workspaces", "1"]}
    for extra, command in expected.items():
        result = install.run("c2g-bench", *command)
        assert result.returncode == 2, result.stdout + result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f"c2g-bench needs the '{extra}' extra: pip install 'c2g[{extra}]' (module ")

