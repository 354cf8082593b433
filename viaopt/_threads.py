"""One BLAS thread in every process that runs viaopt: the same optimum on every machine.

SLSQP's linear algebra (LAPACK in SciPy's OpenBLAS) and NumPy's products split their work by the number
of BLAS threads, and each split rounds differently: measured on T3's energy optimization, 1 and 2
OpenBLAS threads wrote different programs (``$ACC_AXIS`` 70.7 % against 69.2 %).  The solver's matrices
are a few dozen rows and the evaluation's arrays a few hundred, which gain nothing from threads, so viaopt
runs its linear algebra on one thread, whatever ``OPENBLAS_NUM_THREADS`` and friends say:

- at import of :mod:`viaopt` (before NumPy loads, where it has not yet: the CLI's case) the thread
  variables of the BLAS libraries are set to 1 for the libraries still to be loaded, in this process and
  in the worker processes it starts;
- :func:`pin_blas_threads` sets every BLAS library already loaded to one thread (threadpoolctl), process
  wide and without giving the previous count back afterwards: a count given back by one thread while
  another still solves is how an earlier reference-counted pin failed under Dask.  The optimizer calls it
  before every solve, so a library loaded later or a count raised by other code in between is pinned too.
"""

from __future__ import annotations

import os

#: The thread-count variables read by the BLAS and OpenMP runtimes when they load.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                    "VECLIB_MAXIMUM_THREADS")


def pin_thread_variables() -> None:
    """Set every variable of :data:`THREAD_VARIABLES` to ``"1"`` in this process's environment (read by a
    BLAS library when it loads, and inherited by the processes this one starts)."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"


def pin_blas_threads() -> int:
    """Every BLAS library loaded in this process on one thread (process wide, not given back).

    Returns
    -------
    int
        The number of BLAS libraries found loaded (0 before NumPy is imported)."""
    from threadpoolctl import threadpool_info, threadpool_limits

    libraries = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    if any(i.get("num_threads") != 1 for i in libraries):
        threadpool_limits(1, user_api="blas")
    return len(libraries)


def blas_thread_counts() -> list[int]:
    """The thread count of every BLAS library loaded in this process (for tests and ``--json`` checks)."""
    from threadpoolctl import threadpool_info

    return [int(i["num_threads"]) for i in threadpool_info() if i.get("user_api") == "blas"]
