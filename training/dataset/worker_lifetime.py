"""Pool workers that die with the process that started the pool, and never write for a dead one.

The executor's pool uses the forkserver start method, so a worker's parent is the fork server, not
the ``c2g-train`` process, and every worker inherits the write end of the fork server's "alive" pipe
(the fork server exits only when all holders are gone). After a ``kill -9`` of ``c2g-train`` the
workers, the fork server and the resource tracker (which waits for all of them) used to live on, and
workers went on writing shards. ``watch_owner``, the pool's initializer, makes each worker:

- close its copy of the fork server's alive pipe, so the fork server exits as soon as the owner does;
- ask the kernel for SIGKILL when its parent (the fork server) exits (Linux ``PR_SET_PDEATHSIG``);
  these two make the chain owner → fork server → workers kernel-driven, whatever a worker is busy with;
- run a watchdog thread that waits on a pidfd of the owner (polls on systems without pidfds) and
  calls ``os._exit`` when it is gone: the portable fallback, for any start method.

The resource tracker then sees its last client go and exits too. ``owner_alive`` is checked once more
by ``shards.write_shard`` right before it renames a finished shard into place.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
from pathlib import Path

_PR_SET_PDEATHSIG = 1
ORPHAN_EXIT_STATUS = 70  # what a worker exits with when its owner is gone

_owner_pid: int | None = None
_owner_pidfd: int | None = None


def watch_owner(owner_pid: int, poll_s: float = 0.1) -> None:
    """Pool initializer: tie this worker's life to process ``owner_pid`` (see the module docstring)."""
    global _owner_pid, _owner_pidfd
    _owner_pid = owner_pid
    with contextlib.suppress(OSError, AttributeError):  # Linux 5.3+; else poll below
        _owner_pidfd = os.pidfd_open(owner_pid)
    _release_forkserver_alive_fd()
    _die_with_parent()
    if not owner_alive():
        os._exit(ORPHAN_EXIT_STATUS)
    threading.Thread(target=_watchdog, args=(poll_s,), name="c2g-owner-watchdog", daemon=True).start()


def owner_alive() -> bool:
    """False once the process given to ``watch_owner`` has exited; True where none was given."""
    if _owner_pid is None:
        return True
    if _owner_pidfd is not None:  # readable once the process has terminated (zombie or reaped)
        return not select.select([_owner_pidfd], [], [], 0)[0]
    try:
        os.kill(_owner_pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # an unreaped zombie still answers kill(pid, 0)
        stat = Path(f"/proc/{_owner_pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rindex(")") + 2] not in "ZX"


def _watchdog(poll_s: float) -> None:
    if _owner_pidfd is not None:
        select.select([_owner_pidfd], [], [])
    else:
        while owner_alive():
            threading.Event().wait(poll_s)
    os._exit(ORPHAN_EXIT_STATUS)


def _release_forkserver_alive_fd() -> None:
    """Close this worker's copy of the fork server's alive pipe (it needs it only to start grandchildren)."""
    forkserver = sys.modules.get("multiprocessing.forkserver")
    server = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(fd, int) and os.getppid() != _owner_pid:  # in a fork-server child, not in the owner
        with contextlib.suppress(OSError):
            os.close(fd)
        server._forkserver_alive_fd = None


def _die_with_parent() -> None:
    """SIGKILL this process when its parent exits (Linux); exit now if the parent is already gone."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(ORPHAN_EXIT_STATUS)
