"""Power spectrum of a field: dominant wavelength, spectral peaks, ring harmonics.

Method (PHYSICS.md Sec. 6; pattern_analysis.md Sec. 1.5):

- ``P(k) = |FFT(w - <w>)|^2`` (real FFT; a Hann window first on bounded grids to limit
  leakage from the non-periodic edges).
- Radially averaged spectrum in shells of width ``dk = 2 pi / min(Lx, Ly)``; the
  dominant wavenumber ``k0`` is the power-weighted mean ``|k|`` of the pixels in the
  brightest shell and its two neighbours, and ``wavelength = 2 pi / k0`` (units of the
  coordinates, i.e. h).
- Spectral peaks: local maxima of ``P`` on the half plane (periodic in ky), each with
  the power of its 3x3 neighbourhood as a fraction of the total (both +-k counted).
- Ring harmonics ``A_m = |sum_ring P e^{i m phi}| / sum_ring P`` over the ring
  ``0.8 k0 <= |k| <= 1.2 k0`` for m = 2, 4, 6: stripes give A2 = A4 = A6 = 1, squares
  A2 = 0, A4 = 1; hexagons A2 = A4 = 0, A6 = 1.
- ``contrast`` = peak of the radial average over its median: white noise gives ~1-3,
  any wrinkle pattern many orders more.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.fft as sfft
from scipy import ndimage as ndi

from .field import Grid

N_PEAKS = 8  # dominant peaks listed (pairs +-k count once)
MIN_PEAK_FRACTION = 0.01  # peaks weaker than this fraction of the power are not listed


@dataclass
class Spectrum:
    k0: float
    wavelength: float
    contrast: float
    harmonics: dict[str, float]  # {"A2", "A4", "A6"}
    peak_fraction: float  # power fraction in the N_PEAKS strongest peaks (3x3 each)
    peaks: list[dict] = field(default_factory=list)
    k_radial: np.ndarray | None = None
    p_radial: np.ndarray | None = None


def power_spectrum(w: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Half-plane power spectrum: (P, kx, ky, weight) with weight 2 for columns standing for +-k."""
    f = w - w.mean()
    if not grid.periodic:
        f = f * np.outer(np.hanning(grid.ny), np.hanning(grid.nx))
    F = sfft.rfft2(f, workers=-1)
    P = F.real ** 2 + F.imag ** 2
    kx = 2 * np.pi * sfft.rfftfreq(grid.nx, grid.dx)
    ky = 2 * np.pi * sfft.fftfreq(grid.ny, grid.dy)
    weight = np.full(kx.size, 2.0)
    weight[0] = 1.0
    if grid.nx % 2 == 0:
        weight[-1] = 1.0
    P[0, 0] = 0.0
    return P, kx, ky, weight


def spectrum(w: np.ndarray, grid: Grid) -> Spectrum:
    """Dominant wavelength, peaks and ring harmonics of ``w`` (see module docstring)."""
    P, kx, ky, weight = power_spectrum(w, grid)
    Pw = P * weight[None, :]
    total = float(Pw.sum())
    KX, KY = np.meshgrid(kx, ky)
    K = np.hypot(KX, KY)
    if total <= 0.0:  # a constant field
        return Spectrum(k0=float("nan"), wavelength=float("nan"), contrast=0.0,
                        harmonics={"A2": 0.0, "A4": 0.0, "A6": 0.0}, peak_fraction=0.0)
    dk = 2 * np.pi / min(grid.nx * grid.dx, grid.ny * grid.dy)
    shell = np.rint(K / dk).astype(np.int64)
    nb = int(shell.max()) + 1
    cnt = np.bincount(shell.ravel(), weights=np.broadcast_to(weight, P.shape).ravel(), minlength=nb)
    psum = np.bincount(shell.ravel(), weights=Pw.ravel(), minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        prad = np.where(cnt > 0, psum / np.maximum(cnt, 1e-300), 0.0)
    prad[0] = 0.0
    b = int(np.argmax(prad))
    sel = (shell >= b - 1) & (shell <= b + 1) & (shell > 0)
    k0 = float((Pw[sel] * K[sel]).sum() / Pw[sel].sum())
    med = float(np.median(prad[1:][cnt[1:] > 0]))
    contrast = float(prad[b] / med) if med > 0 else float("inf")

    ring = (K >= 0.8 * k0) & (K <= 1.2 * k0)
    phi = np.arctan2(KY[ring], KX[ring])
    pr = Pw[ring]
    harmonics = {f"A{m}": float(abs((pr * np.exp(1j * m * phi)).sum()) / pr.sum()) for m in (2, 4, 6)}

    # local maxima of P on the half plane (wrap along ky, not along kx)
    mx = ndi.maximum_filter(P, size=3, mode=("wrap", "constant"), cval=0.0)
    pk = (P == mx) & (P > 0)
    pk[(KX == 0) & (KY < 0)] = False  # (0, -ky) duplicates (0, ky)
    iy, ix = np.nonzero(pk)
    p3 = ndi.uniform_filter(P, size=3, mode=("wrap", "constant"), cval=0.0)[iy, ix] * 9
    frac = 2 * p3 / total
    order = np.argsort(-frac)[:N_PEAKS]
    peak_fraction = float(min(1.0, frac[order].sum()))
    peaks = []
    for j in order:
        if frac[j] < MIN_PEAK_FRACTION:
            break
        qx, qy = float(kx[ix[j]]), float(ky[iy[j]])
        if qy < 0 or (qy == 0 and qx < 0):
            qx, qy = -qx, -qy
        q = float(np.hypot(qx, qy))
        peaks.append({"kx": qx, "ky": qy, "k": q, "wavelength": 2 * np.pi / q,
                      "angle_deg": float(np.degrees(np.arctan2(qy, qx)) % 180.0),
                      "power_fraction": float(frac[j])})
    return Spectrum(k0=k0, wavelength=2 * np.pi / k0, contrast=contrast, harmonics=harmonics,
                    peak_fraction=peak_fraction, peaks=peaks,
                    k_radial=np.arange(nb) * dk, p_radial=prad)
