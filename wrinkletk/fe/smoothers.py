"""Smoothers of the multigrid preconditioners: Chebyshev polynomials of a block relaxation.

One smoother application is the Chebyshev polynomial of degree k of D^-1 A, D a block diagonal
of A (the *relaxation*), on the interval [0.1, 1.1] lambda_max(D^-1 A), as PETSc's
KSPCHEBYSHEV default (``-ksp_chebyshev_esteig 0,0.1,0,1.1``; Adams, Brezina, Hu & Tuminaro,
J. Comput. Phys. 188 (2003) 593); lambda_max from the Lanczos tridiagonal of a few
D-preconditioned CG steps (:func:`.krylov.lanczos_lambda_max`); the iteration of Saad,
*Iterative Methods for Sparse Linear Systems*, 2nd ed., Alg. 12.1 (one A product per degree).
The polynomial is fixed, so pre- and post-smoothing are the same symmetric operator and a
V-cycle with them is SPD for SPD A (usable in CG).

Relaxations (:data:`RELAXATIONS`, the extension point; contract in :class:`Relaxation`):

- "node" (:class:`NodeBlockJacobi`): D the 3x3 nodal blocks (any mesh);
- "line" (:class:`LineBlockJacobi`): D the blocks of whole vertical node lines of the structured
  box (:mod:`.lines`): removes the error the thin stiff film couples through the thickness,
  which the nodal blocks leave (about 3x fewer CG iterations of the p-multigrid at the same
  cost per application, flat in size and modulus ratio: validation/report/fe/fe_line_smoother.md).

docs/physics.md, 'FE model'; docs/architecture.md, 'Extension points'.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numba import njit

from .bsr import BSROperator
from .krylov import lanczos_lambda_max
from .lines import LineBlocks, LineStructure


@njit(cache=True)
def _block_apply(Dinv, x, y):
    n = Dinv.shape[0]
    for i in range(n):
        b = Dinv[i]
        x0, x1, x2 = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        y[3 * i] = b[0, 0] * x0 + b[0, 1] * x1 + b[0, 2] * x2
        y[3 * i + 1] = b[1, 0] * x0 + b[1, 1] * x1 + b[1, 2] * x2
        y[3 * i + 2] = b[2, 0] * x0 + b[2, 1] * x1 + b[2, 2] * x2


def block_inverse(D: np.ndarray) -> np.ndarray:
    """Inverses of the 3x3 nodal blocks (a singular block -> pseudo-inverse, never a crash)."""
    try:
        return np.linalg.inv(D)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(D)


class Relaxation(Protocol):
    """Contract of a relaxation D^-1 (a class in :data:`RELAXATIONS`).

    - ``name``: its registry key (the scene's ``fe.smoother``);
    - ``structure(mesh, node_map)`` (classmethod): what it needs of the mesh, computed once per
      mesh (None if nothing); ``node_map`` the periodic mesh node -> unknown node map or None;
    - ``__init__(A, structure)``: built for a BSR(3) operator A (every Newton iteration);
    - ``solve(r)``: y = D^-1 r with D symmetric positive definite for an SPD A;
    - ``nbytes``: memory it holds.
    """

    name: str
    nbytes: int

    @classmethod
    def structure(cls, mesh, node_map): ...

    def solve(self, r: np.ndarray) -> np.ndarray: ...


RELAXATIONS: dict[str, type] = {}


def register_relaxation(cls: type) -> type:
    """Class decorator: add a relaxation to :data:`RELAXATIONS` under ``cls.name``."""
    RELAXATIONS[cls.name] = cls
    return cls


@register_relaxation
class NodeBlockJacobi:
    """D = the 3x3 nodal diagonal blocks of A."""

    name = "node"

    @classmethod
    def structure(cls, mesh, node_map):
        return None

    def __init__(self, A: BSROperator, structure=None):
        self.Dinv = block_inverse(A.block_diagonal())
        self.nbytes = int(self.Dinv.nbytes)

    def solve(self, r: np.ndarray) -> np.ndarray:
        y = np.empty_like(r)
        _block_apply(self.Dinv, np.ascontiguousarray(r), y)
        return y


@register_relaxation
class LineBlockJacobi:
    """D = the blocks of A over the vertical node lines (:class:`.lines.LineBlocks`); needs the
    mesh lattice of a structured box mesh."""

    name = "line"

    @classmethod
    def structure(cls, mesh, node_map):
        return LineStructure(mesh.lattice, node_map)

    def __init__(self, A: BSROperator, structure: LineStructure):
        self.blocks = LineBlocks(A, structure)
        self.nbytes = self.blocks.nbytes

    def solve(self, r: np.ndarray) -> np.ndarray:
        return self.blocks.solve(r)


def get_relaxation(name: str) -> type:
    """The relaxation class registered as ``name`` (ValueError naming the allowed ones)."""
    try:
        return RELAXATIONS[name]
    except KeyError:
        raise ValueError(f"relaxation {name!r}: allowed {', '.join(map(repr, RELAXATIONS))}") from None


class Chebyshev:
    """Chebyshev polynomial smoother of degree ``degree`` for D^-1 A.

    ``relaxation``: the D^-1 (a :class:`Relaxation` instance; default: the nodal blocks of A).
    Eigenvalue interval [lo, hi] lambda_max with lambda_max estimated by Lanczos
    (:func:`.krylov.lanczos_lambda_max`); iteration of Saad, Alg. 12.1 (one A product per degree).
    """

    def __init__(self, A: BSROperator, degree: int = 3, lo: float = 0.1, hi: float = 1.1, lanczos_steps: int = 12,
                 relaxation=None):
        self.A, self.degree = A, int(degree)
        self.relaxation = relaxation if relaxation is not None else NodeBlockJacobi(A)
        self.n = A.shape[0]
        lmax = lanczos_lambda_max(A, self.dinv, self.n, steps=lanczos_steps)
        self.lmax = lmax
        self.a, self.b = lo * lmax, hi * lmax

    @property
    def nbytes(self) -> int:
        return self.relaxation.nbytes

    def dinv(self, r: np.ndarray) -> np.ndarray:
        """The relaxation: D^-1 r."""
        return self.relaxation.solve(r)

    def smooth(self, b: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        theta, delta = 0.5 * (self.b + self.a), 0.5 * (self.b - self.a)
        sigma = theta / delta
        rho = 1.0 / sigma
        if x is None:
            x = np.zeros_like(b)
            r = b.copy()
        else:
            x = x.copy()
            r = b - self.A @ x
        d = self.dinv(r) / theta
        for k in range(self.degree):
            x += d
            if k == self.degree - 1:
                break
            r -= self.A @ d
            rho_new = 1.0 / (2.0 * sigma - rho)
            d = rho_new * rho * d + (2.0 * rho_new / delta) * self.dinv(r)
            rho = rho_new
        return x
