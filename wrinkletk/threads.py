"""Threads of the dense linear algebra (BLAS) during a model run.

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
compute-bound (31k DOF: 47 s on 2 threads, 67 s on one, same load).  docs/architecture.md,
'FE model'.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

BLAS_THREADS = 1  # BLAS threads inside a model run (see the module docstring)


@contextmanager
def blas_threads(n: int = BLAS_THREADS):
    """Limit the BLAS libraries loaded in this process to ``n`` threads inside the ``with`` block."""
    with threadpool_limits(limits=int(n), user_api="blas"):
        yield


def factor_threads():
    """The BLAS threads of a sparse LU factorisation: every core of the machine."""
    return blas_threads(os.cpu_count() or 1)
