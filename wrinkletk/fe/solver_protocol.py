"""The linear-solver contract of the FE solvers, and the registry of the backends.

Newton (:func:`.newton.newton`), the Psi-tc relaxation (:func:`.relax.relax`) and the load march
(:func:`.loading.march`, through them) solve, at every iteration, one linear system with the
assembled tangent

    A = K + s M*  (s >= 0: the viscous or pseudo-time shift; Dirichlet rows/columns = identity),

and need from the solver exactly what :class:`LinearSolver` lists (docs/architecture.md,
'Extension points': linear solvers).  A backend is a class that implements it and is
registered under its kind name with :func:`register_solver`; :func:`.linsolve.make_solver`
builds it from the kind (``fe.solver`` / ``fe.backend`` of the scene) and keyword options.

Shifted solves.  Past a bifurcation A is indefinite.  ``solve`` solves A x = b as it is (the
exact Newton step); ``solve_descent`` returns a descent direction of the energy whose Hessian is
A: x = A^-1 b if A is SPD, else x = (A + sigma M_f)^-1 b with the smallest shift sigma > 0 the
backend finds that makes A + sigma M_f SPD (modified Newton with a Hessian shift: Nocedal &
Wright, *Numerical Optimization*, 2nd ed., Sec. 3.4), M_f the ``shift_metric`` with the
constrained rows and columns removed (the identity on the free DOFs if None).  For b = -R,
R.x = -b^T (A + sigma M_f)^-1 b < 0, so a line search on the energy applies.

Implemented: :class:`.linsolve.DirectSolver` ("direct"), :class:`.linsolve.AMGSolver` ("amg"),
:class:`.linsolve.PMGSolver` ("pmg"), :class:`.petsc_solver.PETScSolver` ("petsc").
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

#: keys every backend keeps in ``info`` (after ``setup``: 0 / False / 0.0 until a solve sets them)
INFO_KEYS = ("iterations", "negative_curvature", "sigma", "setups")


@runtime_checkable
class LinearSolver(Protocol):
    """What Newton, the relaxation and the load march use of a linear solver.

    Attributes:

    - ``name``: the kind it is registered under ("direct", "amg", ...).
    - ``rtol``: relative tolerance ||b - A x||_2 <= rtol ||b||_2 of an iterative solve; None for
      a direct (exact) solver.  Newton and the relaxation lower the accuracy of a solve by
      setting a larger ``rtol`` for it (inexact Newton, :class:`.newton.linear_tolerance`) and
      restore it afterwards; never set below the solver's own value.
    - ``modified_newton``: Newton calls ``solve_descent`` instead of ``solve`` if true (a
      constructor option; default False: Newton takes the exact step).
    - ``shift_metric``: the SPD matrix M (scipy sparse, on the block pattern of A) of the shifted
      operators A + sigma M_f, or None (identity); set through :meth:`set_shift_metric`.
    - ``info`` (dict), the diagnostics of the last ``setup`` / solve, with at least
      ``iterations`` (linear iterations of the last solve, 1 for a factorisation, 0 after
      ``setup``; set also when the solve raised SolverError: the work of the failed solve),
      ``negative_curvature`` (bool: the last solve proved A indefinite), ``sigma`` (the shift
      of the operator the last solve used: 0.0 for the exact A, > 0 for A + sigma M_f) and
      ``setups`` (preconditioner hierarchies built so far; 0 for a direct solver).  Backends
      add their own keys (method, residual, converged, levels, nnz_LU, ...).
    """

    name: str
    rtol: float | None
    modified_newton: bool
    shift_metric: sp.spmatrix | None
    info: dict

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """(True, "") if the backend's dependencies import, else (False, why and how to install)."""
        ...

    def setup(self, A) -> None:
        """Take the matrix A (scipy sparse; the BSR(3) tangent with identity Dirichlet rows, or a
        distributed operator for the backends that accept one) for the next solves; may factorise
        or (re)build a preconditioner, and may keep an earlier one for a new A of the same pattern."""
        ...

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with A x = b (to ``rtol`` for an iterative backend); SolverError if it fails."""
        ...

    def solve_descent(self, b: np.ndarray) -> np.ndarray:
        """x = A^-1 b if A is SPD, else (A + sigma M_f)^-1 b with A + sigma M_f SPD, sigma in
        ``info["sigma"]`` (module docstring); SolverError if no such solve succeeds."""
        ...

    def set_shift_metric(self, M: sp.spmatrix | None, key=None) -> None:
        """Use M as ``shift_metric``.  ``key``: an identity of M's values (e.g. ``id`` of the
        assembler's mass data); a call with the key of the current metric keeps it (and the
        backend's cached M_f), so that callers can hand the metric over at every iteration."""
        ...


class SolverBase:
    """Defaults of the :class:`LinearSolver` attributes that most backends share (optional base)."""

    name = "base"
    rtol: float | None = None

    def __init__(self, modified_newton: bool = False):
        self.modified_newton = bool(modified_newton)
        self.shift_metric = None
        self._shift_key = None
        self.info: dict = {"iterations": 0, "negative_curvature": False, "sigma": 0.0, "setups": 0}

    @classmethod
    def available(cls) -> tuple[bool, str]:
        return True, ""

    @classmethod
    def for_mesh(cls, mesh, node_map, X_unknown, **options):
        """The backend for an FE model's mesh (:func:`.build.make_model_solver`): ``node_map`` the
        periodic node map (or None), ``X_unknown`` the reference coordinates of the unknown nodes;
        each backend takes what it needs (default: nothing but ``options``)."""
        return cls(**options)

    @classmethod
    def scene_options(cls, fe) -> dict:
        """The constructor options this backend reads from a scene's [fe] section (default: the
        Newton variant ``fe.modified_newton``, which every backend has)."""
        return {"modified_newton": bool(fe.modified_newton)}

    def set_shift_metric(self, M, key=None) -> None:
        if key is not None and key == self._shift_key:
            return
        self.shift_metric = M
        self._shift_key = key

    def _reset_solve_info(self) -> None:
        """The per-solve keys of ``info`` before the next solve (see :class:`LinearSolver`)."""
        self.info.update(iterations=0, negative_curvature=False, sigma=0.0)


SOLVERS: dict[str, type] = {}


def register_solver(cls: type) -> type:
    """Class decorator: register a :class:`LinearSolver` backend under ``cls.name``."""
    SOLVERS[cls.name] = cls
    return cls


def solver_class(kind: str) -> type:
    """The backend registered as ``kind``; InputError naming the registered kinds otherwise."""
    if kind not in SOLVERS:
        raise InputError(f"linear solver = {kind!r}: must be one of {', '.join(sorted(SOLVERS))}")
    return SOLVERS[kind]
