"""FE onset of wrinkling: loss of positive definiteness of the tangent at the homogeneous state.

Linear bifurcation (docs/physics.md, "Exact onset theory"; e.g. Hutchinson & Koiter, Appl.
Mech. Rev. 23 (1970) 1353): along the fundamental path u_0(eps_p) (here exact: film F = diag(1, 1, l(eps_p)),
substrate F = I, :mod:`.states`) the structure is stable while the constrained tangent
K_ff(u_0(eps_p); eps_p) is positive definite; the critical expansion eps_c is the smallest
eps_p at which it becomes singular, the null vector is the wrinkling mode.

Discrete problem: a strip [0, L] x [0, Ly] x [-H, h], periodic in x and y (one element
across y, u_y = 0 everywhere: plane strain in (x, z), the setting of the exact theory of
:func:`wrinkletk.theory.neutral_curve`), rollers u_z = 0 at Z = -H.  Periodicity admits
the wave numbers k = 2 pi n / L, so a strip of length L measures the FE neutral curve
eps_c(k = 2 pi / L) (n = 1 is the critical one near the theory wavelength); minimising over
L gives the FE eps_c and wavelength.

Numerics per eps_p: assemble the tangent at u_0, factor K_ff = P^T L D L^T P by SuperLU in
symmetric mode with diagonal pivoting only (permc MMD on A^T + A, diag_pivot_thresh = 0), so
that the inertia of K_ff is the inertia of D (Sylvester's law): the number of negative
pivots = the number of negative eigenvalues (the factorisation is checked to have used the
symmetric permutation).  The same factors give the shift-invert operator for
``scipy.sparse.linalg.eigsh`` (sigma = 0): the eigenvalue of K_ff nearest to zero.  eps_c is
bracketed by the inertia (first eps_p with a negative eigenvalue), narrowed by bisection
on the inertia and then located by Brent's method on the nearest-to-zero eigenvalue; the
result is certified by the inertia at eps_c (1 -/+ 1e-7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from .. import theory
from ..errors import SolverError
from .assembly import Assembler
from .bcs import fixed_mask, periodic_dofs, periodic_node_map, reduce_field
from .elements import element_rule
from .mesh import Mesh, box_mesh
from .states import homogeneous_displacement


@dataclass
class Strip:
    """A periodic plane-strain strip: mesh, assembler (unknowns on periodic masters), fixed DOFs."""

    mesh: Mesh
    asm: Assembler
    node_map: np.ndarray
    fixed: np.ndarray
    free: np.ndarray  # bool mask of the free DOFs (unknown numbering)
    mu_ratio: float
    K_over_mu: float
    energy_per: str


def strip(L: float, depth: float, nx: int, mu_ratio: float, rule: str = "hex20", film_layers: int = 3,
          grading: float = 1.3, max_aspect: float = 1.0, K_over_mu: float = 20.0,
          energy_per: str = "expanded", Ly: float | None = None, plane_strain: bool = True) -> Strip:
    """Strip of length L with nx elements along x, one element of width Ly (default L/nx) across y."""
    r = element_rule(rule)
    Ly = L / nx if Ly is None else Ly
    m = box_mesh(L, Ly, depth, nx, 1, element=r.mesh_element, film_layers=film_layers, grading=grading,
                 max_aspect=max_aspect)
    nm = periodic_node_map(m, (0, 1))
    asm = Assembler(m, r, node_map=nm)
    fixed = periodic_dofs(m, nm, plane_strain=plane_strain)
    return Strip(m, asm, nm, fixed, ~fixed_mask(asm.n_dof, fixed), float(mu_ratio), float(K_over_mu), energy_per)


def constrained_tangent(s: Strip, eps_p: float) -> tuple[sp.csc_matrix, float]:
    """K_ff at the homogeneous state of eps_p, and ||R_f||_inf there (round-off if exact)."""
    st = theory.homogeneous_state(eps_p, s.mu_ratio, s.K_over_mu, s.energy_per)
    s.asm.set_layers(mu_f=s.mu_ratio, K_over_mu=s.K_over_mu, eps_p=eps_p, energy_per=s.energy_per)
    u = reduce_field(s.node_map, homogeneous_displacement(s.mesh, st.l))
    s.asm.assemble(u, tangent=True)
    res = float(np.abs(s.asm.R.reshape(-1)[s.free]).max())
    A = s.asm.matrix().tocsr()
    return sp.csc_matrix(A[s.free][:, s.free]), res


class _Factor:
    """Symmetric-mode LU of a symmetric matrix: inertia and shift-invert solves."""

    def __init__(self, A: sp.csc_matrix):
        self.A = A
        self.lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options=dict(SymmetricMode=True))
        if not np.array_equal(self.lu.perm_r, self.lu.perm_c):
            raise SolverError("onset: LU used off-diagonal pivots; inertia not available")
        self.n_negative = int(np.count_nonzero(self.lu.U.diagonal() < 0.0))

    def nearest_eigen(self, k: int = 1):
        op = spla.LinearOperator(self.A.shape, matvec=self.lu.solve, dtype=np.float64)
        v0 = np.random.default_rng(0).standard_normal(self.A.shape[0])
        vals, vecs = spla.eigsh(self.A, k=k, sigma=0.0, which="LM", OPinv=op, v0=v0, tol=1e-12)
        i = np.argsort(np.abs(vals))
        return vals[i], vecs[:, i]


def tangent_inertia(s: Strip, eps_p: float) -> int:
    """Number of negative eigenvalues of K_ff at the homogeneous state of eps_p."""
    return _Factor(constrained_tangent(s, eps_p)[0]).n_negative


def nearest_eigenvalue(s: Strip, eps_p: float) -> tuple[float, np.ndarray, int]:
    """(eigenvalue of K_ff nearest to 0, its eigenvector (free DOFs), number of negative eigenvalues)."""
    f = _Factor(constrained_tangent(s, eps_p)[0])
    vals, vecs = f.nearest_eigen()
    return float(vals[0]), vecs[:, 0], f.n_negative


@dataclass
class StripOnset:
    L: float
    eps_c: float
    mode: np.ndarray  # (nnode, 3) mesh-node field of the critical mode, max |u| = 1
    evaluations: int
    residual: float  # ||R_f||_inf of the homogeneous state at eps_c (equilibrium check)


def strip_onset(s: Strip, guess: float, rtol: float = 1e-9) -> StripOnset:
    """Critical eps_p of the strip: smallest eps_p at which K_ff(u_0(eps_p)) stops being positive definite.

    ``guess``: an estimate (e.g. the theory's neutral curve); the search starts at guess/2
    (which must be stable) and steps up by 8 % until the inertia turns non-zero.
    """
    n_eval = 0

    def inertia(e):
        nonlocal n_eval
        n_eval += 1
        return tangent_inertia(s, e)

    lo = 0.5 * guess
    if inertia(lo) != 0:
        raise SolverError(f"onset: the tangent is not positive definite at eps_p = {lo:g} (half the guess)")
    hi = lo
    while True:
        hi = lo * 1.08
        if inertia(hi) > 0:
            break
        lo = hi
        if lo > 20 * guess:
            raise SolverError(f"onset: no loss of positive definiteness below eps_p = {lo:g}")
    while hi / lo - 1.0 > 2e-3:  # narrow by the inertia so that Brent sees the first crossing only
        mid = math.sqrt(lo * hi)
        if inertia(mid) > 0:
            hi = mid
        else:
            lo = mid

    def lam(e):
        nonlocal n_eval
        n_eval += 1
        v, _, _ = nearest_eigenvalue(s, e)
        return v

    e_c = brentq(lam, lo, hi, xtol=1e-14, rtol=rtol)
    if inertia(e_c * (1 - 1e-7)) != 0 or inertia(e_c * (1 + 1e-7)) == 0:
        raise SolverError(f"onset: eps_c = {e_c:.10g} not certified by the inertia")
    _, vec, _ = nearest_eigenvalue(s, e_c)
    _, res = constrained_tangent(s, e_c)
    full = np.zeros(s.asm.n_dof)
    full[s.free] = vec
    mode = full.reshape(-1, 3)[s.node_map]
    mode /= np.abs(mode).max()
    return StripOnset(L=s.mesh.Lx, eps_c=e_c, mode=mode, evaluations=n_eval, residual=res)


def mode_wavenumber(s: Strip, mode: np.ndarray) -> int:
    """Number of waves n of u_z on the top surface along x (dominant Fourier harmonic)."""
    top = s.mesh.sets["top"]
    x = s.mesh.X[top, 0]
    keep = s.mesh.X[top, 1] < 1e-12  # one row of the top surface (y = 0)
    xs, wz = x[keep], mode[top[keep], 2]
    o = np.argsort(xs)
    xs, wz = xs[o][:-1], wz[o][:-1]  # drop x = L (image of x = 0); spacing is uniform
    spec = np.abs(np.fft.rfft(wz))
    spec[0] = 0.0
    return int(np.argmax(spec))


def fit_minimum(L: np.ndarray, eps: np.ndarray) -> tuple[float, float]:
    """(wavelength, eps_c) at the minimum of a polynomial fit of eps_c against log k, k = 2 pi/L.

    Degree len(L) - 1 up to 4 (5 points, +-10 % in L: fitting bias 2e-6 in the wavelength on
    the exact neutral curve; 3 points: a parabola, bias ~0.3 % at +-10 %)."""
    lk = np.log(2 * np.pi / np.asarray(L, float))
    deg = min(len(L) - 1, 4)
    c = np.polyfit(lk, eps, deg)
    grid = np.linspace(lk.min(), lk.max(), 40001)
    vals = np.polyval(c, grid)
    i = int(np.argmin(vals))
    if i in (0, grid.size - 1):
        raise SolverError("onset: FE neutral curve minimum not inside the sampled lengths")
    return 2 * np.pi / math.exp(grid[i]), float(vals[i])


def fe_onset(mu_ratio: float, rel_lengths=(-0.1, -0.05, 0.0, 0.05, 0.1), elements_per_wavelength: float = 12,
             depth_wavelengths: float = 3.0, rule: str = "hex20", film_layers: int = 3, grading: float = 1.3,
             max_aspect: float = 1.0, K_over_mu: float = 20.0, energy_per: str = "expanded") -> dict:
    """FE neutral curve on periodic strips L = lambda_th (1 + s) and its minimum, next to the theory.

    The substrate depth H = depth_wavelengths lambda_th with a roller bottom, the same
    depth and bottom condition in the theory (``theory.onset(depth=H)``).  The in-plane
    element count nx = round(elements_per_wavelength) is the same for every L.
    """
    th_inf = theory.onset(mu_ratio, K_over_mu, math.inf, energy_per)
    H = depth_wavelengths * th_inf.wavelength
    th = theory.onset(mu_ratio, K_over_mu, H, energy_per)
    nx = int(round(elements_per_wavelength))
    rows = []
    for s_rel in rel_lengths:
        L = th.wavelength * (1.0 + s_rel)
        e_th = theory.neutral_curve(2 * math.pi / L, mu_ratio, K_over_mu, H, energy_per)
        st = strip(L, H, nx, mu_ratio, rule=rule, film_layers=film_layers, grading=grading,
                   max_aspect=max_aspect, K_over_mu=K_over_mu, energy_per=energy_per)
        r = strip_onset(st, e_th)
        rows.append(dict(L=L, eps_c_fe=r.eps_c, eps_c_theory=e_th, n_waves=mode_wavenumber(st, r.mode),
                         dof=int(st.free.sum()), evaluations=r.evaluations, residual=r.residual))
    Ls = np.array([r["L"] for r in rows])
    lam_fe, eps_fe = fit_minimum(Ls, np.array([r["eps_c_fe"] for r in rows])) if len(rows) >= 3 else (math.nan, math.nan)
    return dict(mu_ratio=mu_ratio, rule=rule, film_layers=film_layers, elements_per_wavelength=nx,
                depth=H, grading=grading, max_aspect=max_aspect, energy_per=energy_per,
                eps_c_theory=th.eps_c, wavelength_theory=th.wavelength, eps_c_fe=eps_fe, wavelength_fe=lam_fe,
                strips=rows)
