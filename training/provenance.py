"""How a path is recorded in a file that may be committed (manifests, metrics, benchmark and evaluation JSON).

One rule: a path inside the repository is written relative to the repository root (``runs/arm3``,
``model_store/gen3``); any other path is written as its last name only (``arm3-run``), so no file names the
machine, the user or the folder it was made in.
"""

from __future__ import annotations

import os
from pathlib import Path

REPOSITORY_ROOT = Path(__file__).resolve().parents[1]


def recorded_path(path: str | os.PathLike, root: Path = REPOSITORY_ROOT) -> str:
    """``path`` (relative ones against the working directory) as a POSIX path relative to ``root`` when inside
    it, else its last name; ``"."`` for ``root`` itself. TypeError for anything but a str or path."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"expected a str or os.PathLike path; got {type(path).__name__}")
    absolute = Path(path).expanduser().resolve()
    try:
        return absolute.relative_to(Path(root).resolve()).as_posix() or "."
    except ValueError:
        return absolute.name


def recorded_optional(path: str | os.PathLike | None) -> str | None:
    """``recorded_path`` of ``path``, None for None."""
    return None if path is None else recorded_path(path)


PATH_KEYS = ("run_dir", "data_dir", "init_from", "model", "base", "new")
"""JSON keys whose string values are paths, in the files the training and benchmark commands write."""


def recorded_paths(value, keys: tuple[str, ...] = PATH_KEYS):
    """A copy of the JSON-like ``value`` with every absolute path found under one of ``keys`` (at any depth)
    passed through ``recorded_path``; relative paths and other values unchanged (for runs written before the rule)."""
    if isinstance(value, dict):
        return {k: recorded_path(v) if k in keys and isinstance(v, str) and Path(v).is_absolute()
                else recorded_paths(v, keys) for k, v in value.items()}
    if isinstance(value, list):
        return [recorded_paths(v, keys) for v in value]
    return value
