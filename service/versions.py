"""Installed package versions, for provenance in datasets, model manifests and benchmark reports."""

from __future__ import annotations

import platform
from importlib import metadata


def package_versions(names: tuple[str, ...], missing: str | None = None) -> dict[str, str | None]:
    """{"python": ..., name: version} for each distribution name; ``missing`` where one is not installed."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = missing
    return versions
