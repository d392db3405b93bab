"""Cell shape of a field on a hexagon-commensurate periodic box, from its three triad amplitudes.

A box of 1.15 x 2 wavelengths (Lx = 2 lambda / sqrt(3), Ly = 2 lambda: two hexagonal cells) holds
too few lattice sites for the Voronoi labels of :func:`wrinkletk.analysis.analyze`; its cell shape
is read instead from the Fourier amplitudes of the three wave vectors of one hexagonal triad at
|k| = 2 pi / lambda (docs/physics.md, "Weakly nonlinear (cubic) theory": hexagons are the
superposition of three equal waves 120 degrees apart, stripes one wave).

Method: with F the 2D DFT of w - mean(w) divided by the number of points, the amplitude of the
cosine wave k is a_k = 2 |F_k|.  For Ly > Lx the triad is k1 = (0, k), k2,3 = (+-k sqrt(3)/2, -k/2)
(angles 90, -30, 210 degrees), otherwise it is rotated by 90 degrees (0, 120, 240 degrees); every
k must be a mode of the box (k_x Lx / 2 pi and k_y Ly / 2 pi integers, to 1e-6), or ValueError.
With the amplitudes sorted a_1 <= a_2 <= a_3, the balance is b = a_1 / a_3 and the cell is

- ``flat`` when a_3 = 0,
- ``hexagons`` when b >= 0.5 (three comparable waves),
- ``stripes`` when a_2 / a_3 < 0.25 (one wave dominates),
- ``rhombic`` otherwise (two or three unequal waves).

The cut values are ours (docs/physics.md, "Pattern analysis").  The function sees a field and its
box only: it is used for both models' snapshots alike.
"""

from __future__ import annotations

import math

import numpy as np

HEXAGON_BALANCE = 0.5  # weakest / strongest triad amplitude at or above which the cell is hexagonal
STRIPE_RATIO = 0.25  # second / strongest triad amplitude below which the cell is a stripe


def triad_angles(Lx: float, Ly: float) -> tuple[float, float, float]:
    """The triad's directions (degrees): k1 along the box's longer side."""
    return (90.0, -30.0, 210.0) if Ly > Lx else (0.0, 120.0, 240.0)


def triad_amplitudes(w: np.ndarray, Lx: float, Ly: float, wavelength: float) -> list[float]:
    """Amplitudes 2 |F_k| of the three triad modes at |k| = 2 pi / wavelength, in the order of
    :func:`triad_angles`; ValueError if the box is not commensurate with the triad."""
    w = np.asarray(w, dtype=float)
    ny, nx = w.shape
    F = np.fft.fft2(w - w.mean()) / w.size
    amps = []
    for ang in triad_angles(Lx, Ly):
        kx, ky = math.cos(math.radians(ang)) / wavelength, math.sin(math.radians(ang)) / wavelength
        ix, iy = round(kx * Lx), round(ky * Ly)
        if abs(kx * Lx - ix) > 1e-6 or abs(ky * Ly - iy) > 1e-6:
            raise ValueError("box not commensurate with the hexagonal triad")
        amps.append(2 * abs(F[iy % ny, ix % nx]))
    return amps


def triad_cell(w: np.ndarray, Lx: float, Ly: float, wavelength: float) -> dict:
    """{"triad": the three amplitudes, "balance": min / max, "cell": flat | hexagons | stripes |
    rhombic} of the periodic field ``w`` (ny, nx) on an Lx x Ly box (module docstring)."""
    amps = triad_amplitudes(w, Lx, Ly, wavelength)
    a = sorted(amps)
    if a[2] <= 0:
        return {"triad": amps, "balance": 0.0, "cell": "flat"}
    b = a[0] / a[2]
    cell = "hexagons" if b >= HEXAGON_BALANCE else ("stripes" if a[1] / a[2] < STRIPE_RATIO else "rhombic")
    return {"triad": amps, "balance": b, "cell": cell}
