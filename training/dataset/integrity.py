"""Shard integrity: a sha256 sidecar over each shard file's bytes, and the check made before trusting a shard.

``shard-NNNNN.h5.sha256`` holds ``<hex digest>  shard-NNNNN.h5`` (the ``sha256sum`` format, so
``sha256sum -c shard-*.h5.sha256`` checks a directory without Python). The digest covers every byte
of the file, so a truncated file or a flipped bit anywhere (data, attributes, HDF5 structure) is
caught by hashing alone, without decompressing anything; an HDF5 attribute cannot hold a digest of
the file that contains it. The sidecar is renamed into place before its shard, so a present shard
always has its own digest beside it (see ``shards.write_shard``).

Shards written before checksums existed have no sidecar: readers open them as before; a resume reads
such a shard in full and, when every dataset reads back, records its digest (``adopt_legacy_shard``).
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import h5py

from training.dataset.spec import DatasetSpec

CHECKSUM_SUFFIX = ".sha256"
_LINE = re.compile(r"^([0-9a-f]{64})  (\S+)\n?$")


def checksum_path(shard_file: Path) -> Path:
    """The sidecar of ``shard_file``: ``shard-NNNNN.h5.sha256`` beside it."""
    return shard_file.with_name(shard_file.name + CHECKSUM_SUFFIX)


def file_sha256(path: Path) -> str:
    """Hex sha256 of the bytes of ``path`` (streamed)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_checksum(path: Path, digest: str, shard_name: str) -> None:
    """Write a sidecar at ``path`` recording ``digest`` for the shard called ``shard_name``."""
    path.write_text(f"{digest}  {shard_name}\n")


def shard_problem(shard_file: Path, spec: DatasetSpec | None = None, shard: int | None = None,
                  read_all: bool = False) -> str | None:
    """What is wrong with ``shard_file``, or None when it can be trusted.

    Checks the sidecar digest when there is one, then opens the file with h5py and checks its shard
    number, spec and workspace indices (when ``spec`` and ``shard`` are given). ``read_all`` reads
    every dataset in full: the only check there is for a shard without a sidecar.
    """
    sidecar = checksum_path(shard_file)
    if sidecar.exists():
        match = _LINE.match(sidecar.read_text(errors="replace"))
        if match is None or match.group(2) != shard_file.name:
            return f"its checksum file {sidecar.name} is malformed (expected '<sha256 hex>  {shard_file.name}')"
        actual = file_sha256(shard_file)
        if actual != match.group(1):
            return (f"checksum mismatch: the file's sha256 is {actual[:16]}…, {sidecar.name} records "
                    f"{match.group(1)[:16]}… (truncated or altered; {shard_file.stat().st_size} bytes)")
    try:
        with h5py.File(shard_file, "r") as f:
            if shard is not None and int(f.attrs["shard"]) != shard:
                return f"it holds shard {int(f.attrs['shard'])}, not {shard}"
            if spec is not None and DatasetSpec.from_json(str(f.attrs["spec"])) != spec:
                return "it was written for another dataset spec"
            if spec is not None and shard is not None:
                indices = [int(i) for i in f["workspace_index"][()]]
                if indices != list(spec.shard_workspace_indices(shard)):
                    return f"it holds workspaces {indices}, expected {list(spec.shard_workspace_indices(shard))}"
            if read_all:
                f.visititems(lambda _name, item: item[()] if isinstance(item, h5py.Dataset) else None)
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as error:
        return f"it cannot be read as an HDF5 shard ({type(error).__name__}: {error})"
    return None


def adopt_legacy_shard(shard_file: Path) -> None:
    """Record the digest of a shard written before checksums (after ``shard_problem(..., read_all=True)``)."""
    write_checksum(checksum_path(shard_file), file_sha256(shard_file), shard_file.name)
