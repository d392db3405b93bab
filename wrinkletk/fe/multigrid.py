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
from contextlib import contextmanager

import numpy as np

from ..threads import factor_threads
from .bsr import BSROperator, dirichlet_mask, shift_parts
from .galerkin import GalerkinProduct
from .krylov import dof_prolongation, pcg
from .smoothers import Chebyshev, get_relaxation
from .sparse_lu import symmetric_lu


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


DEGREE_LU, DEGREE_SA = 3, 4  # fine Chebyshev degree with the exact coarse LU / the SA-Krylov coarse solve


class PMultigrid:
    """Two-level p-multigrid preconditioner Hex20 -> Hex8; the Hex8 level solved exactly (sparse LU)
    or by a Krylov-accelerated smoothed-aggregation cycle.

    ``update(A)`` refreshes the fine level (Chebyshev smoother of the current matrix);
    ``build_coarse()`` recomputes A_c = P^T A P and its solver (costly; reused across Newton
    iterations by :class:`.linsolve.PMGSolver`).  ``__call__(r)`` applies one cycle.

    Coarse solve (``coarse``): below ``coarse_direct_below`` coarse DOF a sparse LU of A_c; above
    it, pyamg smoothed aggregation on A_c (rigid-body modes) whose finest-level smoother is the
    same Chebyshev-of-a-relaxation as the fine level (``smoother``: the Hex8 level has the vertical
    lines of the corner nodes), and

    - ``coarse_krylov = True`` (default): CG on A_c preconditioned by that SA V-cycle, to the
      relative residual ``coarse_rtol`` (at most ``coarse_maxiter`` iterations).  The coarse solve
      then adapts to the small eigenvalues that the confined film gives the wrinkle-like modes
      near the onset, which a fixed SA cycle resolves poorly (the two-level iteration count with
      it stays that of the exact coarse solve).  The preconditioner is then not a fixed linear
      operator (``variable``): the outer CG must be flexible (:func:`.krylov.pcg` with
      ``flexible=True``: the Polak-Ribiere beta; Notay, SIAM J. Sci. Comput. 22 (2000) 1444;
      the K-cycle of Notay & Vassilevski, Numer. Linear Algebra Appl. 15 (2008) 123), and
      methods that need a fixed preconditioner (MINRES, GMRES, Lanczos) use :meth:`fixed`;
    - ``coarse_krylov = False`` or inside :meth:`fixed`: one SA V-cycle (linear, symmetric).

    Fine smoother: Chebyshev of degree ``degree``; None (default) follows the coarse solve,
    :data:`DEGREE_LU` with the exact coarse LU (or a fixed SA cycle), :data:`DEGREE_SA` with the
    SA-Krylov coarse solve.
    With the exact coarse solve the outer iterations are cheap and degree 4's 10 % fewer of them do
    not pay for its extra smoothing (default cell, whole run: 101.5 s at 3, 111.6 s at 4); with the
    K-cycle every outer iteration costs a coarse Krylov solve, and degree 4 pays (L = 60 h, whole run,
    one invocation: 634.7 s / 1,461 Krylov iterations at 3, 593.2 s / 1,260 at 4; at rtol 1e-10 26-31
    CG iterations against 30-34; fe_at_scale.md, sections 13-14).

    Measurements: validation/report/fe/fe_coarse_solvers_a.md, fe_at_scale.md.
    """

    def __init__(self, mesh, node_map=None, degree: int | None = None, theta: float = 0.05, max_coarse: int = 500,
                 coarse_cycle: str = "V", coarse_direct_below: int = 0, smoother: str = "line",
                 coarse_krylov: bool = True, coarse_rtol: float = 0.1, coarse_maxiter: int = 60):
        self.P_s, self.corner_nodes, self.Xc = mesh.element_type.coarse_prolongation(mesh, node_map)
        self.relaxation = get_relaxation(smoother)
        self.structure = self.relaxation.structure(mesh, node_map)  # once per mesh (the lines)
        self.coarse_structure = self.relaxation.structure(_CoarseLattice(mesh, node_map, self.corner_nodes), None)
        self.coarse_direct_below = int(coarse_direct_below)
        if degree is None:  # the coarse operator has 3 DOF per corner node (build_coarse's choice, below)
            krylov_coarse = coarse_krylov and 3 * self.corner_nodes.size >= self.coarse_direct_below
            degree = DEGREE_SA if krylov_coarse else DEGREE_LU
        self.degree, self.theta, self.max_coarse, self.coarse_cycle = int(degree), theta, max_coarse, coarse_cycle
        self.coarse_krylov, self.coarse_rtol, self.coarse_maxiter = bool(coarse_krylov), float(coarse_rtol), int(coarse_maxiter)
        self.P = None
        self.ml = self.Ac_op = None
        self._lu = None
        self.coarse_nnz_lu = 0  # nnz of the coarse LU factor (SuperLU's count), 0 without one
        self._fixed = False
        self.coarse_iterations = 0  # inner CG iterations of the Krylov coarse solves so far
        self.times = {"fine_setup": 0.0, "coarse_setup": 0.0}

    def update(self, A: BSROperator) -> None:
        t0 = time.perf_counter()
        self.A = A
        self.smoother = Chebyshev(A, self.degree, relaxation=self.relaxation(A, self.structure))
        if self.P is None:
            fixed = dirichlet_mask(A)
            self.fixed_dofs = fixed
            self.P = dof_prolongation(self.P_s, fixed, self.corner_nodes)
            self.R = self.P.T.tocsr()
            base = shift_parts(A)[0]  # the pattern of the tangent (a shifted view shares it)
            self.galerkin = GalerkinProduct(self.P_s, fixed, self.corner_nodes, base.indptr, base.indices)
        self.times["fine_setup"] = time.perf_counter() - t0

    def build_coarse(self) -> None:
        t0 = time.perf_counter()
        # the old hierarchy (and the operator on its A_c) is not kept alive during the rebuild
        self.ml = self._lu = self._sa = self.Ac = self.Ac_op = None
        base, sigma, Mf = shift_parts(self.A)
        # P^T (A + sigma M_f) P in one fused pass, symmetric to round-off (.galerkin)
        self.Ac = Ac = self.galerkin(base.data, sigma, Mf)
        if Ac.shape[0] < self.coarse_direct_below:  # exact coarse solve (sparse LU of the Hex8 operator)
            with factor_threads():
                lu = symmetric_lu(Ac)
            self._lu, self.coarse_nnz_lu = lu.solve, int(lu.nnz)
        else:
            self._build_sa(Ac)
        self.times["coarse_setup"] = time.perf_counter() - t0

    def _build_sa(self, Ac) -> None:
        """SA hierarchy of A_c with the relaxation's Chebyshev smoother on its finest level."""
        import pyamg

        self.ml = pyamg.smoothed_aggregation_solver(Ac, B=rigid_body_modes(self.Xc),
                                                    strength=("symmetric", {"theta": self.theta}),
                                                    max_coarse=self.max_coarse)
        self.Ac_op = BSROperator(self.ml.levels[0].A)
        cheb = Chebyshev(self.Ac_op, 2, relaxation=self.relaxation(self.Ac_op, self.coarse_structure))

        def smooth(A, x, b):  # pyamg's smoother signature: x updated in place
            x[:] = cheb.smooth(b, x if x.any() else None)

        self.ml.levels[0].presmoother = self.ml.levels[0].postsmoother = smooth
        self._sa = self._v_cycle if self.coarse_cycle == "V" else self.ml.aspreconditioner(cycle=self.coarse_cycle)

    def _v_cycle(self, b: np.ndarray, lvl: int = 0) -> np.ndarray:
        """One SA V-cycle from x = 0 on level ``lvl`` of pyamg's hierarchy: the cycle of
        ``ml.aspreconditioner("V")`` (pyamg ``MultilevelSolver.solve`` with maxiter 1) without
        its two residual norms, and with the level-0 residual by the threaded BSR kernel (the
        rest of a pyamg level runs in scipy's serial products)."""
        lv = self.ml.levels
        if len(lv) == 1:
            return self.ml.coarse_solver(lv[0].A, b)
        x = np.zeros_like(b)
        lv[lvl].presmoother(lv[lvl].A, x, b)
        r = b - (self.Ac_op @ x if lvl == 0 else lv[lvl].A @ x)
        bc = lv[lvl].R @ r
        xc = self.ml.coarse_solver(lv[-1].A, bc) if lvl == len(lv) - 2 else self._v_cycle(bc, lvl + 1)
        x += lv[lvl].P @ xc
        lv[lvl].postsmoother(lv[lvl].A, x, b)
        return x

    @property
    def variable(self) -> bool:
        """Whether a cycle is a non-linear function of r (the Krylov coarse solve)."""
        return self._lu is None and self.coarse_krylov and not self._fixed

    @contextmanager
    def fixed(self):
        """Inside the block the cycle is a fixed linear operator (the SA V-cycle coarse solve)."""
        old, self._fixed = self._fixed, True
        try:
            yield self
        finally:
            self._fixed = old

    def _coarse(self, rc: np.ndarray) -> np.ndarray:
        if self._lu is not None:
            return self._lu(rc)
        if not self.variable:
            return self._sa(rc)
        x, ci = pcg(self.Ac_op, rc, self._sa, rtol=self.coarse_rtol, maxiter=self.coarse_maxiter)
        self.coarse_iterations += ci["iterations"]
        return x

    @property
    def info(self) -> dict:
        oc = self.ml.operator_complexity() if self.ml is not None else 1.0
        kind = "lu" if self._lu is not None else ("sa-cg" if self.coarse_krylov else "sa")
        return {"levels": 1 + (len(self.ml.levels) if self.ml is not None else 1), "coarse_dof": int(self.Ac.shape[0]),
                "coarse": kind, "operator_complexity": float(1.0 + oc * self.Ac.nnz / (9 * self.A.indices.size)),
                "lambda_max": self.smoother.lmax, "smoother": self.relaxation.name,
                "coarse_nnz_LU": self.coarse_nnz_lu if self._lu is not None else 0,
                "smoother_bytes": self.smoother.nbytes}

    def __call__(self, r: np.ndarray) -> np.ndarray:
        x = self.smoother.smooth(r)
        res = r - self.A @ x
        x += self.P @ self._coarse(self.R @ res)
        return self.smoother.smooth(r, x)


class _CoarseLattice:
    """The lattice of the Hex8 level's unknowns (corner nodes), as a relaxation's ``structure`` sees a
    mesh: ``lattice`` of the first mesh node of every coarse unknown (periodic images share it)."""

    def __init__(self, mesh, node_map, corner_nodes):
        nnode = mesh.lattice.shape[0]
        nmap = np.arange(nnode) if node_map is None else np.asarray(node_map, dtype=np.int64)
        rep = np.full(int(nmap.max()) + 1, -1, np.int64)
        rep[nmap[::-1]] = np.arange(nnode)[::-1]
        self.lattice = mesh.lattice[rep[corner_nodes]]
