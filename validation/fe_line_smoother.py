"""Vertical line smoothers in the Hex20 -> Hex8 p-multigrid: CG iterations vs size and modulus ratio.

Research prototype for issue 16 item 1 (benchmark, not a test).  The line relaxation and its
Chebyshev smoother are now the library's (wrinkletk/fe/lines.py, smoothers.py); this script keeps
the variants that were measured and not adopted (line-SGS, in-plane semi-coarsening).

Matrices: the tangents of ``validation/fe_linear_solvers.py`` (:func:`fe_linear_solvers.tangent`:
homogeneous confined state, graded Hex20 bilayer, 3 film layers, dx = 2 h, depth 12 h,
rollers) at 0.9 eps_c (SPD) and, for ``--shifted``, at 1.1 eps_c: the flat state past the onset
is a saddle, the library's shift rule (:class:`wrinkletk.fe.linsolve.PMGSolver`, krylov "auto":
sigma = 2 max(-q, floor) from the first CG direction of negative curvature) gives sigma and
B = A + sigma I_f, SPD; CG is run on B (the systems the hierarchy is built from) and MINRES on A
with the cycle of B (the production "minres-shifted" path).  Right-hand side random, zero on the
constraints; CG to rtol 1e-8 (relative 2-norm), as in fe_linear_solvers.py.

Preconditioner: one cycle of the library's two-level p-multigrid
(:class:`wrinkletk.fe.krylov.PMultigrid`: Galerkin Hex8 coarse operator A_c = P^T A P solved
exactly by sparse LU, or by one SA-AMG V-cycle) with the fine smoother swapped:

- ``jacobi-cheb3``: today's smoother, Chebyshev(3) of D^-1 A, D the 3x3 nodal blocks,
  interval [0.1, 1.1] lambda_max (:class:`wrinkletk.fe.krylov.Chebyshev`);
- ``line-cheb<k>``: Chebyshev(k) of L^-1 A, L the block diagonal of A over vertical node
  lines (all DOFs of the nodes with one in-plane lattice position (I, J) of the doubled Hex20
  lattice: corner lines hold the corner and vertical mid-edge nodes, 2 nz + 1 nodes; lines
  with one odd in-plane index hold the horizontal mid-edge nodes, nz + 1 nodes).  Every line
  block is banded (nodes couple only inside an element: bandwidth 3 x 2 + 2 DOFs on corner
  lines, 3 + 2 on the others) and is Cholesky-factored once per set-up in band storage
  (a Numba kernel over all lines); its application is one forward/backward band solve per line;
- ``line-sgs``: block Gauss-Seidel over the lines (corner lines then mid-edge lines, lexicographic
  in (I, J)), forward as pre-smoother and backward as post-smoother: the cycle is symmetric and,
  for SPD A, positive definite (CG-safe).  One sweep costs one product with A plus the band solves.

Coarse solvers (``--coarse``): ``lu`` (exact Hex8 solve: isolates the smoother), ``sa`` (the
library's SA-AMG V-cycle on Hex8), ``semi`` (:class:`SemiCoarseningMG`: the Hex8 level coarsened 2x
in-plane only, bilinear in x, y and identity in z, line smoother on every level, LU at the bottom;
``--semi-gamma 2`` W-cycle, ``--semi-smooth-p`` SA-smoothed prolongator, ``--semi-coarse-max``),
``semi20`` (:class:`Hex20InPlaneMG`: the Hex20 box itself coarsened in-plane with the nested
serendipity interpolation, line smoothers, LU at the bottom).  ``--eps`` sets eps_p / eps_c of the
tangents below the onset.

Recorded per case: DOF, mu, state, smoother, coarse solver, CG iterations, set-up times (CPU),
solve time (CPU), CPU time per smoother application, per cycle and per product with A, memory of
the line factors.  ``--merge`` adds the rows of other runs' CSVs to the report (runs made into
separate folders); the report md keeps any text above its table marker.  Findings:
validation/report/fe/fe_line_smoother.md.

    NUMBA_NUM_THREADS=1 python validation/fe_line_smoother.py [--sizes 8 13 19 29] [--mu 5 100 1000]
        [--smoothers jacobi-cheb3 line-cheb2 line-sgs] [--coarse lu sa semi semi20] [--shifted 13]
        [--eps 0.9] [--merge other/fe_line_smoother.csv ...] [--out validation/report/fe]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fe_linear_solvers import tangent  # noqa: E402  (scene and tangent of the solver benchmark)

from wrinkletk.fe.bsr import BSROperator  # noqa: E402
from wrinkletk.fe.krylov import pcg, pminres  # noqa: E402
from wrinkletk.fe.lines import LineBlocks as _LibLineBlocks, LineStructure, band_solve  # noqa: E402
from wrinkletk.fe.multigrid import PMultigrid  # noqa: E402
from wrinkletk.fe.smoothers import Chebyshev, LineBlockJacobi  # noqa: E402
from wrinkletk.fe.linsolve import PMGSolver  # noqa: E402
from wrinkletk.fe.output import atomic_write_text, write_csv  # noqa: E402


# ---------------------------------------------------------------------------- line structure
# The line blocks are the library's (wrinkletk/fe/lines.py, from this prototype); the block Gauss-Seidel
# sweep below is measured here only.
@njit(cache=True)
def line_gs_sweep(indptr, indices, data, Lb, dofs, b, x, backward):
    """One block Gauss-Seidel sweep over the lines: x_l += A_l^-1 (b - A x)_l, line by line."""
    nl, n = dofs.shape
    v = np.empty(n)
    for t in range(nl):
        l = nl - 1 - t if backward else t
        for k in range(0, n, 3):
            i = dofs[l, k] // 3
            s0 = b[3 * i]
            s1 = b[3 * i + 1]
            s2 = b[3 * i + 2]
            for p in range(indptr[i], indptr[i + 1]):
                j = 3 * indices[p]
                x0, x1, x2 = x[j], x[j + 1], x[j + 2]
                B = data[p]
                s0 -= B[0, 0] * x0 + B[0, 1] * x1 + B[0, 2] * x2
                s1 -= B[1, 0] * x0 + B[1, 1] * x1 + B[1, 2] * x2
                s2 -= B[2, 0] * x0 + B[2, 1] * x1 + B[2, 2] * x2
            v[k], v[k + 1], v[k + 2] = s0, s1, s2
        band_solve(Lb[l], v)
        for k in range(n):
            x[dofs[l, k]] += v[k]


class LineBlocks(_LibLineBlocks):
    """The library's line blocks of a mesh (no periodic map here), with the factors as ``groups``."""

    def __init__(self, A: BSROperator, mesh):
        super().__init__(A, LineStructure(mesh.lattice))
        self.groups = self.factors


