"""One BLAS thread per calling thread: the service runs one plan per core, each on its own thread, and the
planner's matrix products (the descent's candidate ranking, through numba's BLAS calls) are small, so a BLAS
library's own threads would only contend with the other plans (OpenBLAS defaults to one per core: two plans at once
took 25 % longer each than one alone, against 4 % with one BLAS thread; a one-off measurement on 2 cores)."""

from __future__ import annotations

import scipy.linalg  # noqa: F401  (loads the BLAS numba calls, scipy.linalg.cython_blas, so that the limit reaches it)
from threadpoolctl import threadpool_info, threadpool_limits


def one_blas_thread() -> list[str]:
    """Limit every BLAS library loaded in this process (numpy's, scipy's: numba calls the latter) to one thread, for
    the rest of the process; the limited libraries' file names."""
    threadpool_limits(limits=1, user_api="blas")
    return sorted({info["filepath"].rsplit("/", 1)[-1] for info in threadpool_info() if info["user_api"] == "blas"})
