"""Krylov solvers, smoothers and the p-multigrid preconditioner for Hex20 tangents.

Everything here works on the assembler's BSR(3) pattern (``indptr``, ``indices``,
``data`` (nnzb, 3, 3)) with Dirichlet rows/columns set to the identity (:mod:`.bcs`), so
the operator maps the free subspace to itself and is the identity on the constraints.

Pieces (each cited where it is defined):

- :func:`bsr_matvec`: y = A x, Numba ``prange`` over block rows (scipy's BSR product is
  single-threaded).
- :func:`pcg`: preconditioned conjugate gradients (Hestenes & Stiefel 1952; Saad,
  *Iterative Methods for Sparse Linear Systems*, 2nd ed., Alg. 9.1) that records the
  curvature p_k^T A p_k / p_k^T p_k of every search direction: A is SPD iff all such
  quotients are positive for every Krylov space, so p^T A p <= 0 proves A indefinite
  (Steihaug 1983; the "negative curvature" exit of truncated-Newton / trust-region CG).
  The direction is returned so that a caller can use it (bifurcation indicator).
- :class:`Chebyshev`: polynomial smoother for D^-1 A, D the 3x3 nodal block diagonal
  (block Jacobi), on the interval [0.1, 1.1] lambda_max(D^-1 A) as in PETSc's
  KSPCHEBYSHEV default (``-ksp_chebyshev_esteig 0,0.1,0,1.1``; Adams, Brezina, Hu &
  Tuminaro, J. Comput. Phys. 188 (2003) 593).  lambda_max from the Lanczos tridiagonal of
  a few block-Jacobi PCG steps (Saad Sec. 6.7.3: T_jj = 1/alpha_j + beta_{j-1}/alpha_{j-1},
  T_j,j+1 = sqrt(beta_j)/alpha_j).
- :class:`PMultigrid`: two-level p-multigrid Hex20 -> Hex8 (Ronquist & Patera 1987;
  Brown et al., "Performance portable solid mechanics via matrix-free p-multigrid",
  arXiv 2204.01722): the trilinear field on the corner nodes is contained in the 20-node
  serendipity space (which holds 1, x, y, z, xy, yz, zx, xyz), its Hex20 nodal values are
  u(corner) at corners and the mean of the two end corners at mid-edge nodes, so the
  prolongation P is exact and the coarse operator is the Galerkin product
  A_c = P^T A P (the Hex8 stiffness integrated with the Hex20 quadrature of the fine
  tangent).  Constraints: a constrained coarse DOF only prolongs to constrained fine DOFs,
  so A_c is again "identity on the constraints" (up to a positive diagonal scaling).
  A_c is solved by one V-cycle of pyamg smoothed aggregation with the six rigid-body
  modes of the corner nodes (Vanek, Mandel & Brezina, Computing 56 (1996) 179).  One
  cycle: Chebyshev pre-smoothing, coarse correction P V(A_c) P^T r, Chebyshev
  post-smoothing (same polynomial: the cycle is symmetric, usable in CG).
- :func:`smallest_eigenpairs`: LOBPCG (Knyazev, SIAM J. Sci. Comput. 23 (2001) 517) for the
  smallest eigenvalues of the free-free block with the same preconditioner: a negative
  one is the bifurcation indicator of the tangent.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange


# ---------------------------------------------------------------------------- BSR kernels
PARALLEL_MATVEC_DOF = 2_000_000  # measured: serial is faster up to 1e5 DOF with the 2 cores shared
def _bsr_matvec_kernel(indptr, indices, data, x, y):
    """y = A x on BSR(3) arrays, one block row per (p)range iteration."""
    nb = indptr.shape[0] - 1
    for i in prange(nb):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = 3 * indices[p]
            x0, x1, x2 = x[j], x[j + 1], x[j + 2]
            b = data[p]
            s0 += b[0, 0] * x0 + b[0, 1] * x1 + b[0, 2] * x2
            s1 += b[1, 0] * x0 + b[1, 1] * x1 + b[1, 2] * x2
            s2 += b[2, 0] * x0 + b[2, 1] * x1 + b[2, 2] * x2
        y[3 * i] = s0
        y[3 * i + 1] = s1
        y[3 * i + 2] = s2


_bsr_matvec = njit(cache=True)(_bsr_matvec_kernel)  # prange = range without parallel=True
_bsr_matvec_par = njit(parallel=True)(_bsr_matvec_kernel)


@njit(cache=True)
def _block_apply(Dinv, x, y):
    n = Dinv.shape[0]
    for i in range(n):
        b = Dinv[i]
        x0, x1, x2 = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        y[3 * i] = b[0, 0] * x0 + b[0, 1] * x1 + b[0, 2] * x2
        y[3 * i + 1] = b[1, 0] * x0 + b[1, 1] * x1 + b[1, 2] * x2
        y[3 * i + 2] = b[2, 0] * x0 + b[2, 1] * x1 + b[2, 2] * x2


class BSROperator:
    """y = A x for a BSR(3) matrix (shares the arrays); counts the products in ``n_matvec``."""

    def __init__(self, A: sp.spmatrix):
        if not (sp.issparse(A) and A.format == "bsr" and A.blocksize == (3, 3)):
            A = sp.bsr_matrix(A, blocksize=(3, 3))
        A.sort_indices()
        self.A = A
        self.indptr = A.indptr.astype(np.int64) if A.indptr.dtype != np.int32 else A.indptr
        self.indices = A.indices
        self.data = np.ascontiguousarray(A.data)
        self.shape = A.shape
        self.n_matvec = 0
        # threads pay off only on large matrices (and hurt on an oversubscribed machine)
        self.parallel = self.shape[0] >= PARALLEL_MATVEC_DOF

    def matvec(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        y = np.empty(self.shape[0]) if out is None else out
        kern = _bsr_matvec_par if self.parallel else _bsr_matvec
        kern(self.indptr, self.indices, self.data, np.ascontiguousarray(x, dtype=np.float64), y)
        self.n_matvec += 1
        return y

    __matmul__ = matvec

    def block_diagonal(self) -> np.ndarray:
        """(nb, 3, 3) diagonal blocks."""
        nb = self.shape[0] // 3
        rows = np.repeat(np.arange(nb), np.diff(self.indptr))
        pos = np.flatnonzero(self.indices == rows)
        D = np.zeros((nb, 3, 3))
        D[rows[pos]] = self.data[pos]
        return D


def block_inverse(D: np.ndarray) -> np.ndarray:
    """Inverses of the 3x3 nodal blocks (a singular block -> pseudo-inverse, never a crash)."""
    try:
        return np.linalg.inv(D)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(D)


# ---------------------------------------------------------------------------- CG
def pcg(A, b, M=None, x0=None, rtol=1e-8, maxiter=2000, stop_on_negative=True):
    """Preconditioned CG on A x = b; returns (x, info).

    info: iterations, residual (||r|| / ||b||, 2-norm), converged, residuals (list),
    min_curvature = min_k p_k^T A p_k / p_k^T p_k, negative_curvature (bool),
    direction (the first p with p^T A p <= 0, or None).  With ``stop_on_negative`` CG stops
    at the first non-positive curvature (its iterate is then not a solution).
    """
    n = b.shape[0]
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=np.float64)
    r = b - A @ x if x0 is not None else b.copy()
    bnorm = float(np.linalg.norm(b))
    info = {"iterations": 0, "converged": False, "min_curvature": np.inf, "negative_curvature": False,
            "direction": None, "residuals": []}
    if bnorm == 0.0:
        info.update(converged=True, residual=0.0)
        return np.zeros(n), info
    res = [float(np.linalg.norm(r)) / bnorm]
    z = M(r) if M is not None else r.copy()
    p = z.copy()
    rz = float(r @ z)
    k = 0
    while res[-1] > rtol and k < maxiter:
        Ap = A @ p
        pAp = float(p @ Ap)
        curv = pAp / float(p @ p)
        info["min_curvature"] = min(info["min_curvature"], curv)
        if pAp <= 0.0:
            info["negative_curvature"] = True
            info["direction"] = p.copy()
            if stop_on_negative:
                break
        alpha = rz / pAp
        x += alpha * p
        r -= alpha * Ap
        k += 1
        res.append(float(np.linalg.norm(r)) / bnorm)
        if res[-1] <= rtol:
            break
        z = M(r) if M is not None else r
        rz_new = float(r @ z)
        p *= rz_new / rz
        p += z
        rz = rz_new
    info.update(iterations=k, residual=res[-1], converged=res[-1] <= rtol, residuals=res)
    return x, info


def krylov_solve(A, b, M, method="auto", rtol=1e-8, maxiter=2000, x0=None):
    """Solve A x = b with ``method`` in {"cg", "minres", "gmres", "auto"}.

    ``maxiter`` bounds the total number of Krylov iterations of all methods together.
    "auto": CG; if a search direction has p^T A p <= 0 (the tangent is indefinite, e.g.
    past a bifurcation without stabilisation) the solve continues from the CG iterate with
    GMRES (restart 100; Saad & Schultz 1986), which needs no definiteness; the negative
    curvature is reported in the returned info.  "minres" (Paige & Saunders 1975) needs an
    SPD preconditioner: a multigrid cycle built from an indefinite matrix need not be one
    (Chebyshev of D^-1 A with negative eigenvalues, indefinite coarse operator); when scipy
    detects that, the solve is redone with GMRES and the method is "minres->gmres".
    "gmres" accepts any preconditioner.  Returns (x, info) with info keys method,
    iterations (total Krylov iterations), residual, converged, min_curvature,
    negative_curvature, direction.
    """
    n = b.shape[0]
    info = {"min_curvature": np.nan, "negative_curvature": False, "direction": None}
    total = 0
    if method in ("cg", "auto"):
        x, ci = pcg(A, b, M, x0=x0, rtol=rtol, maxiter=maxiter, stop_on_negative=(method == "auto"))
        info.update(min_curvature=ci["min_curvature"], negative_curvature=ci["negative_curvature"],
                    direction=ci["direction"])
        total = ci["iterations"]
        if ci["converged"] or method == "cg":
            info.update(method="cg", iterations=total, residual=ci["residual"], converged=ci["converged"])
            return x, info
        x0, method = x, "gmres"
    op = spla.LinearOperator((n, n), matvec=lambda v: A @ v, dtype=np.float64)
    Mop = spla.LinearOperator((n, n), matvec=M, dtype=np.float64) if M is not None else None
    count = [0]

    def cb(_):
        count[0] += 1

    bn = float(np.linalg.norm(b)) or 1.0
    restart = 100

    def gmres():
        # scipy's gmres counts restart cycles in maxiter: cap the inner iterations at what is left
        left = max(1, maxiter - total - count[0])
        return spla.gmres(op, b, x0=x0, M=Mop, rtol=rtol, atol=0.0, restart=min(restart, left),
                          maxiter=max(1, -(-left // restart)), callback=cb, callback_type="pr_norm")

    if method == "minres":
        try:
            x, flag = spla.minres(op, b, x0=x0, M=Mop, rtol=rtol, maxiter=maxiter, callback=cb)
        except ValueError:  # scipy: the preconditioner is not SPD (built from an indefinite matrix)
            method = "minres->gmres"
            total += count[0]
            count[0] = 0
            x, flag = gmres()
    elif method == "gmres":
        x, flag = gmres()
    else:
        raise ValueError(f"unknown Krylov method {method!r}")
    resid = float(np.linalg.norm(b - A @ x)) / bn
    info.update(method=("cg+" if total and not method.startswith("minres") else "") + method, iterations=total + count[0], residual=resid,
                converged=flag == 0 or resid <= rtol)
    return x, info


# ---------------------------------------------------------------------------- MINRES
def pminres(A, b, M=None, x0=None, rtol=1e-8, maxiter=2000):
    """Preconditioned MINRES (Paige & Saunders, SIAM J. Numer. Anal. 12 (1975) 617) for a
    symmetric, possibly indefinite A with an SPD preconditioner M ~ A^-1; returns (x, info).

    Recurrences as in Elman, Silvester & Wathen, *Finite Elements and Fast Iterative
    Solvers*, Alg. 2.4 (the Lanczos process for M A in the M^-1 inner product, QR of the
    tridiagonal T_k by Givens rotations): x_k minimises ||b - A x||_M over x0 + K_k(M A, M r0).
    Stop: the recurred residual ||r_k||_M falls below rtol ||b||_2 ||r0||_M / ||r0||_2 (the
    M-norm measured against the 2-norm on r0); then the true residual ||b - A x||_2 /
    ||b||_2 is checked and, if above rtol, the iteration restarts from x (counted in
    ``maxiter``).  r^T M r < 0 proves M indefinite: the solve stops with
    ``indefinite_preconditioner`` (the caller must build M from a definite matrix).  A
    restart that does not halve the true residual ends the solve with ``stagnated``: the
    attainable accuracy of the recurrences (~ eps ||A|| ||x|| / ||b||, large for a nearly
    singular A near a bifurcation) is above rtol.

    Inertia: the Ritz values of T_k (Lanczos matrix of M^1/2 A M^1/2, congruent to A for M
    SPD) lie in its spectrum, and by Sylvester's law of inertia M^1/2 A M^1/2 has as many
    negative eigenvalues as A: a negative Ritz value proves A indefinite.  ``min_ritz`` is
    the smallest Ritz value of the last Lanczos run (an upper bound of lambda_min(M A)).
    info: iterations, residual (true, relative), converged, min_ritz, negative_curvature
    (min_ritz < 0), indefinite_preconditioner, stagnated, restarts.
    """
    from scipy.linalg import eigvalsh_tridiagonal

    n = b.shape[0]
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=np.float64)
    bn = float(np.linalg.norm(b)) or 1.0
    apply_m = (lambda r: M(r)) if M is not None else (lambda r: r.copy())
    info = {"iterations": 0, "restarts": -1, "indefinite_preconditioner": False, "min_ritz": np.nan}
    total = 0
    res = float(np.linalg.norm(b - A @ x)) / bn
    res_prev = np.inf
    info["stagnated"] = False
    while res > rtol and total < maxiter and not info["indefinite_preconditioner"]:
        if res > 0.5 * res_prev:  # a restart gained less than x2: the attainable accuracy is reached
            info["stagnated"] = True
            break
        res_prev = res
        info["restarts"] += 1
        r1 = b - A @ x
        y = apply_m(r1)
        beta1 = float(r1 @ y)
        if beta1 < 0.0:
            info["indefinite_preconditioner"] = True
            break
        beta1 = np.sqrt(beta1)
        if beta1 == 0.0:
            break
        stop = rtol * bn * beta1 / float(np.linalg.norm(r1))
        oldb, beta, dbar, epsln, phibar = 0.0, beta1, 0.0, 0.0, beta1
        cs, sn = -1.0, 0.0
        w = np.zeros(n)
        w2 = np.zeros(n)
        r2 = r1.copy()
        alphas, betas = [], []
        k = 0
        while total < maxiter:
            v = y / beta
            y = A @ v
            if k > 0:
                y -= (beta / oldb) * r1
            alfa = float(v @ y)
            y -= (alfa / beta) * r2
            r1, r2 = r2, y
            y = apply_m(r2)
            oldb = beta
            beta2 = float(r2 @ y)
            if beta2 < 0.0:
                info["indefinite_preconditioner"] = True
                break
            beta = np.sqrt(beta2)
            alphas.append(alfa)
            betas.append(beta)
            oldeps = epsln
            delta = cs * dbar + sn * alfa
            gbar = sn * dbar - cs * alfa
            epsln = sn * beta
            dbar = -cs * beta
            gamma = max(np.hypot(gbar, beta), np.finfo(float).eps)
            cs, sn = gbar / gamma, beta / gamma
            phi = cs * phibar
            phibar = sn * phibar
            w1, w2 = w2, w
            w = (v - oldeps * w1 - delta * w2) / gamma
            x += phi * w
            k += 1
            total += 1
            if phibar <= stop or beta == 0.0:
                break
        if alphas:
            ev = eigvalsh_tridiagonal(np.array(alphas), np.array(betas[:-1]), select="i", select_range=(0, 0))
            info["min_ritz"] = float(ev[0]) if np.isnan(info["min_ritz"]) else min(info["min_ritz"], float(ev[0]))
        res = float(np.linalg.norm(b - A @ x)) / bn
    info.update(iterations=total, residual=res, converged=res <= rtol,
                negative_curvature=bool(info["min_ritz"] < 0.0), restarts=max(info["restarts"], 0))
    return x, info


# ---------------------------------------------------------------------------- smoothers
def lanczos_lambda_max(A, Dinv_apply, n, steps=12, seed=0) -> float:
    """Largest eigenvalue of D^-1 A (A, D SPD) from the Lanczos tridiagonal of block-Jacobi PCG."""
    rng = np.random.default_rng(seed)
    b = rng.standard_normal(n)
    x = np.zeros(n)
    r = b.copy()
    z = Dinv_apply(r)
    p = z.copy()
    rz = float(r @ z)
    alphas, betas = [], []
    for _ in range(steps):
        Ap = A @ p
        pAp = float(p @ Ap)
        if pAp <= 0 or rz <= 0:
            break
        a = rz / pAp
        x += a * p
        r -= a * Ap
        z = Dinv_apply(r)
        rz_new = float(r @ z)
        alphas.append(a)
        betas.append(rz_new / rz)
        rz = rz_new
        p = z + betas[-1] * p
    m = len(alphas)
    if m == 0:
        return 2.0
    T = np.zeros((m, m))
    for j in range(m):
        T[j, j] = 1.0 / alphas[j] + (betas[j - 1] / alphas[j - 1] if j > 0 else 0.0)
        if j + 1 < m:
            T[j, j + 1] = T[j + 1, j] = np.sqrt(max(betas[j], 0.0)) / alphas[j]
    return float(np.linalg.eigvalsh(T)[-1])


class Chebyshev:
    """Chebyshev polynomial smoother of degree ``degree`` for D^-1 A (D: 3x3 block diagonal).

    Eigenvalue interval [lo, hi] lambda_max with lambda_max estimated by Lanczos
    (:func:`lanczos_lambda_max`); iteration of Saad, Alg. 12.1 (one A product per degree).
    """

    def __init__(self, A: BSROperator, degree: int = 3, lo: float = 0.1, hi: float = 1.1, lanczos_steps: int = 12):
        self.A, self.degree = A, int(degree)
        self.Dinv = block_inverse(A.block_diagonal())
        self.n = A.shape[0]
        lmax = lanczos_lambda_max(A, self.dinv, self.n, steps=lanczos_steps)
        self.lmax = lmax
        self.a, self.b = lo * lmax, hi * lmax

    def dinv(self, r: np.ndarray) -> np.ndarray:
        y = np.empty_like(r)
        _block_apply(self.Dinv, np.ascontiguousarray(r), y)
        return y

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


# ---------------------------------------------------------------------------- p-multigrid
@njit(cache=True)
def _bsr_diag_and_abs_row_sums(indptr, indices, data):
    """Per scalar row of a BSR(3) matrix: the diagonal entry and the sum of |a_ij| (no copy of A)."""
    nb = indptr.shape[0] - 1
    diag = np.zeros(3 * nb)
    absrow = np.zeros(3 * nb)
    for i in range(nb):
        for p in range(indptr[i], indptr[i + 1]):
            b = data[p]
            for r in range(3):
                absrow[3 * i + r] += abs(b[r, 0]) + abs(b[r, 1]) + abs(b[r, 2])
            if indices[p] == i:
                for r in range(3):
                    diag[3 * i + r] += b[r, r]
    return diag, absrow


def dirichlet_mask(A: BSROperator, tol: float = 0.0) -> np.ndarray:
    """DOFs whose row is the identity row (diag 1, no off-diagonal entry): the constraints.

    Read from the BSR blocks directly (a CSR copy and its abs() were 216 B per block, 0.9 GB
    of the 1.9 GB peak at 248k Hex20 DOF)."""
    diag, absrow = _bsr_diag_and_abs_row_sums(A.indptr, A.indices, A.data)
    return (diag == 1.0) & (np.abs(absrow - 1.0) <= tol)


def free_metric_blocks(indptr, indices, data, free: np.ndarray) -> np.ndarray:
    """Block values of M_f, the metric M with the rows and columns of the constrained DOFs zeroed
    (``free``: mask of the DOFs), on the block pattern (indptr, indices): ``data`` (nnzb, 3, 3) is
    multiplied in place and returned; ``data`` None: M = the identity (on the block diagonal).  The
    metric of the shifted operators A + sigma M_f (:mod:`.linsolve`, :mod:`.petsc_solver`)."""
    nb = len(indptr) - 1
    rows = np.repeat(np.arange(nb), np.diff(indptr))
    if data is None:
        data = np.zeros((len(indices), 3, 3))
        data[np.flatnonzero(indices == rows)] = np.eye(3)
    fr = np.asarray(free).reshape(-1, 3).astype(np.float64)
    data *= fr[rows][:, :, None]  # in place: no (nnzb, 3, 3) temporaries
    del rows
    data *= fr[indices][:, None, :]
    return data


def dof_prolongation(P_s: sp.csr_matrix, fine_fixed: np.ndarray, coarse_corner_fine_node: np.ndarray) -> sp.csr_matrix:
    """DOF-level prolongation kron(P_s, I_3) with the entries (free fine DOF, constrained
    coarse DOF) removed; a coarse DOF is constrained iff its corner's fine DOF is."""
    P = sp.kron(P_s, sp.identity(3, format="csr"), format="coo")
    cfix = fine_fixed.reshape(-1, 3)[coarse_corner_fine_node].reshape(-1)
    keep = ~(~fine_fixed[P.row] & cfix[P.col])
    return sp.csr_matrix((P.data[keep], (P.row[keep], P.col[keep])), shape=P.shape)