# ---------------------------------------------------------------------------- smoothers
class LineChebyshev(Chebyshev):
    """Chebyshev(degree) of L^-1 A (L: the line block diagonal): the library's smoother and relaxation."""

    def __init__(self, A: BSROperator, mesh, degree: int = 2):
        relax = LineBlockJacobi(A, LineStructure(mesh.lattice))
        super().__init__(A, degree, relaxation=relax)
        self.lines = relax.blocks


class LineGaussSeidel:
    """Block Gauss-Seidel over the vertical lines: forward sweep when called as pre-smoother
    (x None, as in PMultigrid.__call__), backward sweep as post-smoother (symmetric cycle)."""

    def __init__(self, A: BSROperator, mesh, sweeps: int = 1):
        self.A, self.sweeps = A, int(sweeps)
        self.lines = LineBlocks(A, mesh)
        self.lmax = np.nan

    def smooth(self, b: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        backward = x is not None
        x = np.zeros_like(b) if x is None else x.copy()
        b = np.ascontiguousarray(b)
        A = self.A
        groups = self.lines.groups[::-1] if backward else self.lines.groups
        for _ in range(self.sweeps):
            for Lb, dofs in groups:
                line_gs_sweep(A.indptr, A.indices, A.data, Lb, dofs, b, x, backward)
        return x


def make_smoother(name: str, A: BSROperator, mesh):
    if name.startswith("jacobi-cheb"):
        return Chebyshev(A, int(name[len("jacobi-cheb"):]))
    if name.startswith("line-cheb"):
        return LineChebyshev(A, mesh, int(name[len("line-cheb"):]))
    if name.startswith("line-sgs"):
        return LineGaussSeidel(A, mesh, int(name[len("line-sgs"):] or 1))
    raise ValueError(f"unknown smoother {name!r}")


# ---------------------------------------------------------------------------- in-plane coarsening
def inplane_prolongation(lat: np.ndarray):
    """Scalar prolongation of a full (I, J, K) node lattice coarsened 2x in I and J only (K kept):
    coarse indices 0, 2, 4, ... and the last one, linear interpolation in between (tensor product).
    Returns (P (n_fine, n_coarse) CSR, coarse lattice (n_coarse, 3), fine node of every coarse node)."""
    lat = lat.astype(np.int64)
    n = lat.max(axis=0) + 1
    lookup = -np.ones(tuple(n[::-1]), np.int64)
    lookup[lat[:, 2], lat[:, 1], lat[:, 0]] = np.arange(lat.shape[0])

    def axis_map(m):
        c = np.unique(np.r_[np.arange(0, m, 2), m - 1])
        pos = -np.ones(m, np.int64)
        pos[c] = np.arange(c.size)
        i = np.arange(m)
        lo = np.where(pos >= 0, pos, pos[np.maximum(i - 1, 0)])
        hi = np.where(pos >= 0, pos, pos[np.minimum(i + 1, m - 1)])
        w = np.where(pos >= 0, 1.0, 0.5)
        return c, lo, hi, w

    cI, loI, hiI, wI = axis_map(n[0])
    cJ, loJ, hiJ, wJ = axis_map(n[1])
    ncI, ncJ = cI.size, cJ.size
    rows, cols, vals = [], [], []
    f = np.arange(lat.shape[0])
    I, J, K = lat[:, 0], lat[:, 1], lat[:, 2]
    for ci, wi in ((loI[I], wI[I]), (hiI[I], np.where(loI[I] == hiI[I], 0.0, wI[I]))):
        for cj, wj in ((loJ[J], wJ[J]), (hiJ[J], np.where(loJ[J] == hiJ[J], 0.0, wJ[J]))):
            w = wi * wj
            ok = w > 0
            rows.append(f[ok]); cols.append(((K * ncJ + cj) * ncI + ci)[ok]); vals.append(w[ok])
    nc = ncI * ncJ * n[2]
    P = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(lat.shape[0], nc))
    kk, jj, ii = np.meshgrid(np.arange(n[2]), np.arange(ncJ), np.arange(ncI), indexing="ij")
    clat = np.stack((ii.ravel(), jj.ravel(), kk.ravel()), axis=1)
    fine_of = lookup[kk.ravel(), cJ[jj.ravel()], cI[ii.ravel()]]
    return P, clat, fine_of


