"""Fused Numba loops of :meth:`wrinkletk.reduced.energy.ReducedEnergy.energy_gradient`.

They evaluate exactly the expressions written in numpy in ``ReducedEnergy._energy_gradient_numpy``
(kept as the readable reference and compared in the tests), without the temporaries.

Serial on purpose: each loop is a few milliseconds, so a parallel region's thread start-up and
the wait for a busy core cost more than they save on a shared machine (docs/architecture.md,
"Performance habits").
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
def hermitian_columns(fh):
    """In place: kx = 0 and Nyquist columns replaced by their Hermitian part (see Grid.hermitian)."""
    ny, nk = fh.shape
    for j in (0, nk - 1):
        for i in range(ny // 2 + 1):
            i2 = (ny - i) % ny
            a = fh[i, j]
            b = fh[i2, j]
            v = 0.5 * (a + b.conjugate())
            fh[i, j] = v
            fh[i2, j] = v.conjugate()


@njit(cache=True)
def spectral_derivs(wh, vh, KX, KY, K, with_lw, out):
    """out[0] = i kx w^, out[1] = i ky w^, out[2] = |k| v^ (if with_lw): inputs of the inverse batch.

    v = w - w0 is the substrate deflection (v = w without a permanent imperfection)."""
    ny, nk = wh.shape
    for i in range(ny):
        for j in range(nk):
            w = wh[i, j]
            out[0, i, j] = 1j * KX[i, j] * w
            out[1, i, j] = 1j * KY[i, j] * w
            if with_lw:
                out[2, i, j] = K[i, j] * vh[i, j]


@njit(cache=True)
def real_products(r, with_lw, scale, with_f0, f0, out):
    """out[0..2] = scale * (wx^2/2, wx wy/2, wy^2/2) - f0[0..2] (if with_f0; f0 = scale * grad w0 grad w0
    / 2 of a permanent imperfection), out[3] = scale * lw^2 (if with_lw: r[2] = lw); returns sum lw^3
    (0 without)."""
    ny, nx = r.shape[1], r.shape[2]
    s3 = 0.0
    for i in range(ny):
        for j in range(nx):
            a = r[0, i, j]
            b = r[1, i, j]
            if with_f0:
                out[0, i, j] = 0.5 * scale * a * a - f0[0, i, j]
                out[1, i, j] = 0.5 * scale * a * b - f0[1, i, j]
                out[2, i, j] = 0.5 * scale * b * b - f0[2, i, j]
            else:
                out[0, i, j] = 0.5 * scale * a * a
                out[1, i, j] = 0.5 * scale * a * b
                out[2, i, j] = 0.5 * scale * b * b
            if with_lw:
                c = r[2, i, j]
                out[3, i, j] = scale * c * c
                s3 += c * c * c
    return s3


@njit(cache=True)
def real_membrane_b(d, wx, wy, Eh, nu, N0xx, N0xy, N0yy, scale, Q):
    """Membrane forces N = N0 + C:d (d = (dxx, dyy, dxy)), fluxes Q[0..1] = scale * N grad w;
    returns <d:C:d>/2."""
    ny, nx = wx.shape
    s = 0.0
    for i in range(ny):
        for j in range(nx):
            a, c, b = d[0, i, j], d[1, i, j], d[2, i, j]
            tr = a + c
            Mxx = Eh * ((1 - nu) * a + nu * tr)
            Myy = Eh * ((1 - nu) * c + nu * tr)
            Mxy = Eh * (1 - nu) * b
            s += Mxx * a + Myy * c + 2 * Mxy * b
            Nxx, Nyy, Nxy = Mxx + N0xx, Myy + N0yy, Mxy + N0xy
            Q[0, i, j] = scale * (Nxx * wx[i, j] + Nxy * wy[i, j])
            Q[1, i, j] = scale * (Nxy * wx[i, j] + Nyy * wy[i, j])
    return 0.5 * s / (ny * nx)


@njit(cache=True)
def step_update(wh, G, A, dt, mask, prev, beta, out):
    """Semi-implicit step plus momentum: out = S(w^) + beta (w^ - prev), masked (beta = 0: plain)."""
    ny, nk = wh.shape
    for i in range(ny):
        for j in range(nk):
            if mask[i, j]:
                w = wh[i, j]
                v = (w - dt * (G[i, j] - A[i, j] * w)) / (1.0 + dt * A[i, j])
                if beta != 0.0:
                    v += beta * (w - prev[i, j])
                out[i, j] = v
            else:
                out[i, j] = 0.0


@njit(cache=True)
def step_norms(wh, G, A, weight):
    """(<w^2>, <(A w)^2>, <G^2>) by Parseval (domain means)."""
    ny, nk = wh.shape
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    for i in range(ny):
        for j in range(nk):
            w = wh[i, j]
            aw = A[i, j] * w
            g = G[i, j]
            wt = weight[i, j]
            s0 += wt * (w.real * w.real + w.imag * w.imag)
            s1 += wt * (aw.real * aw.real + aw.imag * aw.imag)
            s2 += wt * (g.real * g.real + g.imag * g.imag)
    return s0, s1, s2
