"""Periodic grid, wave numbers and reusable pyFFTW real FFTs.

Sizes: n = the smallest FFT-friendly integer (2^a 3^b 5^c 7^d, even) with n >= L / lambda * ppw,
where lambda is the theory wavelength and ppw the requested points per wavelength.

FFT normalisation: ``forward`` returns f^ = rfft2(f) / (nx ny), so f = sum_k f^_k e^{i k.x} and the
domain mean of f g is sum_k conj(f^_k) g^_k (Parseval, counting the half-plane weights ``weight``:
2 for columns that stand for a conjugate pair, 1 for the kx = 0 and Nyquist columns).

Real-field projection: after updating f^ in Fourier space, ``project`` maps f^ -> rfft(irfft(f^)),
which makes the Hermitian symmetry of the kx = 0 (and Nyquist) column exact.  Without it the
anti-Hermitian part of that column, invisible to irfft2, can grow in the unstable band
(docs/physics.md, 'Reduced model').  Nyquist modes are removed (``mask``) because their
derivative multipliers i k are not those of a real field, and the 2/3 rule removes aliasing of
the quadratic products.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pyfftw

_THREADS = os.cpu_count() or 1


def fft_friendly(n: int) -> int:
    """Smallest even m >= max(n, 4) whose prime factors are 2, 3, 5, 7.

    Enumerates the products 3^b 5^c 7^d <= m0 and, for each, the least power of two (at least 2) that
    lifts it to m0 or above: O(log^3 n) products instead of a search through the integers.  Above
    2^62 (far beyond any grid that fits in memory) the next power of two is returned.
    """
    m0 = max(int(math.ceil(n)), 4)
    if m0 > 1 << 62:
        return 1 << (m0 - 1).bit_length()
    best = 1 << (m0 - 1).bit_length()  # a power of two >= m0 (even: m0 >= 4)
    p7 = 1
    while p7 < best:
        p5 = p7
        while p5 < best:
            p3 = p5
            while p3 < best:
                q = -(-m0 // p3)  # ceil(m0 / p3): the power of two must reach it
                m = p3 * max(2, 1 << (q - 1).bit_length())
                best = min(best, m)
                p3 *= 3
            p5 *= 5
        p7 *= 7
    return best


def size_for(L: float, wavelength: float, points_per_wavelength: float) -> int:
    """Grid points along a side of length L: fft_friendly(L / wavelength * points_per_wavelength)."""
    n = L / wavelength * points_per_wavelength
    if not math.isfinite(n):
        from ..errors import InputError

        raise InputError(f"a box side of {L:g} h is {L / wavelength:.3g} wavelengths: too long for any grid")
    return fft_friendly(int(math.ceil(n - 1e-9)))


# Peak resident memory of a reduced-model run (bytes): the process base (interpreter, numpy, pyFFTW,
# the Numba kernels, analysis and plotting) plus a cost per point of the model grid that covers the
# spectral arrays (wave numbers, masks, FFT buffers), the relaxation's fields and the coarse-start grid
# (a quarter of the points at the default coarse_ppw); measured peaks of the default scene on 432^2 and
# 1296^2 grids: 490 B per point above a 200 MB base.
BASE_BYTES = 250e6
BYTES_PER_POINT = 640


def memory_estimate(nx: int, ny: int) -> int:
    """Upper bound of the peak resident bytes of a reduced-model run on an nx x ny grid (exact
    integer arithmetic: any size, no overflow)."""
    return int(BASE_BYTES) + BYTES_PER_POINT * int(nx) * int(ny)


class Grid:
    """An nx x ny periodic grid of size Lx x Ly (units of h) with planned real FFTs.

    Arrays in real space are (ny, nx); in Fourier space (ny, nx//2 + 1).  Plans are built once
    (planner ``effort``, default FFTW_ESTIMATE: planning is then instant) and reused; ``threads`` as given
    (the model passes 1 by default, see :func:`wrinkletk.reduced.model.grid_for`).
    """

    def __init__(self, Lx: float, Ly: float, nx: int, ny: int, effort: str = "FFTW_ESTIMATE",
                 threads: int | None = None, dealias: bool = True):
        if nx % 2 or ny % 2:
            raise ValueError("grid sizes must be even")
        self.Lx, self.Ly, self.nx, self.ny = float(Lx), float(Ly), int(nx), int(ny)
        self.dx, self.dy = self.Lx / nx, self.Ly / ny
        self.x = np.arange(nx) * self.dx
        self.y = np.arange(ny) * self.dy
        kx = 2 * np.pi * np.fft.rfftfreq(nx, d=self.dx)
        ky = 2 * np.pi * np.fft.fftfreq(ny, d=self.dy)
        self.KX, self.KY = np.meshgrid(kx, ky)
        self.K2 = self.KX ** 2 + self.KY ** 2
        self.K = np.sqrt(self.K2)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.KXh = np.where(self.K > 0, self.KX / np.where(self.K > 0, self.K, 1.0), 0.0)
            self.KYh = np.where(self.K > 0, self.KY / np.where(self.K > 0, self.K, 1.0), 0.0)
        ix = np.arange(nx // 2 + 1)
        iy = np.abs(np.fft.fftfreq(ny, d=1.0 / ny)).astype(int)
        IX, IY = np.meshgrid(ix, iy)
        nyq = (IX == nx // 2) | (IY == ny // 2)
        keep = ~nyq
        if dealias:
            keep &= (IX < nx / 3.0) & (IY < ny / 3.0)
        keep[0, 0] = False  # the mean of w is pinned (no stiffness at k = 0)
        self.mask = keep
        w = np.full(self.K.shape, 2.0)
        w[:, 0] = 1.0
        w[:, -1] = 1.0  # Nyquist column (nx even)
        self.weight = w
        self.threads = threads or _THREADS
        self.effort = effort
        self._rin = pyfftw.empty_aligned((ny, nx), dtype="float64")
        self._cin = pyfftw.empty_aligned((ny, nx // 2 + 1), dtype="complex128")
        self._fwd = pyfftw.builders.rfft2(self._rin, planner_effort=effort, threads=self.threads,
                                          avoid_copy=True)
        self._bwd = pyfftw.builders.irfft2(self._cin, s=(ny, nx), planner_effort=effort,
                                           threads=self.threads, avoid_copy=True)
        self._scale = 1.0 / (nx * ny)
        self.n_fft = 0

    # -- transforms ---------------------------------------------------------
    def forward(self, f: np.ndarray) -> np.ndarray:
        """f^ = rfft2(f) / (nx ny) (a new array)."""
        self._rin[...] = f
        self.n_fft += 1
        return self._fwd() * self._scale

    def inverse(self, fh: np.ndarray) -> np.ndarray:
        """f = irfft2(f^ * nx ny) (a new array); the input is not modified."""
        self._cin[...] = fh
        self._cin *= 1.0 / self._scale
        self.n_fft += 1
        return self._bwd().copy()

    def project(self, fh: np.ndarray) -> np.ndarray:
        """Re-project onto a real field: rfft(irfft(f^)) (exact Hermitian kx = 0 / Nyquist columns).

        Reference version (2 FFTs); :meth:`hermitian` does the same in place without FFTs.
        """
        return self.forward(self.inverse(fh))

    def hermitian(self, fh: np.ndarray) -> np.ndarray:
        """In place, no FFT: the projection of :meth:`project`.  irfft2 sees only the Hermitian part
        (a_ky + conj(a_-ky)) / 2 of the kx = 0 and Nyquist columns (the other columns stand for their
        conjugates), so rfft(irfft(f^)) replaces those two columns by it.  Returns fh."""
        from ._nb import hermitian_columns

        hermitian_columns(fh)
        return fh

    # -- batched raw transforms (no copies, no normalisation) ----------------
    def batch(self, n: int, direction: str):
        """A batch of n transforms on fixed aligned buffers: returns (inp, out, execute).

        ``direction`` "inverse": inp (n, ny, nx//2+1) complex -> out (n, ny, nx) real, out = sum_k
        inp_k e^{ik.x} (the unnormalised FFTW backward sum is exactly this module's f from f^; the
        input is destroyed).  "forward": inp (n, ny, nx) real -> out (n, ny, nx//2+1) complex, out =
        rfft2(inp) (not divided by nx ny: the caller folds 1/(nx ny) into the real-space product it
        writes).  The energy writes its spectral/real products straight into ``inp`` from Numba
        loops and reads ``out`` in place, so a transform costs no copy and no scaling pass.
        """
        c = (n, self.ny, self.nx // 2 + 1)
        r = (n, self.ny, self.nx)
        if direction == "inverse":
            inp = pyfftw.empty_aligned(c, dtype="complex128")
            out = pyfftw.empty_aligned(r, dtype="float64")
            plan = pyfftw.FFTW(inp, out, axes=(-2, -1), direction="FFTW_BACKWARD",
                               flags=(self.effort, "FFTW_DESTROY_INPUT"), threads=self.threads)
        elif direction == "forward":
            inp = pyfftw.empty_aligned(r, dtype="float64")
            out = pyfftw.empty_aligned(c, dtype="complex128")
            plan = pyfftw.FFTW(inp, out, axes=(-2, -1), direction="FFTW_FORWARD",
                               flags=(self.effort,), threads=self.threads)
        else:
            raise ValueError(direction)
        inp[...] = 0.0
        out[...] = 0.0

        def execute(_plan=plan, _n=n):
            self.n_fft += _n
            _plan.execute()

        return inp, out, execute

    def mean_product(self, ah: np.ndarray, bh: np.ndarray) -> float:
        """Domain mean of a b from their (masked or full) half-plane coefficients (Parseval)."""
        from ._nb import mean_product

        return float(mean_product(np.ascontiguousarray(ah, dtype=complex), np.ascontiguousarray(bh, dtype=complex),
                                  self.weight))

    @property
    def area(self) -> float:
        return self.Lx * self.Ly


def resample(fh: np.ndarray, src: "Grid", dst: "Grid") -> np.ndarray:
    """Spectral transfer of half-plane coefficients between two grids of the same box.

    The coefficients are the physical Fourier amplitudes (``forward`` divides by nx ny), so a mode
    e^{i k.x} keeps its coefficient: modes present on both grids are copied, modes only on ``dst``
    are zero (prolongation = exact trigonometric interpolation), modes only on ``src`` are dropped
    (restriction = truncation); the result is masked with ``dst.mask`` and made Hermitian.
    """
    if abs(src.Lx - dst.Lx) > 1e-12 * src.Lx or abs(src.Ly - dst.Ly) > 1e-12 * src.Ly:
        raise ValueError("resample: grids of different boxes")
    out = np.zeros(dst.K.shape, complex)
    mx = min(src.nx, dst.nx) // 2  # kx indices 0 .. mx - 1 (Nyquist of the smaller grid excluded)
    my = min(src.ny, dst.ny) // 2  # ky indices -(my - 1) .. my - 1
    out[:my, :mx] = fh[:my, :mx]
    out[dst.ny - my + 1:, :mx] = fh[src.ny - my + 1:, :mx]
    out = np.where(dst.mask, out, 0.0)
    return dst.hermitian(out)