EPS_BELOW = [0.9]  # set by --eps
SEMI = [3000, "line-sgs", 1, False]  # set by --semi-coarse-max, --semi-smoother, --semi-gamma, --semi-smooth-p


def smoothed_prolongation(A: BSROperator, P: sp.csr_matrix, ffix: np.ndarray, cfix: np.ndarray) -> sp.csr_matrix:
    """P = (I - omega D^-1 A) P_0 (one block-Jacobi step on the prolongator, as in smoothed aggregation;
    omega = 4 / (3 lambda_max(D^-1 A))); entries between a free and a constrained DOF are dropped."""
    from wrinkletk.fe.smoothers import block_inverse

    ch = Chebyshev(A, 1)
    Dinv = block_inverse(A.block_diagonal())
    nb = Dinv.shape[0]
    Db = sp.bsr_matrix((Dinv, np.arange(nb), np.arange(nb + 1)), shape=A.shape).tocsr()
    P = (P - (4.0 / (3.0 * ch.lmax)) * (Db @ (A.A.tocsr() @ P))).tocoo()
    keep = ffix[P.row] == cfix[P.col]
    return sp.csr_matrix((P.data[keep], (P.row[keep], P.col[keep])), shape=P.shape)


class _Lattice:
    def __init__(self, lattice):
        self.lattice = lattice


