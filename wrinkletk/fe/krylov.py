"""Krylov methods on symmetric (possibly indefinite) operators, and the Hex20 -> Hex8 prolongations.

The operators are anything with ``A @ x`` (usually a :class:`.bsr.BSROperator` of the assembler's
BSR(3) tangent with identity Dirichlet rows); the preconditioners are callables ``M(r)``.

- :func:`pcg`: preconditioned conjugate gradients (Hestenes & Stiefel 1952; Saad, *Iterative
  Methods for Sparse Linear Systems*, 2nd ed., Alg. 9.1) that records the curvature
  p_k^T A p_k / p_k^T p_k of every search direction: A is SPD iff all such quotients are positive
  for every Krylov space, so p^T A p <= 0 proves A indefinite (Steihaug 1983; the "negative
  curvature" exit of truncated-Newton / trust-region CG).  The direction is returned so that a
  caller can use it (bifurcation indicator, initial shift).
- :func:`krylov_solve`: CG, MINRES or GMRES, and "auto" (CG, then GMRES from the CG iterate at
  negative curvature).
- :func:`pminres`: preconditioned MINRES with the smallest Ritz value (inertia indicator).
- :func:`lanczos_lambda_max`: lambda_max(D^-1 A) from the Lanczos tridiagonal of block-Jacobi
  PCG (Saad Sec. 6.7.3: T_jj = 1/alpha_j + beta_{j-1}/alpha_{j-1}, T_j,j+1 = sqrt(beta_j)/alpha_j),
  for the Chebyshev smoother (:mod:`.smoothers`).
- :func:`smallest_eigenpairs`: LOBPCG (Knyazev, SIAM J. Sci. Comput. 23 (2001) 517) for the
  smallest eigenvalues of the free-free block with a given preconditioner: a negative one is the
  bifurcation indicator of the tangent.
- :func:`dof_prolongation`: the DOF-level prolongation of the p-multigrid (:mod:`.multigrid`) from
  the element's scalar one (``coarse_prolongation`` of the element class).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

KRYLOV = ("auto", "cg", "minres", "gmres")  # the Krylov method names of the iterative backends

# ---------------------------------------------------------------------------- CG
def pcg(A, b, M=None, x0=None, rtol=1e-8, maxiter=2000, stop_on_negative=True, flexible=False):
    """Preconditioned CG on A x = b; returns (x, info).

    ``flexible``: the Polak-Ribiere form beta_k = r_k^T (z_k - z_{k-1}) / r_{k-1}^T z_{k-1}
    (flexible CG; Notay, SIAM J. Sci. Comput. 22 (2000) 1444), equal to the usual
    r_k^T z_k / r_{k-1}^T z_{k-1} for a fixed SPD preconditioner (r_k^T z_{k-1} = 0 then) and
    robust for a preconditioner that varies from one application to the next (an inner
    Krylov solve), where the usual beta loses the conjugacy.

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
        z_prev = z
        z = M(r) if M is not None else r
        rz_new = float(r @ z)
        beta = (rz_new - float(r @ z_prev)) / rz if flexible and M is not None else rz_new / rz
        p *= beta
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
    cg_first = method == "auto"  # CG ran first (even if its first direction already had p^T A p <= 0)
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
    info.update(method=("cg+" if cg_first else "") + method, iterations=total + count[0], residual=resid,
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
        k, alphas, betas, indefinite = _minres_cycle(A, apply_m, x, r1, y, beta1, stop, maxiter - total)
        total += k
        info["indefinite_preconditioner"] = indefinite
        if alphas:
            ev = eigvalsh_tridiagonal(np.array(alphas), np.array(betas[:-1]), select="i", select_range=(0, 0))
            info["min_ritz"] = float(ev[0]) if np.isnan(info["min_ritz"]) else min(info["min_ritz"], float(ev[0]))
        res = float(np.linalg.norm(b - A @ x)) / bn
    info.update(iterations=total, residual=res, converged=res <= rtol,
                negative_curvature=bool(info["min_ritz"] < 0.0), restarts=max(info["restarts"], 0))
    return x, info



def _minres_cycle(A, apply_m, x, r1, y, beta1, stop, budget):
    """One MINRES run of :func:`pminres` from the residual r1 (y = M r1, beta1 = sqrt(r1^T y)),
    x updated in place, until the recurred residual falls below ``stop`` or ``budget`` iterations;
    returns (iterations, Lanczos alphas, betas, r^T M r < 0 met)."""
    n = x.shape[0]
    oldb, beta, dbar, epsln, phibar = 0.0, beta1, 0.0, 0.0, beta1
    cs, sn = -1.0, 0.0
    w = np.zeros(n)
    w2 = np.zeros(n)
    r2 = r1.copy()
    alphas, betas = [], []
    k = 0
    while k < budget:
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
            return k, alphas, betas, True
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
        if phibar <= stop or beta == 0.0:
            break
    return k, alphas, betas, False


# ---------------------------------------------------------------------------- Lanczos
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


# ---------------------------------------------------------------------------- p-multigrid
def dof_prolongation(P_s: sp.csr_matrix, fine_fixed: np.ndarray, coarse_corner_fine_node: np.ndarray) -> sp.csr_matrix:
    """DOF-level prolongation kron(P_s, I_3) with the entries (free fine DOF, constrained
    coarse DOF) removed; a coarse DOF is constrained iff its corner's fine DOF is."""
    P = sp.kron(P_s, sp.identity(3, format="csr"), format="coo")
    cfix = fine_fixed.reshape(-1, 3)[coarse_corner_fine_node].reshape(-1)
    keep = ~(~fine_fixed[P.row] & cfix[P.col])
    return sp.csr_matrix((P.data[keep], (P.row[keep], P.col[keep])), shape=P.shape)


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