class PMultigrid:
    """Two-level p-multigrid preconditioner Hex20 -> Hex8 with SA-AMG (pyamg) on the coarse level.

    ``update(A)`` refreshes the fine level (Chebyshev smoother of the current matrix);
    ``build_coarse()`` recomputes A_c = P^T A P and its SA hierarchy (costly; reused across
    Newton iterations by :class:`.linsolve.PMGSolver`).  ``__call__(r)`` applies one cycle.
    """

    def __init__(self, mesh, node_map=None, degree: int = 3, theta: float = 0.05, max_coarse: int = 500,
                 coarse_cycle: str = "V", coarse_direct_below: int = 0):
        self.P_s, self.corner_nodes, self.Xc = mesh.element_type.coarse_prolongation(mesh, node_map)
        self.coarse_direct_below = int(coarse_direct_below)
        self.degree, self.theta, self.max_coarse, self.coarse_cycle = degree, theta, max_coarse, coarse_cycle
        self.P = None
        self.ml = None
        self.times = {"fine_setup": 0.0, "coarse_setup": 0.0}

    def update(self, A: BSROperator) -> None:
        t0 = time.perf_counter()
        self.A = A
        self.smoother = Chebyshev(A, self.degree)
        if self.P is None:
            fixed = dirichlet_mask(A)
            self.fixed = fixed
            self.P = dof_prolongation(self.P_s, fixed, self.corner_nodes)
            self.R = self.P.T.tocsr()
            # BSR(3) copies for the Galerkin product: BSR x BSR stays in BSR (sparsetools bsr_matmat), no
            # CSR copy of the fine tangent (measured at 31k DOF: peak 31 MB instead of 81 MB, 0.20 s vs 0.33 s)
            self.Pb = self.P.tobsr(blocksize=(3, 3))
            self.Rb = self.Pb.T.tobsr(blocksize=(3, 3))
        self.times["fine_setup"] = time.perf_counter() - t0

    def build_coarse(self) -> None:
        import pyamg

        from .linsolve import rigid_body_modes

        t0 = time.perf_counter()
        self.ml = self._coarse = self.Ac = None  # the old hierarchy is not kept alive during the rebuild
        Ac = (self.Rb @ (self.A.A @ self.Pb)).tobsr(blocksize=(3, 3))
        Ac = 0.5 * (Ac + Ac.T)  # round-off symmetry of the triple product
        Ac = Ac.tobsr(blocksize=(3, 3))
        self.Ac = Ac
        if Ac.shape[0] < self.coarse_direct_below:  # exact coarse solve (sparse LU of the Hex8 operator)
            self.ml = None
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
                "lambda_max": self.smoother.lmax}

    def __call__(self, r: np.ndarray) -> np.ndarray:
        x = self.smoother.smooth(r)
        res = r - self.A @ x
        x += self.P @ self._coarse(self.R @ res)
        return self.smoother.smooth(r, x)


