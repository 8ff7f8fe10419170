"""Shard integrity (sha256 sidecars checked on resume and on reading) and pool workers dying with their parent."""

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from training.cli import main
from training.dataset import shards as shards_module
from training.dataset.integrity import checksum_path, shard_problem
from training.dataset.reader import DatasetError, LabelDataset
from training.dataset.spec import DatasetSpec

REPO_ROOT = Path(__file__).resolve().parents[3]
TINY = ["--robot", "planar2", "--workspaces", "5", "--goals", "3", "--grid", "24", "--shard-size", "2",
        "--no-progress"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A complete tiny dataset, generated once; tests work on copies."""
    out = tmp_path_factory.mktemp("finished") / "data"
    assert main(["dataset", *TINY, "--out", str(out)]) == 0
    return out


@pytest.fixture
def data(finished, tmp_path):
    import shutil

    out = tmp_path / "data"
    shutil.copytree(finished, out)
    return out


def _costs(directory):
    return {s.index: s.costs for s in LabelDataset(directory)}


def _rerun(out, caplog, capsys):
    capsys.readouterr()
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="training.dataset.executor"):
        assert main(["dataset", *TINY, "--out", str(out)]) == 0
    return capsys.readouterr().out, caplog.text


def test_every_shard_has_a_sidecar_in_sha256sum_format(data):
    for k in range(3):
        line = checksum_path(data / f"shard-0000{k}.h5").read_text()
        digest, name = line.split()
        assert len(digest) == 64 and name == f"shard-0000{k}.h5" and line.endswith("\n")
        assert shard_problem(data / name) is None


def test_a_truncated_shard_fails_inspect_clearly_and_a_rerun_regenerates_it(data, capsys, caplog):
    before = _costs(data)
    kept = (data / "shard-00000.h5").stat().st_mtime_ns
    victim = data / "shard-00001.h5"
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    capsys.readouterr()
    assert main(["inspect", str(data)]) == 2
    err = capsys.readouterr().err
    assert str(victim) in err and "checksum mismatch" in err and "Traceback" not in err
    assert "rerun `c2g-train dataset`" in err
    out, logged = _rerun(data, caplog, capsys)
    assert f"{victim} is corrupt: checksum mismatch" in logged and "regenerating" in logged
    assert "wrote 2 workspaces in 1 shards (2 already complete; 1 corrupt, regenerated)" in out
    assert (data / "shard-00000.h5").stat().st_mtime_ns == kept  # the good shards are not rewritten
    assert main(["inspect", str(data)]) == 0
    after = _costs(data)
    for index, costs in before.items():
        np.testing.assert_array_equal(after[index], costs)


@pytest.mark.parametrize("where", [0.1, 0.5, 0.97])
def test_a_flipped_byte_anywhere_is_detected(data, where):
    victim = data / "shard-00002.h5"
    raw = bytearray(victim.read_bytes())
    raw[int(len(raw) * where)] ^= 0x40
    victim.write_bytes(bytes(raw))
    assert "checksum mismatch" in shard_problem(victim)
    with pytest.raises(DatasetError, match=r"shard .*shard-00002\.h5 is corrupt: checksum mismatch"):
        LabelDataset(data)


def test_a_misplaced_or_foreign_shard_is_refused(data, caplog, capsys):
    (data / "shard-00001.h5").write_bytes((data / "shard-00000.h5").read_bytes())
    checksum_path(data / "shard-00001.h5").write_text(
        checksum_path(data / "shard-00000.h5").read_text().replace("shard-00000", "shard-00001"))
    spec = LabelDataset(data, verify=False).spec
    assert shard_problem(data / "shard-00001.h5", spec, 1) == "it holds shard 0, not 1"
    other = DatasetSpec.create("planar2", 5, 3, seed=7, shard_size=2, grid_cells=24)
    assert shard_problem(data / "shard-00000.h5", other, 0) == "it was written for another dataset spec"
    _, logged = _rerun(data, caplog, capsys)
    assert "shard-00001.h5 is corrupt: it holds shard 0, not 1" in logged
    assert [s.index for s in LabelDataset(data)] == [0, 1, 2, 3, 4]


def test_a_malformed_sidecar_is_a_problem(data):
    checksum_path(data / "shard-00000.h5").write_text("not a digest\n")
    assert "malformed" in shard_problem(data / "shard-00000.h5")


def test_a_shard_without_a_sidecar_stays_readable_and_is_adopted_on_resume(data, caplog, capsys):
    """Shards of datasets written before checksums: read as before; a resume checks and records them."""
    legacy = data / "shard-00001.h5"
    checksum_path(legacy).unlink()
    kept = legacy.stat().st_mtime_ns
    assert len(LabelDataset(data)) == 5
    out, logged = _rerun(data, caplog, capsys)
    assert f"{legacy} had no checksum" in logged and "(3 already complete)" in out
    assert legacy.stat().st_mtime_ns == kept and checksum_path(legacy).exists()
    assert shard_problem(legacy) is None


def test_an_unreadable_shard_without_a_sidecar_is_regenerated(data, caplog, capsys):
    legacy = data / "shard-00001.h5"
    checksum_path(legacy).unlink()
    legacy.write_bytes(legacy.read_bytes()[:300])
    capsys.readouterr()
    assert main(["inspect", str(data)]) == 2  # no sidecar: still a clear error, not an h5py traceback
    err = capsys.readouterr().err
    assert str(legacy) in err and "cannot be read as an HDF5 shard" in err and "Traceback" not in err
    out, logged = _rerun(data, caplog, capsys)
    assert f"{legacy} is corrupt: it cannot be read as an HDF5 shard" in logged
    assert "1 corrupt, regenerated" in out and shard_problem(legacy) is None


def test_an_orphaned_writer_renames_nothing(data, monkeypatch):
    """A pool worker whose parent has died exits before renaming its shard into place."""
    spec = LabelDataset(data).spec
    from training.dataset.generate import label_workspace

    records = [label_workspace(spec, 4)]
    for path in (data / "shard-00002.h5", checksum_path(data / "shard-00002.h5")):
        path.unlink()

    class Exited(Exception):
        pass

    def fake_exit(status):
        raise Exited(status)

    monkeypatch.setattr(shards_module, "owner_alive", lambda: False)
    monkeypatch.setattr(shards_module.os, "_exit", fake_exit)
    with pytest.raises(Exited):
        shards_module.write_shard(data, spec, 2, records)
    assert sorted(p.name for p in data.glob("shard-00002*")) == []


@pytest.mark.skipif(not hasattr(os, "pidfd_open"), reason="Linux pidfds")
@pytest.mark.parametrize("use_pidfd", [True, False])
def test_owner_alive_sees_an_exited_owner_reaped_or_not(monkeypatch, use_pidfd):
    from training.dataset import worker_lifetime

    owner = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        monkeypatch.setattr(worker_lifetime, "_owner_pid", owner.pid)
        monkeypatch.setattr(worker_lifetime, "_owner_pidfd", os.pidfd_open(owner.pid) if use_pidfd else None)
        assert worker_lifetime.owner_alive()
        owner.stdin.close()
        deadline = time.monotonic() + 10
        while worker_lifetime.owner_alive() and time.monotonic() < deadline:  # exited, not yet reaped: a zombie
            time.sleep(0.01)
        assert not worker_lifetime.owner_alive()
        assert _process_table()[owner.pid][0] == "Z"
        owner.wait()
        assert not worker_lifetime.owner_alive()
    finally:
        if worker_lifetime._owner_pidfd is not None:
            os.close(worker_lifetime._owner_pidfd)
        owner.kill()
        owner.wait()


def _process_table() -> dict[int, tuple[str, int]]:
    """pid -> (state, ppid) from /proc."""
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            table[int(entry)] = (fields[0], int(fields[1]))
    return table


def _descendants(root: int) -> dict[int, int]:
    """pid -> ppid of every live descendant of ``root``."""
    table, found = _process_table(), {root: 0}
    grew = True
    while grew:
        grew = False
        for pid, (state, ppid) in table.items():
            if ppid in found and pid not in found and state not in "ZX":
                found[pid], grew = ppid, True
    del found[root]
    return found


def _alive(pids) -> list[int]:
    table = _process_table()
    return [pid for pid in pids if pid in table and table[pid][0] not in "ZX"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_fork_server_and_resource_tracker_die_with_a_killed_parent(tmp_path):
    out = tmp_path / "data"
    command = [sys.executable, "-m", "training.cli", "dataset", "--robot", "planar2", "--workspaces", "60",
               "--goals", "16", "--grid", "96", "--shard-size", "1", "--workers", "2", "--no-progress",
               "--out", str(out)]
    parent = subprocess.Popen(command, cwd=REPO_ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    family: dict[int, int] = {}
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until both workers run and have written a shard
            family.update(_descendants(parent.pid))
            workers = [pid for pid, ppid in family.items() if ppid != parent.pid]
            if len(workers) >= 2 and any(out.glob("shard-*.h5")):
                break
            assert parent.poll() is None, "the dataset run ended before the test could kill it"
            time.sleep(0.05)
        else:
            pytest.fail(f"no two workers with a finished shard within 60 s; processes: {family}")
        family.update(_descendants(parent.pid))
        parent.send_signal(signal.SIGKILL)  # the parent only, not its process group
        parent.wait()
        shards_at_kill = {p.name for p in out.glob("shard-*.h5")}
        deadline = time.monotonic() + 3.0
        while _alive(family) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _alive(family) == [], f"still alive 3 s after the parent's SIGKILL: {_alive(family)}"
        time.sleep(1.0)
        assert {p.name for p in out.glob("shard-*.h5")} == shards_at_kill
        assert len(shards_at_kill) < 60
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for pid in _alive(family):
            os.kill(pid, signal.SIGKILL)
