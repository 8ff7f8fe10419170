"""Run a dataset's missing shards: in process, on a local process pool (default), or on Ray."""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from training.dataset.generate import generate_shard
from training.dataset.integrity import adopt_legacy_shard, checksum_path, shard_problem
from training.dataset.reader import MANIFEST_NAME, read_manifest
from training.dataset.shards import SHARD_PATTERN, dataset_metadata, shard_path
from training.dataset.spec import DatasetSpec, DatasetSpecError
from training.dataset.worker_lifetime import watch_owner

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunSummary:
    """What a run did: shards written now (of them, ``shards_corrupt`` replaced shards that failed their
    integrity check), shards found complete, time (s) and size on disk (bytes)."""

    shards_written: int
    shards_skipped: int
    workspaces_written: int
    seconds: float
    bytes_on_disk: int
    shards_corrupt: int = 0

    def line(self) -> str:
        rate = self.workspaces_written / self.seconds if self.seconds > 0 else 0.0
        corrupt = f"; {self.shards_corrupt} corrupt, regenerated" if self.shards_corrupt else ""
        return (f"wrote {self.workspaces_written} workspaces in {self.shards_written} shards "
                f"({self.shards_skipped} already complete{corrupt}) in {self.seconds:.1f} s: {rate:.2f} "
                f"workspaces/s; {self.bytes_on_disk / 1e6:.1f} MB on disk")


def prepare_output(spec: DatasetSpec, out_dir: Path) -> tuple[list[int], list[int]]:
    """Create or check ``out_dir`` for ``spec``; return the shards still to generate, and which of those
    were present but corrupt.

    A directory written for another spec (another robot, sizes or seed) is refused with the
    differences listed; nothing in it is touched. Stale temporary files of killed runs are removed.
    Each present shard is checked against its sha256 sidecar and opened (``integrity.shard_problem``);
    one that fails is logged with the reason, removed and regenerated. A shard without a sidecar
    (written before checksums) is read back in full and, if that works, its digest is recorded.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    existing = read_manifest(out_dir)
    if existing is None:
        if any(out_dir.glob("shard-*.h5")):
            raise DatasetSpecError(f"{out_dir} holds shard files but no {MANIFEST_NAME}; expected an empty "
                                   "directory or one written by `c2g-train dataset`")
        manifest = {"spec": json.loads(spec.to_json()), "metadata": dataset_metadata(spec)}
        (out_dir / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    elif existing != spec:
        raise DatasetSpecError(f"{out_dir} already holds a dataset with a different spec ("
                               + "; ".join(f"existing {d}" for d in existing.differences(spec))
                               + "); use another --out directory or the same arguments to resume")
    for stale in out_dir.glob("shard-*.h5.tmp-*"):
        stale.unlink()
    pending, corrupt = [], []
    for k in range(spec.shard_count):
        path = shard_path(out_dir, k)
        if not path.exists():
            checksum_path(path).unlink(missing_ok=True)  # the sidecar of an interrupted write
            pending.append(k)
            continue
        legacy = not checksum_path(path).exists()
        problem = shard_problem(path, spec, k, read_all=legacy)
        if problem is None:
            if legacy:
                adopt_legacy_shard(path)
                log.warning("%s had no checksum (written before checksums); it reads back in full, its sha256 is "
                            "now recorded in %s", path, checksum_path(path).name)
            continue
        log.warning("%s is corrupt: %s; removed, regenerating it", path, problem)
        path.unlink()
        checksum_path(path).unlink(missing_ok=True)
        pending.append(k)
        corrupt.append(k)
    return pending, corrupt


def run_dataset(spec: DatasetSpec, out_dir: Path, workers: int = 1, ray_address: str | None = None,
                progress: bool = True) -> RunSummary:
    """Generate every missing shard of ``spec`` under ``out_dir``."""
    if workers < 1:
        raise DatasetSpecError(f"--workers must be at least 1; got {workers}")
    out_dir = Path(out_dir)
    pending, corrupt = prepare_output(spec, out_dir)
    start = time.perf_counter()
    bar = tqdm(total=sum(len(spec.shard_workspace_indices(k)) for k in pending), unit="workspace",
               desc=f"{spec.robot} labels", disable=not progress)
    spec_json, written = spec.to_json(), 0
    try:
        for result in _results(spec_json, str(out_dir), pending, workers, ray_address):
            written += result["workspaces"]
            bar.update(result["workspaces"])
    finally:
        bar.close()
    size = sum(p.stat().st_size for p in out_dir.glob(SHARD_PATTERN.replace("{:05d}", "*")))
    return RunSummary(shards_written=len(pending), shards_skipped=spec.shard_count - len(pending),
                      workspaces_written=written, seconds=time.perf_counter() - start, bytes_on_disk=size,
                      shards_corrupt=len(corrupt))


def _results(spec_json: str, out_dir: str, pending: list[int], workers: int, ray_address: str | None):
    if ray_address is not None:
        yield from _ray_results(spec_json, out_dir, pending, workers, ray_address)
    elif workers == 1 or len(pending) <= 1:
        for shard in pending:
            yield generate_shard(spec_json, out_dir, shard)
    else:
        # forkserver: no fork of this (threaded) process, and the heavy imports happen once, in the server
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["training.dataset.generate", "training.dataset.grid_labels",
                                        "training.dataset.prm_labels"])
        # workers exit when this process does, even on SIGKILL, and never write a shard for a dead run
        pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=context,
                                   initializer=watch_owner, initargs=(os.getpid(),))
        try:
            futures = [pool.submit(generate_shard, spec_json, out_dir, shard) for shard in pending]
            for future in as_completed(futures):
                yield future.result()
        finally:  # on an error or interrupt, shards not yet started are dropped, not waited for
            pool.shutdown(wait=True, cancel_futures=True)


def _ray_results(spec_json: str, out_dir: str, pending: list[int], workers: int, address: str):
    """Run shard tasks on Ray. ``auto``: the running cluster, else a local instance with ``workers`` CPUs.

    On a cluster, ``out_dir`` must be a filesystem every node can write.
    """
    try:
        import ray
    except ImportError as error:
        raise DatasetSpecError("--ray needs the ray package: pip install 'c2g[train]'") from error
    started_here = not ray.is_initialized()
    if started_here:
        if address == "auto":
            try:
                ray.init(address="auto", include_dashboard=False, log_to_driver=False)
            except ConnectionError:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(generate_shard)
        remaining = [task.remote(spec_json, out_dir, shard) for shard in pending]
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started_here:
            ray.shutdown()
