"""Give memory back after large requests: glibc's allocator tuned once per server process.

By default glibc raises its mmap threshold after the first large free (up to 32 MiB) and keeps one arena per
thread, so the arrays of a large request (a depth image, a 200,000-point cloud) stay in the heap after it is
answered: measured with ``c2g-bench limits``, four concurrent 1.3-megapixel depth images left 370 MiB held
above idle; with a fixed threshold and two arenas, 145 MiB (the one cached workspace). Where glibc is absent
(macOS, musl) nothing changes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

logger = logging.getLogger(__name__)

M_MMAP_THRESHOLD = -3
M_ARENA_MAX = -8
MMAP_THRESHOLD_BYTES = 128 * 1024
"""Allocations at least this large are mapped (and unmapped when freed); setting it stops glibc raising it."""
ARENA_MAX = 2
"""Heaps shared by the plan threads (glibc's default is 8 per core)."""


def tune_allocator() -> bool:
    """Set glibc's mmap threshold and arena count for this process; False where glibc's mallopt is absent."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    ok = bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(M_ARENA_MAX, ARENA_MAX))
    logger.debug("glibc allocator tuned: mmap threshold %d B, %d arenas (%s)", MMAP_THRESHOLD_BYTES, ARENA_MAX, ok)
    return ok
