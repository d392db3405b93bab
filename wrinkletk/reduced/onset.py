"""The link between the reduced model and the exact onset theory (:mod:`wrinkletk.theory`).

The reduced model needs, for the scene's material and energy convention:

* ``prestress(eps_p)`` N0: the compressive in-plane membrane force of the flat confined film
  (force per unit reference length, units mu_s h).  Exact: N0 = -P11 h with P11 the homogeneous
  state's nominal film stress (``wrinkletk.theory.homogeneous_state``; both energy conventions).
  Classical (``exact=False``, the plain FvK model): N0 = Ebar_f h (1 + nu) eps_p
  (docs/physics.md, "Reduced model").
* ``neutral_table()`` (k, N_n(k)): the prestress at which wave number k is neutrally stable,
  N_n = N0(eps_n(k)) with eps_n the exact neutral curve (``wrinkletk.theory``).
* ``onset()``: (eps_c, k_c, "theory") of the exact theory.

The film constants (Ebar, nu, D) are :func:`wrinkletk.membrane.film_constants`.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .. import theory as _theory
from ..membrane import film_constants

SOURCE = "theory"


def prestress(eps_p: float, mu_ratio: float, K_over_mu: float, energy_per: str, exact: bool = True) -> float:
    """N0(eps_p) > 0 (compression), units mu_s h."""
    if exact:
        return -float(_theory.homogeneous_state(eps_p, mu_ratio, K_over_mu, energy_per=energy_per).P11)
    Ebar, nu, _ = film_constants(mu_ratio, K_over_mu, eps_p, energy_per)
    return Ebar * (1.0 + nu) * eps_p


@lru_cache(maxsize=64)
def onset(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> tuple[float, float, str]:
    """(eps_c, k_c, "theory") for the material, from the exact onset theory."""
    o = _theory.onset(mu_ratio, K_over_mu, depth, energy_per=energy_per)
    return float(o.eps_c), float(o.k_c), SOURCE


@lru_cache(maxsize=64)
def neutral_table(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str,
                  n: int = 31, span: float = 3.0) -> tuple[np.ndarray, np.ndarray] | None:
    """(k, N_n(k)) on a log grid k_c/span .. k_c span from the exact neutral curve; None if fewer
    than 5 points have a finite neutral strain.

    The neutral strain is followed by continuation outward from (k_c, eps_c): at each k the root of
    ``theory.determinant`` is bracketed within a factor 1.25 of the neighbour's value (with D > 0 at
    the lower end, the stable side) and refined by Brent's method; where that fails,
    ``theory.neutral_curve`` (a full upward scan) is used.  Points without a finite neutral strain
    are dropped.
    """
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
