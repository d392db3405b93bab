"""Fused Numba loops of :meth:`wrinkletk.reduced.energy.ReducedEnergy.energy_gradient`.

They evaluate exactly the expressions written in numpy in ``ReducedEnergy._energy_gradient_numpy``
(kept as the readable reference and compared in the tests), without the temporaries.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def fourier_u(fxx, fxy, fyy, wh, KX, KY, KXh, KYh, Kxx, Kxz, KTT, Kzz, AuL, AuT, umask, linm, weight,
              Eh, nu, dxx, dyy, dxy, base):
    """In-plane solve per mode; strain changes d^, base = lin w^ + t_z; returns E_sub + E_lin."""
    ny, nk = wh.shape
    esum = 0.0
    for i in range(ny):
        for j in range(nk):
            w = wh[i, j]
            kx, ky = KX[i, j], KY[i, j]
            a, b, c = fxx[i, j], fxy[i, j], fyy[i, j]
            tr = a + c
            bx = -1j * Eh * ((1 - nu) * (a * kx + b * ky) + nu * tr * kx)
            by = -1j * Eh * ((1 - nu) * (b * kx + c * ky) + nu * tr * ky)
            uL = 0j
            uT = 0j
            if umask[i, j]:
                kxh, kyh = KXh[i, j], KYh[i, j]
                bL = bx * kxh + by * kyh
                bT = -bx * kyh + by * kxh
                uL = (-bL + 1j * Kxz[i, j] * w) / AuL[i, j]
                uT = -bT / AuT[i, j]
                ux = uL * kxh - uT * kyh
                uy = uL * kyh + uT * kxh
            else:
                ux = 0j
                uy = 0j
            dxx[i, j] = 1j * kx * ux + a
            dyy[i, j] = 1j * ky * uy + c
            dxy[i, j] = 0.5 * (1j * ky * ux + 1j * kx * uy) + b
            tL = Kxx[i, j] * uL - 1j * Kxz[i, j] * w
            tT = KTT[i, j] * uT
            tz = Kzz[i, j] * w + 1j * Kxz[i, j] * uL
            lin = linm[i, j] * w
            q = (uL.conjugate() * tL + uT.conjugate() * tT + w.conjugate() * (tz + lin)).real
            esum += weight[i, j] * q
            base[i, j] = lin + tz
    return 0.5 * esum


@njit(cache=True)
def real_membrane(dxx, dyy, dxy, wx, wy, Eh, nu, N0xx, N0xy, N0yy, Qx, Qy):
    """Membrane forces N = N0 + C:d, fluxes Q = N grad w; returns <d:C:d>/2."""
    ny, nx = dxx.shape
    s = 0.0
    for i in range(ny):
        for j in range(nx):
            a, c, b = dxx[i, j], dyy[i, j], dxy[i, j]
            tr = a + c
            Mxx = Eh * ((1 - nu) * a + nu * tr)
            Myy = Eh * ((1 - nu) * c + nu * tr)
            Mxy = Eh * (1 - nu) * b
            s += Mxx * a + Myy * c + 2 * Mxy * b
            Nxx, Nyy, Nxy = Mxx + N0xx, Myy + N0yy, Mxy + N0xy
            Qx[i, j] = Nxx * wx[i, j] + Nxy * wy[i, j]
            Qy[i, j] = Nxy * wx[i, j] + Nyy * wy[i, j]
    return 0.5 * s / (ny * nx)


@njit(cache=True)
def assemble_gradient(base, Qxh, Qyh, KX, KY, mask, c3, K, L2h, G):
    ny, nk = base.shape
    for i in range(ny):
        for j in range(nk):
            if mask[i, j]:
                v = base[i, j] - 1j * (KX[i, j] * Qxh[i, j] + KY[i, j] * Qyh[i, j])
                if c3 != 0.0:
                    v += c3 * K[i, j] * L2h[i, j]
                G[i, j] = v
            else:
                G[i, j] = 0.0


@njit(cache=True)
def mean_product(ah, bh, weight):
    ny, nk = ah.shape
    s = 0.0
    for i in range(ny):
        for j in range(nk):
            s += weight[i, j] * (ah[i, j].conjugate() * bh[i, j]).real
    return s


@njit(cache=True)
def semi_implicit(wh, G, A, dt, mask, out):
    ny, nk = wh.shape
    for i in range(ny):
        for j in range(nk):
            if mask[i, j]:
                out[i, j] = (wh[i, j] - dt * (G[i, j] - A[i, j] * wh[i, j])) / (1.0 + dt * A[i, j])
            else:
                out[i, j] = 0.0
