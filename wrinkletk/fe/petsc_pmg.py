"""The library's p-multigrid (:class:`.multigrid.PMultigrid`) as a PETSc shell preconditioner.

:class:`.petsc_solver.PETScSolver` with ``pc = "pmg"`` sets its KSP's preconditioner to
``PCPYTHON`` (petsc4py's shell preconditioner, ``PCShell`` in C) with a :class:`PMGShell`
context: y = one two-level cycle Hex20 -> Hex8 of x (Chebyshev of the vertical line relaxation,
Galerkin Hex8 coarse correction, Chebyshev; docs/physics.md, 'FE model').  The hierarchy is
built and refreshed by the solver (``PMultigrid.update`` at every ``setup``,
``PMultigrid.build_coarse`` when the reuse rule rebuilds), not by PETSc's ``PCSetUp``.

Fixed or variable cycle: above ``coarse_direct_below`` coarse DOF the Hex8 level is solved by CG
with an SA cycle to a relative tolerance (``PMultigrid.variable``): a non-linear preconditioner.
PETSc's CG / MINRES / GMRES need a fixed linear one; the context then applies the cycle inside
``PMultigrid.fixed()`` (one SA V-cycle on Hex8), unless ``variable`` is set (by the solver, for
KSPFCG, PETSc's flexible CG: Notay, SIAM J. Sci. Comput. 22 (2000) 1444).

One process only: the vertical node lines and the Hex8 level live in one address space
(:func:`check_pc` refuses ``pc = "pmg"`` on more than one rank; docs/petsc.md, 'p-multigrid
preconditioner').
"""

from __future__ import annotations

import atexit
import weakref

import numpy as np

from ..errors import InputError

#: preconditioners of :class:`.petsc_solver.PETScSolver` (``pc``)
PCS = ("gamg", "pmg")


def check_pc(pc: str, ranks: int) -> None:
    """InputError unless ``pc`` is one of :data:`PCS` and, for "pmg", ``ranks`` is 1."""
    if pc not in PCS:
        raise InputError(f"pc = {pc!r}: must be one of {', '.join(PCS)}")
    if pc == "pmg" and ranks > 1:
        raise InputError(f"pc = 'pmg' on {ranks} MPI ranks: the p-multigrid preconditioner runs in one process "
                         "only; allowed under MPI: pc = 'gamg' (fe.petsc_pc = 'gamg')")


_LIVE: weakref.WeakSet = weakref.WeakSet()


def release_at_exit(solver) -> None:
    """Destroy ``solver.ksp`` at interpreter exit if it is still alive then.  A KSP whose python
    PC context outlives PETSc's own exit handler (PetscFinalize) crashes the process at exit
    (segmentation fault); the hook, registered after petsc4py's (atexit runs last-in first-out),
    runs before it."""
    if not _LIVE:
        atexit.unregister(_release_all)
        atexit.register(_release_all)
    _LIVE.add(solver)


def _release_all() -> None:
    for solver in list(_LIVE):
        if getattr(solver, "ksp", None) is not None:
            solver.ksp.destroy()
            solver.ksp = None
    _LIVE.clear()


class PMGShell:
    """petsc4py ``PCPYTHON`` context: ``apply(pc, x, y)`` sets y = M x, M one cycle of ``pmg``.

    ``variable`` False (default): the cycle inside ``pmg.fixed()`` (a fixed linear symmetric
    operator, for CG, MINRES, GMRES); True: the cycle as it is (Krylov coarse solve; for KSPFCG).
    ``applications``: cycles applied so far.  The vectors are sequential, in the numbering of the
    BSR tangent (the serial layout of :class:`.petsc_solver.Layout`)."""

    def __init__(self, pmg):
        self.pmg = pmg
        self.variable = False
        self.applications = 0

    def setUp(self, pc) -> None:  # noqa: N802  (petsc4py's name) -- the hierarchy is built by the solver
        pass

    def apply(self, pc, x, y) -> None:
        r = np.asarray(x.getArray(readonly=True))
        if self.variable:
            z = self.pmg(r)
        else:
            with self.pmg.fixed():
                z = self.pmg(r)
        y.setArray(z)
        self.applications += 1
