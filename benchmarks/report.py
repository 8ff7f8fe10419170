"""What every benchmark report shares: the machine it ran on, a UTC timestamp, and writing the JSON."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np

from training.provenance import REPOSITORY_ROOT, recorded_optional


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


RECORD_KEYS = ("records", "example")
"""Report entries holding per-query data: left out of the summary JSON, written only to ``--records``."""


def summary_of(report: dict) -> dict:
    """``report`` without its per-query entries (``RECORD_KEYS``), also inside each of its ``families``."""
    summary = {k: v for k, v in report.items() if k not in RECORD_KEYS}
    if isinstance(summary.get("families"), dict):
        summary["families"] = {name: summary_of(sub) for name, sub in summary["families"].items()}
    return summary


def check_records_path(records_path: Path | None, json_path: Path) -> None:
    """ValueError unless ``records_path`` is None or a file path apart from ``json_path`` and outside docs/
    (raw records stay out of git; runs/ and bench-results/ are ignored)."""
    if records_path is None:
        return
    records, summary = Path(records_path).resolve(), Path(json_path).resolve()
    if records == summary:
        raise ValueError(f"{records_path} is also the --json summary; expected another file, e.g. "
                         "runs/bench/<name>-records.json")
    if records.is_dir():
        raise ValueError(f"{records_path} is a directory; expected a JSON file path")
    if records.is_relative_to(REPOSITORY_ROOT / "docs"):
        raise ValueError(f"{records_path} is inside docs/; raw per-query records stay out of git: write them "
                         "under runs/ or bench-results/ (both git-ignored)")


def write_reports(report: dict, json_path: Path, records_path: Path | None = None) -> Path:
    """The summary of ``report`` to ``json_path`` and, when ``records_path`` is given, the whole report (every
    per-query record) there; the summary names the records file."""
    if records_path is not None:
        write_report(report, records_path)
    return write_report({**summary_of(report), "records_file": recorded_optional(records_path)}, json_path)
