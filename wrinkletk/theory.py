"""Homogeneous confined state and the exact onset of wrinkling (docs/physics.md, "Exact onset theory").

Bilayer: film 0 < Z < h (h = 1) on a substrate -H < Z < 0 (H may be inf), both
compressible neo-Hookean (paper Eq. 1-2, :mod:`wrinkletk.material`), lengths in
units of h and stresses in units of the substrate shear modulus mu_s.

**Homogeneous confined state.**  Substrate F = I; film F = diag(1, 1, l) with l
from zero vertical nominal stress (docs/physics.md, "Material and film constants")::

    (2/3) mu_f l^(-5/3) (l^2 - 1) + (K_f/g) (l/g - 1) = 0,          g = (1+eps_p)^3
    P11 = mu_f l^(-2/3) (1 - (2 + l^2)/3) + K_f (l/g - 1)(l/g)       (compressive)

(moduli scaled by g for ``energy_per = "expanded"``; l does not depend on the
convention, P11 does).

**Exact onset (linear bifurcation).**  An incremental displacement
u_x = a(Z) sin(kX), u_z = b(Z) cos(kX) about the homogeneous state, with the
incremental moduli A_iJkL = d^2W/dF_iJ dF_kL of each layer, satisfies
dP_iJ,J = 0.  In the real state vector s = (a, b, t_x/k, t_z/k), t_i = dP_i3
(nominal traction on planes Z = const) and zeta = kZ, this is the first-order
system s' = M s with (A_ijkl written with 1 = x, 3 = z)::

    a'  = (t_x/k + A1331 b) / A1313
    b'  = (t_z/k - A3311 a) / A3333
    (t_x/k)' = (A1111 - A1133 A3311/A3333) a + (A1133/A3333) t_z/k
    (t_z/k)' = (A3131 - A3113 A1331/A1313) b - (A3113/A1313) t_x/k

(Stroh-type transfer-matrix formulation; cf. Cao & Hutchinson, Proc. R. Soc. A 468
(2012) 94 for the incompressible bilayer).  The substrate's admissible states
(decaying for H = inf, roller bottom u_z = 0, t_x = 0 at Z = -H otherwise) form a
2D subspace written [I; S] with S its surface stiffness (Dirichlet-to-Neumann
map).  The film transfers it to the top through exp(M_f k h); the traction-free
top has a nontrivial solution when::

    D(eps_p, k) = det( rows t of  exp(M_f k h) [I; S(k)] ) = 0.

The neutral curve eps(k) is the smallest eps_p > 0 with D = 0; its minimum over k
is (eps_c, k_c).  Everything is real, so the sign change of D is robust; the
exponentials are formed after a diagonal rescaling of the tractions by each
layer's shear modulus so that film/substrate contrasts of 1e4 stay accurate.

Classical thin-film estimates (Allen; Chen & Hutchinson 2004; Huang, Hong & Suo
2005), Ebar = E/(1 - nu^2), equal nu in both layers::

    wavelength_fvk = 2 pi h (Ebar_f / (3 Ebar_s))^(1/3)
    eps_c_fvk      = (1/4) (3 Ebar_s / Ebar_f)^(2/3) / (1 + nu)

(with the film moduli scaled by (1+eps)^3 in the expanded convention, solved as a
fixed point).  An independent check by a spectral-element discretisation in Z is
:mod:`wrinkletk.theory_sem`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.linalg import schur
from scipy.optimize import brentq, minimize_scalar

from . import material
from .errors import InputError, SolverError

# Beyond this k*H the finite-depth substrate equals the half-space to round-off
# (the bottom's influence is ~ exp(-2 k H)).
_KH_HALF_SPACE = 40.0
# Search range of the onset strain.
_EPS_MIN, _EPS_MAX = 1e-6, 2.0


@dataclass(frozen=True)
class HomogeneousState:
    """Homogeneous confined state at film expansion eps_p (stresses in units of mu_s)."""

    eps_p: float
    g: float  # (1 + eps_p)^3
    l: float  # film thickness stretch F33
    P11: float  # in-plane nominal stress in the film (negative: compression)
    mu_f: float  # effective film moduli passed to the kernels (scaled for "expanded")
    K_f: float


@dataclass(frozen=True)
class Onset:
    """Onset of wrinkling: critical film expansion and wavelength (units of h, reference)."""

    mu_ratio: float
    K_over_mu: float
    depth: float
    energy_per: str
    eps_c: float
    k_c: float
    wavelength: float
    eps_c_fvk: float
    wavelength_fvk: float
    l_c: float  # film thickness stretch at onset
    P11_c: float  # film in-plane nominal stress at onset (units of mu_s)

    def to_dict(self) -> dict:
        return asdict(self)


def _check_inputs(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> None:
    from .scene import check_key

    check_key("material.mu_ratio", mu_ratio)
    check_key("material.K_over_mu", K_over_mu)
    check_key("geometry.depth", depth)
    check_key("material.energy_per", energy_per)


def homogeneous_state(eps_p: float, mu_ratio: float, K_over_mu: float = 20.0,
                      energy_per: str = "expanded") -> HomogeneousState:
    """The homogeneous confined state (docs/physics.md, "Material and film constants"), l by Brent's
    method on [1, g]."""
    if not (eps_p >= 0.0 and math.isfinite(eps_p)):
        raise InputError(f"eps_p = {eps_p!r}: must be a finite number >= 0")
    mu, K, g = material.layer_constants(mu_ratio, K_over_mu * mu_ratio, eps_p, energy_per)

    def p33(l):
        return (2.0 / 3.0) * mu * l ** (-5.0 / 3.0) * (l * l - 1.0) + (K / g) * (l / g - 1.0)

    l = 1.0 if g == 1.0 else brentq(p33, 1.0, g, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    P11 = mu * l ** (-2.0 / 3.0) * (1.0 - (2.0 + l * l) / 3.0) + K * (l / g - 1.0) * (l / g)
    return HomogeneousState(eps_p=eps_p, g=g, l=l, P11=P11, mu_f=mu, K_f=K)


def _plane_moduli(A: np.ndarray) -> dict:
    """The x-z components of A[i,J,k,L] that enter plane strain (0 = x, 2 = z)."""
    return dict(
        A1111=A[0, 0, 0, 0], A1133=A[0, 0, 2, 2], A3311=A[2, 2, 0, 0], A3333=A[2, 2, 2, 2],
        A1313=A[0, 2, 0, 2], A1331=A[0, 2, 2, 0], A3113=A[2, 0, 0, 2], A3131=A[2, 0, 2, 0],
    )


def system_matrix(A: np.ndarray) -> np.ndarray:
    """M of s' = M s (s = (a, b, t_x/k, t_z/k), ' = d/d(kZ)) for the incremental moduli A."""
    m = _plane_moduli(A)
    return np.array([
        [0.0, m["A1331"] / m["A1313"], 1.0 / m["A1313"], 0.0],
        [-m["A3311"] / m["A3333"], 0.0, 0.0, 1.0 / m["A3333"]],
        [m["A1111"] - m["A1133"] * m["A3311"] / m["A3333"], 0.0, 0.0, m["A1133"] / m["A3333"]],
        [0.0, m["A3131"] - m["A3113"] * m["A1331"] / m["A1313"], -m["A3113"] / m["A1313"], 0.0],
    ])


@njit(cache=True)
def expm_small(A):
    """Matrix exponential of a small dense matrix: scaling and squaring with a Taylor series.

    exp(A) = (T_18(A / 2^s))^(2^s), T_18 the degree-18 Taylor polynomial and s
    chosen so that ||A / 2^s||_inf <= 1/4 (truncation error < 1e-24 relative).
    Used for the 4x4 layer propagators, where it is ~100x faster than
    scipy.linalg.expm's Python overhead (checked against it in the tests).
    """
    n = A.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(A[i, j])
        norm = max(norm, row)
    s = 0
    while norm > 0.25:
        norm *= 0.5
        s += 1
    B = A * (0.5 ** s)
    E = np.eye(n)
    T = np.eye(n)
    for j in range(1, 19):
        T = (T @ B) / j
        E += T
    for _ in range(s):
        E = E @ E
    return E


def _propagator(M: np.ndarray, length: float, scale: float) -> np.ndarray:
    """exp(M length), formed with tractions rescaled by ``scale`` for accuracy."""
    d = np.array([1.0, 1.0, 1.0 / scale, 1.0 / scale])
    Ms = (d[:, None] * M) / d[None, :]
    return expm_small(Ms * length) * (1.0 / d[:, None]) * d[None, :]


def _substrate_moduli(K_over_mu: float) -> np.ndarray:
    _, A = material.tangent(np.eye(3), 1.0, K_over_mu, 1.0)
    return A


@lru_cache(maxsize=64)
def _half_space_stiffness(K_over_mu: float) -> np.ndarray:
    M = system_matrix(_substrate_moduli(K_over_mu))
    # invariant subspace of the eigenvalues with Re > 0: modes decaying as Z -> -inf
    T, Z, sdim = schur(M, output="real", sort="rhp")
    if sdim != 2:
        raise SolverError(f"substrate half-space: expected 2 decaying modes, found {sdim}")
    Q = Z[:, :2]
    return Q[2:4] @ np.linalg.inv(Q[0:2])


def substrate_stiffness(k: float, K_over_mu: float = 20.0, depth: float = math.inf) -> np.ndarray:
    """Surface stiffness S of the stress-free substrate (units of mu_s), real 2x2.

    For the top-face displacement u_x = a sin(kX), u_z = b cos(kX) the nominal
    traction that must act on the substrate's top face (outward normal +Z),
    t_x = k tau_x sin(kX), t_z = k tau_z cos(kX), is [tau_x, tau_z] = S @ [a, b].
    Depth H finite: roller bottom (u_z = 0, zero shear traction) at Z = -H.  S is
    symmetric positive definite; for the half-space and nu = (3K-2mu)/(2(3K+mu)),
    S = [[4(1-nu)/(3-4nu), -2(1-2nu)/(3-4nu)], [-2(1-2nu)/(3-4nu), 4(1-nu)/(3-4nu)]]
    (Huang, Hong & Suo 2005 kernel in this real basis).
    """
    if not (k > 0.0):
        raise InputError(f"k = {k!r}: the wave number must be > 0")
    kH = k * depth
    if kH >= _KH_HALF_SPACE:
        return _half_space_stiffness(float(K_over_mu)).copy()
    M = system_matrix(_substrate_moduli(float(K_over_mu)))
    P = _propagator(M, kH, 1.0)[:, [0, 3]]  # roller bottom: a and t_z free, b = t_x = 0
    return P[2:4] @ np.linalg.inv(P[0:2])


def _film_moduli(eps_p, mu_ratio, K_over_mu, energy_per):
    st = homogeneous_state(eps_p, mu_ratio, K_over_mu, energy_per)
    _, A = material.tangent(np.diag([1.0, 1.0, st.l]), st.mu_f, st.K_f, st.g)
    return A, st


def bifurcation_matrix(eps_p: float, k: float, mu_ratio: float, K_over_mu: float = 20.0,
                       depth: float = math.inf, energy_per: str = "expanded",
                       S: np.ndarray | None = None) -> np.ndarray:
    """The 2x2 matrix of top tractions per interface displacement; singular at a bifurcation.

    Rows are (t_x, t_z)/(k mu_f) at Z = h for the interface displacements (a, b)
    as columns; its determinant D is the onset condition.
    """
    A, st = _film_moduli(eps_p, mu_ratio, K_over_mu, energy_per)
    if S is None:
        S = substrate_stiffness(k, K_over_mu, depth)
    E = _propagator(system_matrix(A), k * 1.0, st.mu_f)
    top = E @ np.vstack([np.eye(2), S])
    return top[2:4] / st.mu_f


def determinant(eps_p, k, mu_ratio, K_over_mu=20.0, depth=math.inf, energy_per="expanded", S=None) -> float:
    """D(eps_p, k): vanishes on the neutral curve; positive below onset (stable side)."""
    return float(np.linalg.det(bifurcation_matrix(eps_p, k, mu_ratio, K_over_mu, depth, energy_per, S)))


def neutral_curve(k: float, mu_ratio: float, K_over_mu: float = 20.0, depth: float = math.inf,
                  energy_per: str = "expanded") -> float:
    """Smallest eps_p > 0 at which the mode of wave number k (1/h) is neutrally stable.

    D is scanned upward in steps of 12 % from a stable starting point (half the
    thin-film estimate, or eps_p = 1e-6 if that is not stable), then the first
    sign change is refined by Brent's method.
    """
    S = substrate_stiffness(k, K_over_mu, depth)

    def D(e):
        return determinant(e, k, mu_ratio, K_over_mu, depth, energy_per, S)

    if not D(_EPS_MIN) > 0.0:
        raise SolverError(f"neutral curve at k = {k:g}: D <= 0 at eps_p = {_EPS_MIN:g} (flat state not stable)")
    e = _EPS_MIN
    guess = 0.5 * classical_onset(mu_ratio, K_over_mu, energy_per)[0]
    if guess > e and D(guess) > 0.0:
        e = guess
    e_lo = e
    while e < _EPS_MAX:
        e_hi = min(e * 1.12, _EPS_MAX)
        if D(e_hi) <= 0.0:
            return brentq(D, e_lo, e_hi, xtol=1e-15, rtol=1e-14, maxiter=200)
        e_lo = e = e_hi
    return math.inf


def classical_onset(mu_ratio: float, K_over_mu: float = 20.0, energy_per: str = "expanded") -> tuple[float, float]:
    """(eps_c_fvk, wavelength_fvk): thin-film FvK estimates (docs/physics.md, "Material and film constants").

    Equal Poisson ratios in both layers, so Ebar_f/Ebar_s = mu_f/mu_s (times
    (1+eps)^3 in the expanded convention, which makes eps_c a fixed point).
    """
    nu = material.poisson_ratio(K_over_mu)
    eps = 0.25 * (3.0 / mu_ratio) ** (2.0 / 3.0) / (1.0 + nu)
    ratio = mu_ratio
    if energy_per == "expanded":
        for _ in range(200):
            ratio = mu_ratio * (1.0 + eps) ** 3
            new = 0.25 * (3.0 / ratio) ** (2.0 / 3.0) / (1.0 + nu)
            if abs(new - eps) < 1e-15 * eps:
                break
            eps = new
        eps = new
        ratio = mu_ratio * (1.0 + eps) ** 3
    wavelength = 2.0 * math.pi * (ratio / 3.0) ** (1.0 / 3.0)
    return eps, wavelength


def onset(mu_ratio: float, K_over_mu: float = 20.0, depth: float = math.inf,
          energy_per: str = "expanded") -> Onset:
    """Exact finite-strain onset (eps_c, k_c): minimum of :func:`neutral_curve` over k.

    Results are cached per (mu_ratio, K_over_mu, depth, energy_per): callers (models,
    analysis, CLI) may ask repeatedly without cost.
    """
    _check_inputs(mu_ratio, K_over_mu, depth, energy_per)
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # extreme layers overflow; caught below
            return _onset(float(mu_ratio), float(K_over_mu), float(depth), str(energy_per))
    except SolverError as exc:
        raise InputError(_no_onset_advice(float(mu_ratio), float(K_over_mu), float(depth), energy_per, exc)) from None
    except (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, FloatingPointError, ValueError) as exc:
        # the layer matrices of an extreme (e.g. denormal) depth: singular or overflowing (a NaN that the
        # root finder refuses with a ValueError); a bad input, not a solver failure
        if math.isfinite(depth) and depth < 0.02 * classical_onset(mu_ratio, K_over_mu, energy_per)[1]:
            raise InputError(_no_onset_advice(float(mu_ratio), float(K_over_mu), float(depth), energy_per,
                                              SolverError("not bracketed"))) from None
        raise SolverError(f"onset: {type(exc).__name__}: {exc}") from None


def _no_onset_advice(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str, exc: Exception) -> str:
    """The input-error text of an onset that does not exist in the searched range, with what to change.

    Two regions of the allowed keys have no onset found by :func:`_onset`: a film barely stiffer than the
    substrate and very compressible (small mu_ratio with K_over_mu below about 2: no wrinkling below
    eps_p = 2), and a substrate much thinner than the thin-film wavelength (depth below about 1 % of it:
    the minimum over k leaves the searched band).  Both are answered as bad input, naming the keys.
    """
    lam = classical_onset(mu_ratio, K_over_mu, energy_per)[1]
    if "bracketed" in str(exc) and math.isfinite(depth):
        return (f"geometry.depth = {depth:g}: the substrate is thin against the thin-film wavelength {lam:.3g} h "
                f"at mu_ratio {mu_ratio:g}, and no wrinkling onset is found; use a depth of at least "
                f"{0.02 * lam:.3g} h (2 % of the wavelength), or depth = inf")
    return (f"material.mu_ratio = {mu_ratio:g} with material.K_over_mu = {K_over_mu:g}"
            + (f" and geometry.depth = {depth:g}" if math.isfinite(depth) else "")
            + f": the bilayer does not wrinkle below eps_p = {_EPS_MAX} (a soft, compressible film); raise "
            "material.K_over_mu to 2 or more, or material.mu_ratio to 3 or more")


@lru_cache(maxsize=256)
def _onset(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> Onset:
    eps_fvk, lam_fvk = classical_onset(mu_ratio, K_over_mu, energy_per)
    k0 = 2.0 * math.pi / lam_fvk

    def f(logk):
        return neutral_curve(math.exp(logk), mu_ratio, K_over_mu, depth, energy_per)

    # bracket the minimum on a coarse log grid around the thin-film estimate
    grid = np.log(k0) + np.linspace(math.log(0.2), math.log(5.0), 13)
    vals = np.array([f(x) for x in grid])
    if not np.isfinite(vals).any():
        raise SolverError(f"no wrinkling onset found for eps_p < {_EPS_MAX} (mu_ratio = {mu_ratio:g})")
    i = int(np.argmin(vals))
    if i == 0 or i == len(grid) - 1:
        raise SolverError(f"onset minimum not bracketed in k (mu_ratio = {mu_ratio:g}, "
                          f"k in [{math.exp(grid[0]):.3g}, {math.exp(grid[-1]):.3g}])")
    res = minimize_scalar(f, bounds=(grid[i - 1], grid[i + 1]), method="bounded",
                          options={"xatol": 1e-9, "maxiter": 200})
    k_c = math.exp(res.x)
    eps_c = float(res.fun)
    st = homogeneous_state(eps_c, mu_ratio, K_over_mu, energy_per)
    return Onset(mu_ratio=mu_ratio, K_over_mu=K_over_mu, depth=depth, energy_per=energy_per,
                 eps_c=eps_c, k_c=k_c, wavelength=2.0 * math.pi / k_c,
                 eps_c_fvk=eps_fvk, wavelength_fvk=lam_fvk, l_c=st.l, P11_c=st.P11)


def onset_for_scene(scene) -> Onset:
    """:func:`onset` for a :class:`wrinkletk.scene.Scene`."""
    m = scene.material
    return onset(m.mu_ratio, m.K_over_mu, scene.geometry.depth, m.energy_per)
