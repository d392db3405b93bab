"""Film constants and the exact elimination of the film's in-plane displacement (theory level).

Used by both models: the reduced energy (:mod:`wrinkletk.reduced.energy`) eliminates the
mid-plane displacement u of the FvK film for every Fourier mode, and the FE warm start
(:mod:`wrinkletk.fe.warmstart`) recomputes u from a reduced result's w with the same
elimination (docs/physics.md, "Reduced model" and "Material and film constants").

FvK film on the substrate of :mod:`wrinkletk.substrate` (Huang, Hong & Suo, JMPS 53 (2005)
2101).  With f = grad w grad w / 2 the film stretch of the deflection and, per wave vector k
(L along k, T normal to it), b = -i Ebar h [(1-nu) f^ k + nu tr(f^) k], the minimiser of the
membrane + substrate energy at fixed w is::

    (Ebar h k^2 + Kxx) u_L = -b_L + i Kxz w^,     (Ebar h k^2 (1-nu)/2 + KTT) u_T = -b_T

with the substrate multipliers Kxx, Kxz, KTT (:class:`wrinkletk.substrate.SubstrateKernel`).
"""

from __future__ import annotations

import numpy as np

from . import material
from .substrate import SubstrateKernel


def film_constants(mu_ratio: float, K_over_mu: float, eps_p: float, energy_per: str) -> tuple[float, float, float]:
    """(Ebar_f, nu_f, D) of the film, linearised, moduli scaled by g for ``energy_per='expanded'``.

    Ebar = E/(1 - nu^2) = 2 mu/(1 - nu) (E = 2 mu (1 + nu)), D = Ebar h^3 / 12, h = 1.
    """
    mu, _, _ = material.layer_constants(mu_ratio, K_over_mu * mu_ratio, eps_p, energy_per)
    nu = material.poisson_ratio(K_over_mu)
    Ebar = 2.0 * mu / (1.0 - nu)
    return Ebar, nu, Ebar / 12.0


def wavenumbers(shape: tuple[int, int], Px: float, Py: float) -> tuple[np.ndarray, np.ndarray]:
    """(kx, ky) of the full FFT of an (ny, nx) grid on periods (Px, Py)."""
    ny, nx = shape
    return 2 * np.pi * np.fft.fftfreq(nx, d=Px / nx), 2 * np.pi * np.fft.fftfreq(ny, d=Py / ny)


def membrane_displacement(w: np.ndarray, Px: float, Py: float, membrane: dict) -> tuple[np.ndarray, np.ndarray]:
    """Film mid-plane in-plane displacement (ux, uy) on the grid of w (periods Px, Py) that minimises
    the FvK membrane + substrate energy at fixed w (the elimination of the module docstring, on the
    half-space kernel).  ``membrane``: mu_ratio, K_over_mu, eps_p, energy_per."""
    Eh, nu, _ = film_constants(membrane["mu_ratio"], membrane["K_over_mu"], membrane["eps_p"], membrane["energy_per"])
    kx, ky = wavenumbers(w.shape, Px, Py)
    KX, KY = np.meshgrid(kx, ky)
    K = np.hypot(KX, KY)
    pos = K > 0
    Kh = np.where(pos, K, 1.0)
    KXh, KYh = KX / Kh, KY / Kh
    kern = SubstrateKernel(K, membrane["K_over_mu"])
    wh = np.fft.fft2(w)
    wx, wy = np.real(np.fft.ifft2(1j * KX * wh)), np.real(np.fft.ifft2(1j * KY * wh))
    fxx, fxy, fyy = (np.fft.fft2(0.5 * a * b) for a, b in ((wx, wx), (wx, wy), (wy, wy)))
    tr = fxx + fyy
    bx = -1j * Eh * ((1 - nu) * (fxx * KX + fxy * KY) + nu * tr * KX)
    by = -1j * Eh * ((1 - nu) * (fxy * KX + fyy * KY) + nu * tr * KY)
    bL = bx * KXh + by * KYh
    bT = -bx * KYh + by * KXh
    uL = np.where(pos, (-bL + 1j * kern.Kxz * wh) / np.where(pos, Eh * K**2 + kern.Kxx, 1.0), 0.0)
    uT = np.where(pos, -bT / np.where(pos, Eh * K**2 * (1 - nu) / 2 + kern.KTT, 1.0), 0.0)
    return np.real(np.fft.ifft2(uL * KXh - uT * KYh)), np.real(np.fft.ifft2(uL * KYh + uT * KXh))