# ---------------------------------------------------------------------------- eigenvalues
def smallest_eigenpairs(A, M=None, free: np.ndarray | None = None, k: int = 2, B=None, tol: float = 1e-6,
                        maxiter: int = 200, seed: int = 0, guard: int = 3):
    """k smallest eigenpairs of the free-free block of A (A with identity Dirichlet rows),
    by LOBPCG preconditioned with M; B optional SPD metric (e.g. M*).  Iterates are kept in
    the free subspace (zero on the constraints), so the unit eigenvalues of the constraint
    rows never appear; ``guard`` extra block vectors speed up clustered spectra.  M should
    be SPD: build it from a definite matrix (e.g. the hierarchy of the last stable state,
    reused), not from an indefinite one.  Returns (eigenvalues (k,), vectors (n, k), iterations)."""
    n = A.shape[0]
    free = np.ones(n, bool) if free is None else free
    proj = free.astype(np.float64)

    def aop(X):
        X = np.asarray(X).reshape(n, -1)
        return np.column_stack([proj * (A @ (proj * X[:, j])) for j in range(X.shape[1])])

    def mop(X):
        X = np.asarray(X).reshape(n, -1)
        return np.column_stack([proj * M(proj * X[:, j]) for j in range(X.shape[1])])

    Aop = spla.LinearOperator((n, n), matmat=aop, matvec=lambda v: aop(v)[:, 0], dtype=np.float64)
    Mop = (spla.LinearOperator((n, n), matmat=mop, matvec=lambda v: mop(v)[:, 0], dtype=np.float64)
           if M is not None else None)
    Bop = None
    if B is not None:
        Bop = spla.LinearOperator((n, n), matvec=lambda v: proj * (B @ (proj * np.ravel(v))), dtype=np.float64)
    m = k + guard
    X0 = np.random.default_rng(seed).standard_normal((n, m)) * proj[:, None]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "not reaching the requested tolerance": checked below
        lam, V, hist = spla.lobpcg(Aop, X0, B=Bop, M=Mop, largest=False, tol=tol, maxiter=maxiter,
                                   retResidualNormsHistory=True)
    order = np.argsort(lam)[:k]
    return lam[order], V[:, order], len(hist)
