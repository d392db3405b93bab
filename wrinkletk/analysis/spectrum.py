"""Power spectrum of a field: dominant wavelength, spectral peaks, ring harmonics.

Method (docs/physics.md, "Pattern analysis"):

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


def transform(w: np.ndarray, grid: Grid) -> np.ndarray:
    """rfft2 of ``w - <w>`` (Hann-windowed on bounded grids)."""
    f = w - w.mean()
    if not grid.periodic:
        f = f * np.outer(np.hanning(grid.ny), np.hanning(grid.nx))
    return sfft.rfft2(f, workers=-1)


def smooth_resample(F: np.ndarray, grid: Grid, sigma: float, nx: int, ny: int
                    ) -> tuple[np.ndarray, Grid]:
    """Periodic field from its rfft2 ``F``: Gaussian-smoothed and resampled to ny x nx.

    The Gaussian (``sigma`` in coordinate units) is applied as the factor
    ``exp(-k^2 sigma^2 / 2)``, i.e. an exact periodic convolution; a coarser grid keeps the
    modes below its Nyquist wavenumber (spectral interpolation, exact for band-limited
    fields).  ``nx``, ``ny`` must be even and at most the old sizes, or equal to them.
    """
    if (ny, nx) != (grid.ny, grid.nx):
        F = np.concatenate([F[: ny // 2, : nx // 2 + 1], F[grid.ny - ny // 2:, : nx // 2 + 1]])
    g = Grid(grid.x0, grid.y0, grid.Lx / nx, grid.Ly / ny, nx, ny, True)
    ky = 2 * np.pi * sfft.fftfreq(ny, g.dy)
    kx = 2 * np.pi * sfft.rfftfreq(nx, g.dx)
    G = np.exp(-0.5 * sigma ** 2 * ky[:, None] ** 2) * np.exp(-0.5 * sigma ** 2 * kx[None, :] ** 2)
    f = sfft.irfft2(F * G, s=(ny, nx), workers=-1)
    f *= (nx * ny) / (grid.nx * grid.ny)
    return f, g


def power_spectrum(w: np.ndarray, grid: Grid, F: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Half-plane power spectrum: (P, kx, ky, weight) with weight 2 for columns standing for +-k."""
    if F is None:
        F = transform(w, grid)
    P = F.real ** 2 + F.imag ** 2
    kx = 2 * np.pi * sfft.rfftfreq(grid.nx, grid.dx)
    ky = 2 * np.pi * sfft.fftfreq(grid.ny, grid.dy)
    weight = np.full(kx.size, 2.0)
    weight[0] = 1.0
    if grid.nx % 2 == 0:
        weight[-1] = 1.0
    P[0, 0] = 0.0
    return P, kx, ky, weight


def spectrum(w: np.ndarray, grid: Grid, F: np.ndarray | None = None) -> Spectrum:
    """Dominant wavelength, peaks and ring harmonics of ``w`` (see module docstring).

    ``F``: the :func:`transform` of ``w`` if already computed.
    """
    P, kx, ky, weight = power_spectrum(w, grid, F)
    Pw = P * weight[None, :]
    total = float(Pw.sum())
    K = np.hypot(ky[:, None], kx[None, :])
    if total <= 0.0:  # a constant field
        return Spectrum(k0=float("nan"), wavelength=float("nan"), contrast=0.0,
                        harmonics={"A2": 0.0, "A4": 0.0, "A6": 0.0}, peak_fraction=0.0)
    dk = 2 * np.pi / min(grid.nx * grid.dx, grid.ny * grid.dy)
    shell = np.rint(K * (1 / dk)).astype(np.intp).ravel()
    nb = int(shell.max()) + 1
    cnt = np.bincount(shell, weights=np.broadcast_to(weight, P.shape).ravel(), minlength=nb)
    psum = np.bincount(shell, weights=Pw.ravel(), minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        prad = np.where(cnt > 0, psum / np.maximum(cnt, 1e-300), 0.0)
    prad[0] = 0.0
    b = int(np.argmax(prad))
    # pixels of shells b-1..b+1: |k| within (b - 1.5) dk .. (b + 1.5) dk
    iy, ix = np.nonzero((K >= max(b - 1.5, 0.5) * dk) & (K < (b + 1.5) * dk))
    k0 = float((Pw[iy, ix] * K[iy, ix]).sum() / Pw[iy, ix].sum())
    med = float(np.median(prad[1:][cnt[1:] > 0]))
    contrast = float(prad[b] / med) if med > 0 else float("inf")

    iy, ix = np.nonzero((K >= 0.8 * k0) & (K <= 1.2 * k0))
    phi = np.arctan2(ky[iy], kx[ix])
    pr = Pw[iy, ix]
    harmonics = {f"A{m}": float(abs((pr * np.exp(1j * m * phi)).sum()) / pr.sum()) for m in (2, 4, 6)}

    # local maxima of P on the half plane (wrap along ky, not along kx)
    mx = ndi.maximum_filter(P, size=3, mode=("wrap", "constant"), cval=0.0)
    pk = (P == mx) & (P > 0)
    pk[ky < 0, 0] = False  # (0, -ky) duplicates (0, ky)
    iy, ix = np.nonzero(pk)
    p3 = np.zeros(iy.size)
    for sy in (-1, 0, 1):  # power of the 3x3 neighbourhood of each peak (leakage)
        for sx in (-1, 0, 1):
            jx = ix + sx
            ok = (jx >= 0) & (jx < P.shape[1])
            p3[ok] += P[(iy[ok] + sy) % P.shape[0], jx[ok]]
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