class SemiCoarseningMG:
    """V-cycle Hex20 -> Hex8 (the p-MG transfer of :class:`PMultigrid`) -> Hex8 coarsened 2x in-plane
    only, repeatedly, down to ``coarse_max`` DOF (sparse LU); Galerkin operators; on every level a
    vertical line smoother (the fine one given, line-SGS on the Hex8 levels: the columns of nodes).
    Pre-smoothing forward, post-smoothing backward: a symmetric cycle."""

    def __init__(self, pmg: PMultigrid, mesh, A: BSROperator, fine_smoother, coarse_max: int = 6000,
                 coarse_smoother: str = "line-sgs", gamma: int = 1, smooth_p: bool = False):
        from wrinkletk.fe.krylov import dof_prolongation

        self.gamma, self.smooth_p = int(gamma), bool(smooth_p)
        self.levels = [(A, fine_smoother, pmg.P, pmg.R)]
        Ac = pmg.galerkin(A.data)
        lat = mesh.lattice[pmg.corner_nodes] // 2
        cfix = pmg.fixed_dofs.reshape(-1, 3)[pmg.corner_nodes].reshape(-1)
        while True:
            Ac = (0.5 * (Ac + Ac.T)).tobsr(blocksize=(3, 3))
            Aop = BSROperator(Ac)
            if Ac.shape[0] <= coarse_max or min(lat[:, 0].max(), lat[:, 1].max()) < 2:
                break
            Ps, clat, fine_of = inplane_prolongation(lat)
            P = dof_prolongation(Ps, cfix, fine_of)
            if self.smooth_p:
                P = smoothed_prolongation(Aop, P, cfix, cfix.reshape(-1, 3)[fine_of].reshape(-1))
            Pb = P.tobsr(blocksize=(3, 3))
            self.levels.append((Aop, make_smoother(coarse_smoother, Aop, _Lattice(lat)), P, P.T.tocsr()))
            Ac = Pb.T.tobsr(blocksize=(3, 3)) @ (Ac @ Pb)
            lat, cfix = clat, cfix.reshape(-1, 3)[fine_of].reshape(-1)
        self.Ac = Ac
        self.lu = spla.splu(Ac.tocsc())
        self.smoother = fine_smoother

    @property
    def nbytes(self) -> int:
        return sum(getattr(lv[1], "lines").nbytes for lv in self.levels if hasattr(lv[1], "lines"))

    def _cycle(self, k: int, r: np.ndarray) -> np.ndarray:
        if k == len(self.levels):
            return self.lu.solve(r)
        A, S, P, R = self.levels[k]
        x = S.smooth(r)
        rc = R @ (r - A @ x)
        gamma = self.gamma if 0 < k < len(self.levels) - 1 else 1  # W-cycle below the Hex8 level
        e = self._cycle(k + 1, rc)
        for _ in range(gamma - 1):
            e += self._cycle(k + 1, rc - self.levels[k + 1][0] @ e)
        x += P @ e
        return S.smooth(r, x)

    def __call__(self, r: np.ndarray) -> np.ndarray:
        return self._cycle(0, r)


