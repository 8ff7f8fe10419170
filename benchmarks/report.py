"""What every benchmark report shares: the machine it ran on, a UTC timestamp, and writing the JSON."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np


def machine_info(**extra: str) -> dict:
    """Python, processor, architecture and numpy versions, plus ``extra`` entries."""
    return {"python": platform.python_version(), "processor": platform.processor(), "machine": platform.machine(),
            "numpy": np.__version__, **extra}


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def write_report(report: dict, json_path: str | Path) -> Path:
    """Write ``report`` as indented JSON (creating the folder) and say where."""
    path = Path(json_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {path}")
    return path
