"""Threads of the dense linear algebra (BLAS) during a model run, and the malloc arenas of the threads.

The FE solvers spend their time in memory-bound kernels: BSR products and line solves (Numba),
vector dot products and updates of the Krylov methods, sparse triangular solves and the
supernodal factorisation of SuperLU (the last two call BLAS).  On a machine whose cores are
all busy (another run, a helper process, the Numba threads of the assembly), a multi-threaded
OpenBLAS makes every dot product of two vectors wait for its spinning threads: measured on 2
cores under load, a 19k-element dot product took 713 us with 2 BLAS threads and 4 us with one,
a p-multigrid CG solve 4.1-4.5 s instead of 1.5-1.8 s (validation/fe_blas_threads.py,
validation/report/fe/fe_blas_threads.md).  A run therefore limits BLAS to :data:`BLAS_THREADS`
threads (threadpoolctl; the limit is undone when the run returns), except inside a sparse LU
factorisation (:func:`factor_threads`: all cores), whose supernodal dense kernels are
compute-bound (31k DOF: 47 s on 2 threads, 67 s on one, same load).

The Numba worker threads allocate their kernels' temporaries themselves, and glibc gives every
thread that allocates an arena of its own (up to 8 per core), whose freed memory stays mapped.
On an FE run of 211k DOF with 2 threads this held ~0.17 GiB more than the same run on one thread
(1.05 against 0.88 GiB); with one arena the peak is that of one thread (0.87 GiB;
validation/report/fe/fe_at_scale.md, sections 15-16).  :func:`cap_malloc_arenas` therefore
limits the arenas to :data:`MALLOC_ARENAS` before an FE run starts its kernels (mallopt(3),
M_ARENA_MAX; glibc only).  The setting holds for the rest of the process: once glibc has fixed
its arena limit it does not read it again, and arenas made before stay.  A
``MALLOC_ARENA_MAX`` in the environment is the user's choice and is left alone.
docs/architecture.md, 'FE model'.
"""

from __future__ import annotations

import ctypes
import os
import platform
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

BLAS_THREADS = 1  # BLAS threads inside a model run (see the module docstring)
MALLOC_ARENAS = 1  # glibc malloc arenas of an FE run's process (see the module docstring)
_M_ARENA_MAX = -8  # mallopt's parameter number of M_ARENA_MAX (glibc malloc.h)


@contextmanager
def blas_threads(n: int = BLAS_THREADS):
    """Limit the BLAS libraries loaded in this process to ``n`` threads inside the ``with`` block."""
    with threadpool_limits(limits=int(n), user_api="blas"):
        yield


def factor_threads():
    """The BLAS threads of a sparse LU factorisation: every core of the machine."""
    return blas_threads(os.cpu_count() or 1)


def cap_malloc_arenas(n: int = MALLOC_ARENAS) -> bool:
    """Limit glibc malloc to ``n`` arenas for the rest of the process (mallopt(M_ARENA_MAX, n)).

    Returns True if the limit was set; False where it does not apply: not glibc, or
    ``MALLOC_ARENA_MAX`` set in the environment (glibc read it at start-up).  Call it before the
    threads that should share the arenas first allocate (the arena of a thread is fixed then)."""
    if "MALLOC_ARENA_MAX" in os.environ or platform.libc_ver()[0] != "glibc":
        return False
    try:
        return bool(ctypes.CDLL(None).mallopt(_M_ARENA_MAX, int(n)))
    except (OSError, AttributeError):
        return False
