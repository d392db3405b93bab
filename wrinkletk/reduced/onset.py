"""The link between the reduced model and the onset theory (one place to swap implementations).

The reduced model needs, for the scene's material and energy convention:

* ``prestress(eps_p)`` N0: the compressive in-plane membrane force of the flat confined film
  (force per unit reference length, units mu_s h).  Exact: N0 = -P11 h with P11 the homogeneous
  state's nominal film stress (``wrinkletk.theory.homogeneous_state``; both energy conventions).
  Classical fallback: N0 = Ebar_f h (1 + nu) eps_p (PHYSICS.md Sec. 4).
* ``neutral_prestress(k)`` N_n(k) = N0(eps_n(k)): the prestress at which wave number k is neutrally
  stable, eps_n = ``wrinkletk.theory.neutral_curve``.  Fallback: the FvK value of
  :mod:`.energy` (then the model is plain FvK with the exact substrate kernel).
* ``onset()``: (eps_c, k_c) of the theory, or of the FvK fallback.

``wrinkletk.theory`` is used when it is importable and provides these functions; ``SOURCE``
says which one is in use.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .. import material

try:  # the exact finite-strain theory (issue 2, on main)
    from .. import theory as _theory  # noqa: F401

    _HAVE_THEORY = all(hasattr(_theory, n) for n in ("onset", "neutral_curve", "homogeneous_state"))
except ImportError:  # pragma: no cover - only before theory.py lands
    _theory = None
    _HAVE_THEORY = False

SOURCE = "theory" if _HAVE_THEORY else "fvk"


def film_constants(mu_ratio: float, K_over_mu: float, eps_p: float, energy_per: str) -> tuple[float, float, float]:
    """(Ebar_f, nu_f, D) of the film, linearised, moduli scaled by g for ``energy_per='expanded'``.

    Ebar = E/(1 - nu^2) = 2 mu/(1 - nu) (E = 2 mu (1 + nu)), D = Ebar h^3 / 12, h = 1.
    """
    mu, _, _ = material.layer_constants(mu_ratio, K_over_mu * mu_ratio, eps_p, energy_per)
    nu = material.poisson_ratio(K_over_mu)
    Ebar = 2.0 * mu / (1.0 - nu)
    return Ebar, nu, Ebar / 12.0


def prestress(eps_p: float, mu_ratio: float, K_over_mu: float, energy_per: str, exact: bool = True) -> float:
    """N0(eps_p) > 0 (compression), units mu_s h."""
    if exact and _HAVE_THEORY:
        return -float(_theory.homogeneous_state(eps_p, mu_ratio, K_over_mu, energy_per=energy_per).P11)
    Ebar, nu, _ = film_constants(mu_ratio, K_over_mu, eps_p, energy_per)
    return Ebar * (1.0 + nu) * eps_p


@lru_cache(maxsize=64)
def onset(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> tuple[float, float, str]:
    """(eps_c, k_c, source) for the material; theory if available, else the FvK model's own onset."""
    if _HAVE_THEORY:
        o = _theory.onset(mu_ratio, K_over_mu, depth, energy_per=energy_per)
        return float(o.eps_c), float(o.k_c), "theory"
    from .energy import fvk_onset

    e, k = fvk_onset(mu_ratio, K_over_mu, depth, energy_per)
    return e, k, "fvk"


@lru_cache(maxsize=64)
def neutral_table(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str,
                  n: int = 31, span: float = 3.0) -> tuple[np.ndarray, np.ndarray] | None:
    """(k, N_n(k)) on a log grid k_c/span .. k_c span from the exact neutral curve; None without theory.

    The neutral strain is followed by continuation outward from (k_c, eps_c): at each k the root of
    ``theory.determinant`` is bracketed within a factor 1.25 of the neighbour's value (with D > 0 at
    the lower end, the stable side) and refined by Brent's method; where that fails,
    ``theory.neutral_curve`` (a full upward scan) is used.  Points without a finite neutral strain
    are dropped.
    """
    if not _HAVE_THEORY:
        return None
    from scipy.optimize import brentq

    eps_c, k_c, _ = onset(mu_ratio, K_over_mu, depth, energy_per)
    ks = k_c * np.exp(np.linspace(-math.log(span), math.log(span), n))
    ic = int(np.argmin(np.abs(ks - k_c)))
    ks[ic] = k_c
    eps = np.full(n, np.nan)
    eps[ic] = eps_c

    def solve(k, guess):
        if guess is not None and math.isfinite(guess):
            S = _theory.substrate_stiffness(k, K_over_mu, depth)

            def D(e):
                return _theory.determinant(e, k, mu_ratio, K_over_mu, depth, energy_per, S)

            lo, hi = guess / 1.25, guess * 1.25
            try:
                if D(lo) > 0 and D(hi) <= 0:
                    return brentq(D, lo, hi, xtol=1e-14, rtol=1e-12)
            except Exception:  # noqa: BLE001 - fall back to the full scan
                pass
        try:
            return float(_theory.neutral_curve(float(k), mu_ratio, K_over_mu, depth, energy_per=energy_per))
        except Exception:  # noqa: BLE001 - the point is dropped
            return math.nan

    for rng_ in (range(ic + 1, n), range(ic - 1, -1, -1)):
        prev = eps_c
        for i in rng_:
            eps[i] = solve(float(ks[i]), prev)
            prev = eps[i]
    ok = np.isfinite(eps) & (eps > 0)
    if ok.sum() < 5:
        return None
    N = np.array([prestress(float(e), mu_ratio, K_over_mu, energy_per) for e in eps[ok]])
    return ks[ok], N
