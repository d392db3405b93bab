"""Multigrid pieces: the rigid-body near-nullspace of smoothed aggregation and the p-multigrid.

- :func:`rigid_body_modes`: the six rigid-body modes, near-nullspace of 3D elasticity for
  smoothed-aggregation AMG (Vanek, Mandel & Brezina, Computing 56 (1996) 179).
- :class:`PMultigrid`: two-level p-multigrid Hex20 -> Hex8 (Ronquist & Patera 1987; Brown et al.,
  "Performance portable solid mechanics via matrix-free p-multigrid", arXiv 2204.01722): the
  trilinear field on the corner nodes is contained in the 20-node serendipity space (which holds
  1, x, y, z, xy, yz, zx, xyz), its Hex20 nodal values are u(corner) at corners and the mean of the
  two end corners at mid-edge nodes, so the prolongation P (the element's ``coarse_prolongation``) is
  exact and the coarse operator is the Galerkin product A_c = P^T A P (the Hex8 stiffness
  integrated with the Hex20 quadrature of the fine tangent).  Constraints: a constrained coarse
  DOF only prolongs to constrained fine DOFs (:func:`.krylov.dof_prolongation`), so A_c is again
  "identity on the constraints" (up to a positive diagonal scaling).  A_c is solved by one
  V-cycle of pyamg smoothed aggregation with the six rigid-body modes of the corner nodes (or by
  a sparse LU below ``coarse_direct_below`` DOF).  One cycle: Chebyshev pre-smoothing
  (:class:`.smoothers.Chebyshev` of a relaxation: ``smoother`` "line", the vertical node lines of
  the box, or "node", the 3x3 nodal blocks; :data:`.smoothers.RELAXATIONS`), coarse correction
  P V(A_c) P^T r, Chebyshev post-smoothing (same polynomial: the cycle is symmetric, usable in CG).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse.linalg as spla

from ..threads import factor_threads
from .bsr import BSROperator, dirichlet_mask
from .krylov import dof_prolongation
from .smoothers import Chebyshev, get_relaxation


def rigid_body_modes(X: np.ndarray) -> np.ndarray:
    """(3 nnode, 6) near-nullspace of 3D elasticity at nodes X: 3 translations and the
    3 infinitesimal rotations w x (X - Xc) about the centroid (centred for conditioning)."""
    Xc = X - X.mean(axis=0)
    n = X.shape[0]
    B = np.zeros((3 * n, 6))
    B[0::3, 0] = B[1::3, 1] = B[2::3, 2] = 1.0
    x, y, z = Xc[:, 0], Xc[:, 1], Xc[:, 2]
    B[0::3, 3], B[1::3, 3] = -y, x  # about z
    B[0::3, 4], B[2::3, 4] = -z, x  # about y
    B[1::3, 5], B[2::3, 5] = -z, y  # about x
    return B


class PMultigrid:
    """Two-level p-multigrid preconditioner Hex20 -> Hex8 with SA-AMG (pyamg) on the coarse level.

    ``update(A)`` refreshes the fine level (Chebyshev smoother of the current matrix);
    ``build_coarse()`` recomputes A_c = P^T A P and its SA hierarchy (costly; reused across
    Newton iterations by :class:`.linsolve.PMGSolver`).  ``__call__(r)`` applies one cycle.
    """

    def __init__(self, mesh, node_map=None, degree: int = 3, theta: float = 0.05, max_coarse: int = 500,
                 coarse_cycle: str = "V", coarse_direct_below: int = 0, smoother: str = "line"):
        self.P_s, self.corner_nodes, self.Xc = mesh.element_type.coarse_prolongation(mesh, node_map)
        self.relaxation = get_relaxation(smoother)
        self.structure = self.relaxation.structure(mesh, node_map)  # once per mesh (the lines)
        self.coarse_direct_below = int(coarse_direct_below)
        self.degree, self.theta, self.max_coarse, self.coarse_cycle = degree, theta, max_coarse, coarse_cycle
        self.P = None
        self.ml = None
        self.times = {"fine_setup": 0.0, "coarse_setup": 0.0}

    def update(self, A: BSROperator) -> None:
        t0 = time.perf_counter()
        self.A = A
        self.smoother = Chebyshev(A, self.degree, relaxation=self.relaxation(A, self.structure))
        if self.P is None:
            fixed = dirichlet_mask(A)
            self.fixed = fixed
            self.P = dof_prolongation(self.P_s, fixed, self.corner_nodes)
            self.R = self.P.T.tocsr()
            # BSR(3) copies for the Galerkin product: BSR x BSR stays in BSR (sparsetools bsr_matmat), no
            # CSR copy of the fine tangent
            self.Pb = self.P.tobsr(blocksize=(3, 3))
            self.Rb = self.Pb.T.tobsr(blocksize=(3, 3))
        self.times["fine_setup"] = time.perf_counter() - t0

    def build_coarse(self) -> None:
        import pyamg

        t0 = time.perf_counter()
        self.ml = self._coarse = self.Ac = None  # the old hierarchy is not kept alive during the rebuild
        Ac = (self.Rb @ (self.A.A @ self.Pb)).tobsr(blocksize=(3, 3))
        Ac = 0.5 * (Ac + Ac.T)  # round-off symmetry of the triple product
        Ac = Ac.tobsr(blocksize=(3, 3))
        self.Ac = Ac
        if Ac.shape[0] < self.coarse_direct_below:  # exact coarse solve (sparse LU of the Hex8 operator)
            self.ml = None
            with factor_threads():
                self._coarse = spla.splu(Ac.tocsc()).solve
        else:
            self.ml = pyamg.smoothed_aggregation_solver(Ac, B=rigid_body_modes(self.Xc),
                                                        strength=("symmetric", {"theta": self.theta}),
                                                        max_coarse=self.max_coarse)
            self._coarse = self.ml.aspreconditioner(cycle=self.coarse_cycle)
        self.times["coarse_setup"] = time.perf_counter() - t0

    @property
    def info(self) -> dict:
        oc = self.ml.operator_complexity() if self.ml is not None else 1.0
        return {"levels": 1 + (len(self.ml.levels) if self.ml is not None else 1), "coarse_dof": int(self.Ac.shape[0]),
                "coarse": "lu" if self.ml is None else "sa",
                "operator_complexity": float(1.0 + oc * self.Ac.nnz / self.A.A.nnz),
                "lambda_max": self.smoother.lmax, "smoother": self.relaxation.name,
                "smoother_bytes": self.smoother.nbytes}

    def __call__(self, r: np.ndarray) -> np.ndarray:
        x = self.smoother.smooth(r)
        res = r - self.A @ x
        x += self.P @ self._coarse(self.R @ res)
        return self.smoother.smooth(r, x)