def hex20_inplane_prolongation(fine, coarse):
    """Scalar Hex20 -> Hex20 prolongation, ``coarse`` the box with half the columns in x and y and the
    same z levels: the coarse serendipity shape functions at the fine nodes (reference coordinates
    from the lattice).  Nested: a serendipity function restricted to a half-size axis-aligned
    sub-box is again serendipity there, so the coarse space is a subspace of the fine one and the
    in-plane interpolation is quadratic (no added bending locking, unlike the bilinear Hex8 one).
    Returns (P (n_fine, n_coarse) CSR, fine node of every coarse node)."""
    from wrinkletk.fe.elements import HEX20_OFFSETS, shape_hex20

    fl = fine.lattice.astype(np.int64)
    cl = coarse.lattice.astype(np.int64)
    ncx, ncy, nz = coarse.shape
    ex = np.minimum(fl[:, 0] // 4, ncx - 1)
    ey = np.minimum(fl[:, 1] // 4, ncy - 1)
    ez = np.minimum(fl[:, 2] // 2, nz - 1)
    xi = np.stack(((fl[:, 0] - 4 * ex) / 2.0 - 1.0, (fl[:, 1] - 4 * ey) / 2.0 - 1.0, (fl[:, 2] - 2 * ez) - 1.0), axis=1)
    N, _ = shape_hex20(xi)
    cshape = cl.max(axis=0) + 1
    clook = -np.ones(tuple(cshape[::-1]), np.int64)
    clook[cl[:, 2], cl[:, 1], cl[:, 0]] = np.arange(cl.shape[0])
    li = 2 * ex[:, None] + HEX20_OFFSETS[None, :, 0]
    lj = 2 * ey[:, None] + HEX20_OFFSETS[None, :, 1]
    lk = 2 * ez[:, None] + HEX20_OFFSETS[None, :, 2]
    cols = clook[lk, lj, li]
    rows = np.repeat(np.arange(fl.shape[0]), 20)
    keep = np.abs(N.ravel()) > 1e-13
    P = sp.csr_matrix((N.ravel()[keep], (rows[keep], cols.ravel()[keep])), shape=(fl.shape[0], cl.shape[0]))
    fshape = fl.max(axis=0) + 1
    flook = -np.ones(tuple(fshape[::-1]), np.int64)
    flook[fl[:, 2], fl[:, 1], fl[:, 0]] = np.arange(fl.shape[0])
    return P, flook[cl[:, 2], 2 * cl[:, 1], 2 * cl[:, 0]]


class Hex20InPlaneMG:
    """V-cycle over Hex20 boxes coarsened 2x in-plane only (quadratic interpolation,
    :func:`hex20_inplane_prolongation`), Galerkin operators, the same line smoother on every
    level, sparse LU on the coarsest (<= ``coarse_max`` DOF or an odd column count)."""

    def __init__(self, mesh, A: BSROperator, fine_smoother, smoother_name: str, fixed: np.ndarray,
                 coarse_max: int = 6000):
        from wrinkletk.fe import mesh as fm
        from wrinkletk.fe.krylov import dof_prolongation

        self.levels, self.smoother = [], fine_smoother
        m, S, Aop, ffix = mesh, fine_smoother, A, fixed
        t_max = 1.0 * mesh.Lx / mesh.shape[0]  # the substrate layer cap of fe_linear_solvers.tangent (max_aspect 1)
        while Aop.shape[0] > coarse_max and m.shape[0] % 2 == 0 and m.shape[1] % 2 == 0:
            nx, ny = m.shape[0] // 2, m.shape[1] // 2
            c = fm.box_mesh(m.Lx, m.Ly, m.depth, nx, ny, element="hex20", film_layers=m.shape[2] - m.n_sub,
                            grading=1.3, max_aspect=t_max / (m.Lx / nx))
            if not np.allclose(c.z_levels, m.z_levels):
                raise ValueError("coarse box: z levels differ")
            Ps, fine_of = hex20_inplane_prolongation(m, c)
            P = dof_prolongation(Ps, ffix, fine_of)
            Pb = P.tobsr(blocksize=(3, 3))
            self.levels.append((Aop, S, P, P.T.tocsr()))
            Ac = Pb.T.tobsr(blocksize=(3, 3)) @ (Aop.A @ Pb)
            Aop = BSROperator((0.5 * (Ac + Ac.T)).tobsr(blocksize=(3, 3)))
            m, ffix = c, ffix.reshape(-1, 3)[fine_of].reshape(-1)
            S = make_smoother(smoother_name, Aop, m)
        self.Ac = Aop.A
        self.lu = spla.splu(Aop.A.tocsc())

    @property
    def nbytes(self) -> int:
        return sum(lv[1].lines.nbytes for lv in self.levels if hasattr(lv[1], "lines"))

    def __call__(self, r: np.ndarray) -> np.ndarray:
        return self._v(0, r)

    def _v(self, k: int, r: np.ndarray) -> np.ndarray:
        if k == len(self.levels):
            return self.lu.solve(r)
        A, S, P, R = self.levels[k]
        x = S.smooth(r)
        x += P @ self._v(k + 1, R @ (r - A @ x))
        return S.smooth(r, x)


# ---------------------------------------------------------------------------- cases
def shifted_operator(mesh, A) -> tuple[BSROperator, float]:
    """The library's shift for an indefinite tangent: sigma and B = A + sigma I_f (PMGSolver, auto);
    sigma 0 and B = A when its CG solve met no direction of negative curvature."""
    s = PMGSolver(mesh, rtol=1e-8, krylov="auto", coarse_direct_below=10**9)
    s.setup(A)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    s.solve(b)
    return s.P_op, float(s.sigma)  # sigma 0: CG met no negative curvature (production then solves A by CG)


def timed(f, reps=3):
    """CPU seconds per call (one thread: less sensitive to the other jobs than the wall clock)."""
    f()  # first call outside the timing (Numba dispatch, caches)
    t0 = time.process_time()
    for _ in range(reps):
        f()
    return (time.process_time() - t0) / reps


def run_case(mesh, Aop: BSROperator, A_orig, pmg: PMultigrid, smoother: str, coarse: str, b, maxiter: int) -> dict:
    """One smoother in the cycle: set-up, CPU time per application, CG (and MINRES when shifted)."""
    t0 = time.process_time()
    sm = make_smoother(smoother, Aop, mesh)
    t_sm = time.process_time() - t0
    row = {}
    if coarse == "semi":
        t0 = time.process_time()
        prec = SemiCoarseningMG(pmg, mesh, Aop, sm, coarse_max=SEMI[0], coarse_smoother=SEMI[1], gamma=SEMI[2], smooth_p=SEMI[3])
        row.update(coarse_setup_s=round(time.process_time() - t0, 2), levels=len(prec.levels) + 1,
                   coarse_dof=prec.Ac.shape[0], coarse_factor_MB=round((prec.nbytes - sm.lines.nbytes) / 2**20, 1))
    elif coarse == "semi20":
        t0 = time.process_time()
        prec = Hex20InPlaneMG(mesh, Aop, sm, smoother, pmg.fixed_dofs, coarse_max=SEMI[0])
        row.update(coarse_setup_s=round(time.process_time() - t0, 2), levels=len(prec.levels) + 1,
                   coarse_dof=prec.Ac.shape[0], coarse_factor_MB=round((prec.nbytes - sm.lines.nbytes) / 2**20, 1))
    else:
        pmg.smoother = prec = sm
        prec = pmg
    t_apply = timed(lambda: sm.smooth(b))
    t_cycle = timed(lambda: prec(b))
    t0 = time.process_time()
    x, ci = pcg(Aop, b, prec, rtol=1e-8, maxiter=maxiter, stop_on_negative=False)
    row.update(cg_iterations=ci["iterations"], cg_converged=ci["converged"],
               cg_solve_s=round(time.process_time() - t0, 2))
    if A_orig is not None:  # shifted case: MINRES on A with the cycle of B (production path)
        t0 = time.process_time()
        x, mi = pminres(A_orig, b, prec, rtol=1e-8, maxiter=maxiter)
        row.update(minres_iterations=mi["iterations"], minres_converged=mi["converged"],
                   minres_solve_s=round(time.process_time() - t0, 2))
    lines = getattr(sm, "lines", None)
    row.update(smoother_setup_s=round(t_sm, 3), smoother_apply_s=round(t_apply, 4), cycle_s=round(t_cycle, 4),
               factor_MB=round(lines.nbytes / 2**20, 1) if lines else 0.0,
               non_spd_lines=lines.bad if lines else 0, lambda_max=round(float(sm.lmax), 3))
    return row


def coarse_label(coarse: str) -> str:
    """The coarse solver with its non-default semi-coarsening options, e.g. semi-W, semi-sP, semi-c8000."""
    if not coarse.startswith("semi"):
        return coarse
    cmax, sm, gamma, smooth_p = SEMI
    return coarse + ("-W" if gamma == 2 else "") + ("-sP" if smooth_p else "") + \
        (f"-c{cmax}" if cmax != 3000 else "") + (f"-{sm}" if sm != "line-sgs" else "")


def run_size(n: int, mu: float, state: str, smoothers, coarse: str, maxiter: int) -> list[dict]:
    """All smoothers on one tangent (size n, modulus ratio mu, state below|shifted)."""
    t0 = time.perf_counter()
    if state == "below":
        mesh, A, fixed = tangent(n, mu) if EPS_BELOW[0] == 0.9 else shifted_tangent(n, mu, EPS_BELOW[0])
    else:
        mesh, A, fixed = shifted_tangent(n, mu)
    t_asm = time.perf_counter() - t0
    A_orig, sigma, Aop = None, 0.0, BSROperator(A)
    if state != "below":
        Aop, sigma = shifted_operator(mesh, A)
        A_orig = BSROperator(A) if sigma > 0.0 else None
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    b[fixed] = 0.0
    pmg = PMultigrid(mesh, coarse_direct_below=10**9 if coarse == "lu" else 0, coarse_krylov=False)
    t0 = time.process_time()
    pmg.update(Aop)
    if coarse not in ("semi", "semi20"):
        pmg.build_coarse()
    t_coarse = time.process_time() - t0
    t_mv = timed(lambda: Aop @ b, reps=5)
    rows = []
    for name in smoothers:
        if coarse.startswith("semi") and name.startswith("jacobi"):
            continue  # the semi-coarsening hierarchy is a line-smoother design
        row = {"mu_ratio": mu, "n": n, "dof": A.shape[0], "nz": mesh.shape[2], "eps_over_epsc": EPS_BELOW[0] if state == "below" else 1.1, "state": state,
               "sigma": f"{sigma:.3g}", "smoother": name, "coarse": coarse_label(coarse),
               "coarse_dof": pmg.Ac.shape[0] if not coarse.startswith("semi") else "", "levels": 2 if coarse == "lu" else "",
               "coarse_setup_s": round(t_coarse, 2)}
        row.update(run_case(mesh, Aop, A_orig, pmg, name, coarse, b, maxiter))
        if coarse == "sa":
            row["levels"] = pmg.info["levels"]
        row.update(matvec_s=round(t_mv, 4), tangent_s=round(t_asm, 1), load_avg_1min=round(os.getloadavg()[0], 2))
        rows.append(row)
        print(row, flush=True)
    return rows


def shifted_tangent(n: int, mu: float, factor: float = 1.1):
    """Tangent of the flat state at ``factor`` eps_c, past the onset (indefinite): the steps of
    fe_linear_solvers.tangent (same mesh, assembler, state and constraints) with another strain."""
    from wrinkletk import theory
    from wrinkletk.fe import assembly as fa
    from wrinkletk.fe import bcs
    from wrinkletk.fe import elements as el
    from wrinkletk.fe import mesh as fm
    from wrinkletk.fe.states import homogeneous_displacement

    dx, depth = 2.0, 12.0
    m = fm.box_mesh(dx * n, dx * n, depth, n, n, element="hex20", film_layers=3, grading=1.3, max_aspect=1.0,
                    noise=0.01, seed=0)
    asm = fa.Assembler(m, el.element_rule("hex20"))
    eps = factor * theory.onset(mu).eps_c
    asm.set_layers(mu_f=mu, eps_p=eps)
    asm.assemble(homogeneous_displacement(m, theory.homogeneous_state(eps, mu).l))
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    return m, asm.matrix(), fixed


# ---------------------------------------------------------------------------- report
COLS = ["mu_ratio", "n", "dof", "nz", "eps_over_epsc", "state", "sigma", "smoother", "coarse", "levels", "coarse_dof", "cg_iterations",
        "cg_converged", "cg_solve_s", "minres_iterations", "minres_converged", "minres_solve_s", "smoother_setup_s",
        "smoother_apply_s", "cycle_s", "matvec_s", "factor_MB", "coarse_factor_MB", "non_spd_lines", "lambda_max", "tangent_s",
        "coarse_setup_s", "load_avg_1min"]


MARK = "<!-- measured table (rewritten by the script) -->"


def write_report(rows: list[dict], out: Path, argv) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = [{k: r.get(k, "") for k in COLS} for r in rows]
    write_csv(out / "fe_line_smoother.csv", rows)
    path = out / "fe_line_smoother.md"
    head = ["# Vertical line smoothers in the Hex20 -> Hex8 p-multigrid", ""]
    if path.exists() and MARK in path.read_text():  # keep the hand-written findings above the table
        head = [path.read_text().split(MARK)[0].rstrip("\n"), ""]
    md = head + [MARK, "",
                 "Script: `validation/fe_line_smoother.py` (its docstring: matrices, smoothers, cycle).",
                 "Command: `NUMBA_NUM_THREADS=1 python validation/fe_line_smoother.py " + " ".join(argv or []) + "`.",
                 "Times: CPU seconds of the one thread (time.process_time; tangent_s is wall-clock) on 2 cores "
                 "shared with other jobs (1-min load average per row): upper bounds, +-30 %.", ""] + pivot(rows) + ["", "All rows:", "", "| " + " | ".join(COLS) + " |",
                                               "|" + "---|" * len(COLS)]
    md += ["| " + " | ".join(str(r[k]) for k in COLS) + " |" for r in rows]
    atomic_write_text(path, "\n".join(md) + "\n")
    plot(rows, out / "fe_line_smoother.png")


def pivot(rows: list[dict]) -> list[str]:
    """CG iterations (MINRES on A in brackets for the shifted rows), one line per
    (eps/eps_c, coarse, smoother, mu), one column per DOF."""
    def key(r):
        return (str(r.get("eps_over_epsc") or (0.9 if r["state"] == "below" else 1.1)), r["state"], r["coarse"],
                r["smoother"], float(r["mu_ratio"]))

    dofs = sorted({int(r["dof"]) for r in rows})
    table: dict = {}
    for r in rows:
        v = str(r["cg_iterations"]) + ("" if str(r.get("cg_converged")) == "True" else "*")
        if r.get("minres_iterations") not in (None, ""):
            v += f" ({r['minres_iterations']})"
        table.setdefault(key(r), {})[int(r["dof"])] = v
    out = ["CG iterations to rtol 1e-8 (shifted rows: CG on B = A + sigma I_f, in brackets MINRES on A with the "
           "cycle of B; * not converged):", "",
           "| eps/eps_c | state | coarse | smoother | mu | " + " | ".join(f"{d:,} DOF" for d in dofs) + " |",
           "|" + "---|" * (5 + len(dofs))]
    for k in sorted(table):
        out.append("| " + " | ".join(str(x) for x in k[:4]) + f" | {k[4]:g} | "
                   + " | ".join(table[k].get(d, "") for d in dofs) + " |")
    return out


def plot(rows: list[dict], path: Path) -> None:
    """Iterations vs DOF at 0.9 eps_c: left the exact Hex8 coarse solve (the smoother alone), right the
    scalable coarse solvers; colour = smoother, line style = mu, marker = coarse solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    below = [r for r in rows if r["state"] == "below" and str(r.get("eps_over_epsc") or 0.9) == "0.9"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    smoothers = sorted({r["smoother"] for r in below})
    mus = sorted({float(r["mu_ratio"]) for r in below})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles, markers = ["-", "--", ":", "-."], {"lu": "o", "sa": "s", "semi": "^", "semi20": "v"}
    for ax, coarses, title in ((axes[0], ("lu",), "exact (LU) Hex8 coarse solve"),
                               (axes[1], ("sa", "semi", "semi20"), "scalable coarse solvers")):
        keys = sorted({(r["smoother"], float(r["mu_ratio"]), r["coarse"]) for r in below if r["coarse"] in coarses})
        for sm, mu, c in keys:
            pts = sorted((int(r["dof"]), int(r["cg_iterations"])) for r in below
                         if (r["smoother"], float(r["mu_ratio"]), r["coarse"]) == (sm, mu, c))
            ax.plot(*zip(*pts), marker=markers.get(c, "x"), ls=styles[mus.index(mu) % 4],
                    color=colors[smoothers.index(sm) % 10], label=f"{sm}, {c}, mu {mu:g}")
        ax.axhline(30, color="k", lw=0.8, alpha=0.5)
        ax.set_xscale("log")
        ax.set_xlabel("DOF (Hex20)")
        ax.set_title(f"p-MG Hex20 -> Hex8, 0.9 eps_c: {title}", fontsize=10)
        ax.legend(fontsize=6, ncol=2)
    axes[0].set_ylabel("CG iterations to rtol 1e-8")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def read_rows(path: Path) -> list[dict]:
    import csv

    with open(path) as f:
        rows = [dict(r) for r in csv.DictReader(f)]
    for r in rows:
        r.update(mu_ratio=float(r["mu_ratio"]), dof=int(r["dof"]), cg_iterations=int(r["cg_iterations"]))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[8, 13, 19, 29], help="none: no new runs")
    ap.add_argument("--mu", type=float, nargs="+", default=[5.0, 100.0, 1000.0])
    ap.add_argument("--smoothers", nargs="+", default=["jacobi-cheb3", "line-cheb2", "line-cheb3", "line-sgs"])
    ap.add_argument("--coarse", nargs="+", default=["lu"], choices=["lu", "sa", "semi", "semi20"])
    ap.add_argument("--shifted", type=int, nargs="*", default=[], help="sizes n of the 1.1 eps_c shifted cases")
    ap.add_argument("--maxiter", type=int, default=500)
    ap.add_argument("--eps", type=float, default=0.9, help="eps_p / eps_c of the 'below' tangents")
    ap.add_argument("--semi-coarse-max", type=int, default=3000, help="semi: sparse LU below this many DOF")
    ap.add_argument("--semi-smoother", default="line-sgs", help="semi: smoother of the Hex8 levels")
    ap.add_argument("--semi-gamma", type=int, default=1, help="semi: 1 V-cycle, 2 W-cycle below the Hex8 level")
    ap.add_argument("--semi-smooth-p", action="store_true", help="semi: block-Jacobi-smoothed in-plane prolongation")
    ap.add_argument("--append", action="store_true", help="add the rows to the existing CSV")
    ap.add_argument("--merge", nargs="*", default=[], help="CSV files of other runs whose rows are added first")
    ap.add_argument("--out", default="validation/report/fe")
    a = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    EPS_BELOW[0] = a.eps
    SEMI[:] = [a.semi_coarse_max, a.semi_smoother, a.semi_gamma, a.semi_smooth_p]
    rows: list[dict] = []
    sources = ([Path(a.out) / "fe_line_smoother.csv"] if a.append else []) + [Path(f) for f in a.merge]
    for src in sources:
        if src.exists():
            rows += read_rows(src)
    plan = [(n, mu, "below", c) for c in a.coarse for n in a.sizes for mu in a.mu]
    plan += [(n, mu, "shifted", c) for c in a.coarse for n in a.shifted for mu in a.mu]
    for n, mu, state, coarse in plan:
        rows += run_size(n, mu, state, a.smoothers, coarse, a.maxiter)
        write_report(rows, Path(a.out), argv)  # after every size: a killed run keeps its table
    if not plan and rows:
        write_report(rows, Path(a.out), argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
