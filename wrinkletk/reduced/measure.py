"""Onset and wavelength measured from the reduced energy itself (not from the formulas it uses).

For a wave number k a periodic strip Lx = 2 pi / k carries the single mode w = a cos(k x); the
Rayleigh quotient of the full discrete energy, L_meas(k; eps_p) = 4 E(a) / a^2 with a -> 0, is the
linear growth rate of the gradient flow (dw/dt = -L w).  The measured neutral strain eps_n(k) is
its root in eps_p (Brent), and the measured onset (eps_c, k_c) is the minimum of eps_n over k
(bounded scalar minimisation in log k).  Used by tests/test_reduced_onset.py and
validation/reduced_onset.py.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .energy import Material, ReducedEnergy
from .grid import Grid


def _strip(mat: Material, k: float, exact_onset: bool):
    g = Grid(2 * math.pi / k, 2 * math.pi / k, 8, 8, dealias=False, threads=1)
    return g, ReducedEnergy(g, mat, exact_onset=exact_onset)


def rayleigh(mat: Material, k: float, eps_p: float, exact_onset: bool = True, a: float = 1e-5,
             _cache=None) -> float:
    """L_meas(k; eps_p) = 4 E(a cos kx) / a^2 from the full discrete energy."""
    g, en = _cache or _strip(mat, k, exact_onset)
    en.set_load(eps_p)
    wh = np.zeros(g.K.shape, complex)
    wh[0, 1] = 0.5 * a
    wh = np.where(g.mask, g.project(wh), 0.0)
    return 4.0 * en.energy(wh) / (a * a)


def neutral_eps(mat: Material, k: float, exact_onset: bool = True) -> float:
    cache = _strip(mat, k, exact_onset)
    return brentq(lambda e: rayleigh(mat, k, e, exact_onset, _cache=cache), 1e-5, 0.6, xtol=1e-12, rtol=1e-10)


def measured_onset(mat: Material, k_guess: float, exact_onset: bool = True) -> tuple[float, float]:
    """(eps_c, k_c) measured from the energy, searching k in [k_guess/2, 2 k_guess]."""
    res = minimize_scalar(lambda lk: neutral_eps(mat, math.exp(lk), exact_onset),
                          bounds=(math.log(k_guess / 2), math.log(2 * k_guess)), method="bounded",
                          options={"xatol": 1e-6})
    return float(res.fun), float(math.exp(res.x))
