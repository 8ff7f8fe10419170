"""``one_blas_thread`` leaves every BLAS library of the process (numpy's and the one numba calls, scipy's) at one
thread; checked in a fresh interpreter, so that the suite's own BLAS settings stay as they were."""

from __future__ import annotations

import json
import os
import subprocess
import sys

PROBE = """
import json
from threadpoolctl import threadpool_info
from service.threads import one_blas_thread
limited = one_blas_thread()
blas = [info for info in threadpool_info() if info["user_api"] == "blas"]
print(json.dumps({"limited": limited, "threads": [info["num_threads"] for info in blas],
                  "files": [info["filepath"] for info in blas]}))
"""


def test_every_blas_library_is_left_at_one_thread() -> None:
    probe = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, check=True,
                           env={**os.environ, "OPENBLAS_NUM_THREADS": "4", "OMP_NUM_THREADS": "4"})
    found = json.loads(probe.stdout)
    assert found["threads"] and set(found["threads"]) == {1}, found
    assert any("scipy" in name for name in found["limited"]), found  # numba's BLAS calls go through scipy's
    assert len(found["limited"]) == len({path.rsplit("/", 1)[-1] for path in found["files"]})
