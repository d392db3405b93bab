"""Relaxed energies of ideal periodic patterns (stripes, squares, hexagonal dents and bumps) on one
unit cell of the reduced model: which lattice the energy prefers, without the dynamics from noise.

Cells: stripes and hexagons on the rectangular cell 2 lambda x 2 lambda / sqrt(3) (32 x 20 points),
squares on lambda x lambda (16 x 16), lambda = 2 pi / k_c the theory wavelength (the cell fixes the
wave number at k_c).  Start: w = a sum_j cos(k_j.x) with |k_j| = k_c (dents: a < 0 on the hexagonal
triad, bumps: a > 0), relaxed with :func:`.stepping.relax` to rtol 1e-7.  Energies per unit area,
units mu_s h (:mod:`.energy`).  Used by tests/test_reduced_cubic.py and
validation/reduced_mu100_onset.py (--ranking).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SolverError
from . import onset as onset_link
from .energy import Material, ReducedEnergy
from .grid import Grid
from .stepping import relax

KINDS = ("stripes", "squares", "dents", "bumps")


def lattice_energy(mat: Material, factor: float, kind: str, C3: float, rtol: float = 1e-7) -> float:
    """Relaxed energy of the ideal ``kind`` pattern at eps_p = factor * eps_c."""
    eps_c, kc, _ = onset_link.onset(mat.mu_ratio, mat.K_over_mu, mat.depth, mat.energy_per)
    lam = 2 * math.pi / kc
    if kind == "squares":
        g = Grid(lam, lam, 16, 16, threads=1)
    else:  # hexagons and stripes in the same rectangular cell
        g = Grid(2 * lam, 2 * lam / math.sqrt(3), 32, 20, threads=1)
    X, Y = np.meshgrid(g.x, g.y)
    hexa = np.cos(kc * X) + np.cos(kc * (-X / 2 + math.sqrt(3) / 2 * Y)) + np.cos(kc * (-X / 2 - math.sqrt(3) / 2 * Y))
    w = {"stripes": 0.3 * np.cos(kc * X), "squares": 0.2 * (np.cos(kc * X) + np.cos(kc * Y)),
         "dents": -0.15 * hexa, "bumps": 0.15 * hexa}[kind]
    en = ReducedEnergy(g, mat, C3=C3, k_c=kc)
    en.set_load(factor * eps_c)
    wh, info = relax(en, np.where(g.mask, g.forward(w), 0.0), rtol=rtol, max_steps=20000)
    if info.reason != "steady":
        raise SolverError(f"unit cell '{kind}' at {factor:g} eps_c did not settle ({info.reason})")
    return info.energy


def lattice_energies(mat: Material, factor: float, C3: float) -> dict[str, float]:
    return {k: lattice_energy(mat, factor, k, C3) for k in KINDS}
