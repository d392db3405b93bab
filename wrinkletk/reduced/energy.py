"""Reduced energy E[w] of the film/substrate bilayer and its exact discrete gradient.

Energy per unit reference area, relative to the flat confined state (units mu_s h; h = 1)::

    E[w] = min_u < D/2 (lap w)^2 + 1/2 N:e >  +  E_s[u, w]  +  E_corr[w]  +  E_3[w]  -  E_flat

FvK film (Huang, Hong & Suo, JMPS 53 (2005) 2101; docs/physics.md, 'Reduced model'), <.> the domain mean::

    e_ab = E_ab - eps_m delta_ab + (u_a,b + u_b,a)/2 + w,a w,b / 2,
    N_ab = Ebar h [(1 - nu) e_ab + nu e_gg delta_ab],   D = Ebar h^3 / 12,   Ebar = 2 mu_f/(1 - nu)

with E_ab the imposed mean strain (sequential loading: E_yy = stretch_y) and eps_m the mismatch,
set so that the flat film carries the exact homogeneous prestress, Ebar h (1 + nu) eps_m = N0(eps_p)
= -P11 h (:mod:`.onset`; both energy conventions enter through P11 and the g-scaled moduli).

Substrate (:mod:`wrinkletk.substrate`): E_s = 1/2 sum_k [conj(u_L) t_L + conj(u_T) t_T + conj(w) t_z] with the
interface displacement (u, w) of the film mid-plane (HHS convention).

In-plane displacement eliminated exactly: for every k != 0 the minimiser of the (quadratic in u)
discrete energy is, with f = grad w grad w / 2 and b = -i Ebar h [(1-nu) f^ k + nu tr(f^) k]::

    (Ebar h k^2 + Kxx) u_L = -b_L + i Kxz w^,     (Ebar h k^2 (1-nu)/2 + KTT) u_T = -b_T,

so E[w] is a function of w alone and dE/dw = the partial derivative at that u (envelope theorem):

    G = D lap^2 w - div(N grad w) + t_z + Delta w + f_3.

Linear operator about the flat state (all u eliminated), per mode w^ e^{ik.x}::

    L(k) = D k^4 + Kzz - Kxz^2 / (Ebar h k^2 + Kxx) + k.N0.k + Delta(k)          (k.N0.k < 0)

``Delta`` (exact-onset correction, issue 3 item 2) makes the equibiaxial L(k) equal to
k^2 (N_n(k) - N0(eps_p)), with N_n the exact neutral prestress of the finite-strain bilayer, so that
the reduced model's neutral curve is the exact one: onset and wavelength agree with
``wrinkletk theory`` by construction (tested by measuring them from E itself).  Outside the
tabulated band the ratio N_n / N_fvk is held at its edge value.  Delta = 0 reproduces plain FvK.

Cubic symmetry-breaking term (docs/physics.md, 'Weakly nonlinear (cubic) theory'), translation
invariant, Lambda = multiplier |k|::

    E_3 = (2/3) C3 mu_s / k_c < (Lambda w)^3 >,     f_3 = 2 C3 mu_s / k_c Lambda[(Lambda w)^2]

On the critical circle, for a triad w = sum_j a_j cos(k_j.x), E_3 = C3 mu_s k_c^2 a1 a2 a3; C3 > 0
lowers the energy of hexagonal dents (a1 a2 a3 < 0).  The value of C3 is documented in
:mod:`.cubic`.

Permanent imperfection (``imperfection.kind = "permanent"``): a stress-free initial shape w0 of the
film, as the geometric imperfection of the FE mesh (and the paper's ABAQUS model).  Marguerre's
equations of the initially deflected plate (Marguerre, Proc. 5th Int. Congr. Appl. Mech. 1938;
Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, 2nd ed. 1959, Sec. 97 "initially bent
plates"; Koiter's imperfection sensitivity, Hutchinson & Koiter, Appl. Mech. Rev. 23 (1970) 1353)
measure every strain from the imperfect shape.  With v = w - w0 the displacement from it::

    e_ab = E_ab - eps_m delta_ab + (u_a,b + u_b,a)/2 + (w,a w,b - w0,a w0,b)/2,
    bending D/2 (lap v)^2,   substrate E_s[u, v],   Delta and E_3 on v,

i.e. the film's mid-plane stretch is that of the deflected minus that of the initial shape (the
exact Green strain of z = w(x) minus that of z = w0(x), to the FvK order), the curvature change is
lap(w - w0), and the substrate, stress-free in the imperfect shape, is loaded by the interface
displacement (u, v).  So E[w0] = 0 (stress-free: the flat-state energy), and the gradient is

    G = D lap^2 v + Delta v + t_z(u, v) + f_3(v) - div(N grad w),    N = N0 + C:(sym grad u + f),

with f = (grad w grad w - grad w0 grad w0)/2.  Without w0 (v = w) this is the energy above.
Linear response below onset: per mode, with L(k) = L_stiff(k) + k.N0.k (L_stiff = k^2 N_n(k) the
stiff part, exact-onset corrected), the stationarity of the quadratic part
1/2 L_stiff |v|^2 + 1/2 k.N0.k (|w|^2 - |w0|^2) gives L_stiff v + k.N0.k w = 0, so

    w^(k) = L_stiff(k) / L(k) w0^(k) = w0^(k) / (1 - N0 / N_n(k))      (equibiaxial, N0 = -N0 delta)

the classical amplification 1 / (1 - P/P_cr(k)) of an imperfect column/plate (Timoshenko & Gere,
Theory of Elastic Stability, 1961, Sec. 1.12), per mode, with each mode's own neutral prestress
N_n(k).  At k_c near onset it is 1 / (alpha (1 - eps_p/eps_c)), alpha = d ln(N0/N_n)/d ln eps_p at
eps_c: N0 is not linear in eps_p and the moduli are g-scaled (measured: 8.18 at 0.9 eps_c and 80.2
at 0.99 eps_c for mu_ratio 10, alpha = 1.25; 9.53 and 94.8 at 100, alpha = 1.055; expanded
convention).  Tested in tests/test_reduced_imperfection.py.

Discretisation: spectral derivatives (Nyquist modes removed, 2/3 dealiasing of w), the energy is a
grid sum, and the gradient is its exact derivative (tested against finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq, minimize_scalar

from . import _nb
from . import onset as onset_link
from .grid import Grid
from ..membrane import film_constants
from ..substrate import SubstrateKernel, stiffness_nd


@dataclass(frozen=True)
class Material:
    mu_ratio: float = 10.0
    K_over_mu: float = 20.0
    depth: float = math.inf
    energy_per: str = "reference"


def fvk_stiffness(k, mat: Material, eps_p: float) -> np.ndarray:
    """FvK + exact substrate, u eliminated: D k^4 + Kzz - Kxz^2/(Ebar h k^2 + Kxx) (no prestress)."""
    k = np.asarray(k, dtype=float)
    Ebar, nu, D = film_constants(mat.mu_ratio, mat.K_over_mu, eps_p, mat.energy_per)
    q = k * mat.depth if math.isfinite(mat.depth) else np.full_like(k, np.inf)
    S, _ = stiffness_nd(q, mat.K_over_mu)
    Kxx, Kxz, Kzz = k * S[..., 0, 0], k * S[..., 0, 1], k * S[..., 1, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = D * k ** 4 + Kzz - np.where(k > 0, Kxz ** 2 / (Ebar * k ** 2 + Kxx), 0.0)
    return out


def fvk_neutral_eps(k: float, mat: Material) -> float:
    """eps_p at which the FvK operator vanishes for wave number k (equibiaxial)."""
    def f(e):
        return fvk_stiffness(np.array([k]), mat, e)[0] - k * k * onset_link.prestress(
            e, mat.mu_ratio, mat.K_over_mu, mat.energy_per, exact=False)
    return brentq(f, 1e-9, 2.0, xtol=1e-14)


def fvk_onset(mu_ratio: float, K_over_mu: float, depth: float, energy_per: str) -> tuple[float, float]:
    """(eps_c, k_c) of plain FvK with the exact substrate kernel (for comparison with the exact onset)."""
    mat = Material(mu_ratio, K_over_mu, depth, energy_per)
    nu = (3 * K_over_mu - 2) / (2 * (3 * K_over_mu + 1))
    k0 = (3.0 / (mu_ratio)) ** (1 / 3) * (1.0 + 0 * nu)
    res = minimize_scalar(lambda lk: fvk_neutral_eps(math.exp(lk), mat),
                          bounds=(math.log(k0 / 3), math.log(k0 * 3)), method="bounded",
                          options={"xatol": 1e-10})
    return float(res.fun), float(math.exp(res.x))


class NeutralTarget:
    """N_n(k): the neutral prestress the linear operator is made consistent with."""

    def __init__(self, mat: Material, exact: bool = True):
        self.mat = mat
        self.table = onset_link.neutral_table(mat.mu_ratio, mat.K_over_mu, mat.depth, mat.energy_per) \
            if exact else None
        self.exact = self.table is not None
        if self.exact:
            kt, Nt = self.table
            self._lk = np.log(kt)
            self._spline = CubicSpline(self._lk, np.log(Nt))

    def N_n(self, k: np.ndarray, eps_p: float) -> np.ndarray:
        """Target neutral prestress at wave numbers k (> 0), for the load eps_p (g-scaled moduli)."""
        k = np.asarray(k, dtype=float)
        Nf = fvk_stiffness(k, self.mat, eps_p) / k ** 2
        if not self.exact:
            return Nf
        lk = np.clip(np.log(k), self._lk[0], self._lk[-1])
        kc = np.exp(lk)
        rho = np.exp(self._spline(lk)) / (fvk_stiffness(kc, self.mat, eps_p) / kc ** 2)
        return rho * Nf


class ReducedEnergy:
    """E[w] and dE/dw on a :class:`Grid` for one material; loads set by :meth:`set_load`."""

    def __init__(self, grid: Grid, mat: Material, C3: float = 0.0, k_c: float | None = None,
                 exact_onset: bool = True):
        self.grid, self.mat = grid, mat
        self.C3 = float(C3)
        e_c, kc, _ = onset_link.onset(mat.mu_ratio, mat.K_over_mu, mat.depth, mat.energy_per)
        self.k_c = float(k_c) if k_c else kc
        self.kern = SubstrateKernel(grid.K, mat.K_over_mu, mat.depth)
        self.target = NeutralTarget(mat, exact=exact_onset)
        self._kpos = grid.K > 0
        self.umask = self._kpos & ~self._nyquist(grid)
        self._ikx, self._iky = 1j * grid.KX, 1j * grid.KY
        self._zero = np.zeros(grid.K.shape, complex)
        self.w0h = None  # permanent imperfection (set_imperfection)
        self._f0 = np.zeros((1, 1, 1))
        self.set_load(e_c)

    def set_imperfection(self, w0h: np.ndarray | None) -> None:
        """Permanent (stress-free) imperfection w0 from its masked half-plane coefficients (None: none).

        Precomputes f0 = grad w0 grad w0 / 2 in real space (scaled by 1/(nx ny) as the products of
        :meth:`energy_gradient`), computed with the same transforms as the products of w, so that
        E[w0] = 0 to round-off."""
        g = self.grid
        if w0h is None:
            self.w0h, self._f0 = None, np.zeros((1, 1, 1))
            return
        w0h = np.ascontiguousarray(np.where(g.mask, w0h, 0.0), dtype=complex)
        w0x, w0y = g.inverse(1j * g.KX * w0h), g.inverse(1j * g.KY * w0h)
        scale = 1.0 / (g.nx * g.ny)
        self.w0h = w0h
        self._f0 = np.ascontiguousarray(np.stack([0.5 * scale * w0x * w0x, 0.5 * scale * w0x * w0y,
                                                  0.5 * scale * w0y * w0y]))

    @staticmethod
    def _nyquist(g: Grid) -> np.ndarray:
        ix = np.arange(g.nx // 2 + 1)
        iy = np.abs(np.fft.fftfreq(g.ny, d=1.0 / g.ny)).astype(int)
        IX, IY = np.meshgrid(ix, iy)
        return (IX == g.nx // 2) | (IY == g.ny // 2)

    # -- load -----------------------------------------------------------------
    def set_load(self, eps_p: float, Exx: float = 0.0, Eyy: float = 0.0) -> None:
        m, g = self.mat, self.grid
        self.eps_p, self.Exx, self.Eyy = float(eps_p), float(Exx), float(Eyy)
        self.Ebar, self.nu, self.D = film_constants(m.mu_ratio, m.K_over_mu, eps_p, m.energy_per)
        self.N0 = onset_link.prestress(eps_p, m.mu_ratio, m.K_over_mu, m.energy_per,
                                       exact=self.target.exact)
        self.eps_m = self.N0 / (self.Ebar * (1.0 + self.nu))
        Eh, nu = self.Ebar, self.nu
        e0 = np.array([[Exx - self.eps_m, 0.0], [0.0, Eyy - self.eps_m]])
        self.e0 = e0
        self.N0ab = Eh * ((1 - nu) * e0 + nu * np.trace(e0) * np.eye(2))
        self.E_flat = 0.5 * float(np.sum(self.N0ab * e0))
        k = g.K
        kern = self.kern
        self.Au_L = np.where(self.umask, Eh * g.K2 + kern.Kxx, 1.0)
        self.Au_T = np.where(self.umask, Eh * g.K2 * (1 - nu) / 2 + kern.KTT, 1.0)
        # exact-onset correction Delta(k) = k^2 N_n(k) - (D k^4 + Kzz - Kxz^2/(Eh k^2 + Kxx))
        kk = np.where(self._kpos, k, 1.0)
        base = self.D * g.K2 ** 2 + kern.Kzz - np.where(self._kpos, kern.Kxz ** 2 / self.Au_L, 0.0)
        if self.target.exact:
            if getattr(self, "_k_unique", None) is None:  # depends on the grid only: once per energy
                self._k_unique = np.unique(kk.ravel(), return_inverse=True)
            uk, inv = self._k_unique
            Nn = self.target.N_n(uk, eps_p)[inv].reshape(kk.shape)
            self.Delta = np.where(self._kpos, kk ** 2 * Nn - base, 0.0)
        else:
            self.Delta = np.zeros_like(k)
        kNk = g.KX ** 2 * self.N0ab[0, 0] + 2 * g.KX * g.KY * self.N0ab[0, 1] + g.KY ** 2 * self.N0ab[1, 1]
        # linear operator about the flat state (used by the stepper and the tests)
        self.L = np.where(self._kpos, base + self.Delta + kNk, 0.0)
        self.L_stiff = np.where(self._kpos, base + self.Delta, 0.0)  # without the (destabilising) prestress
        self._linm = np.ascontiguousarray(self.D * g.K2 ** 2 + self.Delta)

    # -- energy and gradient -----------------------------------------------------
    def _buffers(self):
        """Batched FFT buffers/plans (:meth:`Grid.batch`), built on first use and kept."""
        c3 = self.C3 != 0.0
        if getattr(self, "_bufs", None) is None or self._bufs_c3 != c3:
            g = self.grid
            self._bufs_c3 = c3
            self._bufs = (g.batch(3 if c3 else 2, "inverse"), g.batch(4 if c3 else 3, "forward"),
                          g.batch(3, "inverse"), g.batch(2, "forward"), np.empty(g.K.shape, complex))
        return self._bufs

    def energy_gradient(self, wh: np.ndarray, want_grad: bool = True):
        """(E, G^) for the masked coefficients w^; G^ such that dE = sum weight Re(conj(G^) dw^).

        Fused Numba loops (:mod:`._nb`) of the expressions of :meth:`_energy_gradient_numpy`, on
        four batched FFTs with fixed buffers (no copies, 1/(nx ny) folded into the real-space
        products).  FFTs per call: 2 inverse (grad w) + 3 forward (f = grad w grad w / 2) + 3 inverse
        (strains) + 2 forward (N grad w), plus 1 inverse and 1 forward with the cubic term: 10 (12).
        The returned G^ is a new array; the buffers are reused.
        """
        g, kern = self.grid, self.kern
        Eh, nu = self.Ebar, self.nu
        wh = np.ascontiguousarray(wh, dtype=complex)
        (ci1, r1, inv1), (rp, f, fwd1), (cd, rd, inv2), (rq, qh, fwd2), base = self._buffers()
        c3on = self.C3 != 0.0
        scale = 1.0 / (g.nx * g.ny)
        has_w0 = self.w0h is not None
        vh = wh - self.w0h if has_w0 else wh  # substrate / bending deflection v = w - w0
        _nb.spectral_derivs(wh, vh, g.KX, g.KY, g.K, c3on, ci1)
        inv1()
        s3 = _nb.real_products(r1, c3on, scale, has_w0, self._f0, rp)
        fwd1()
        E_lin_sub = _nb.fourier_u(f[0], f[1], f[2], vh, g.KX, g.KY, g.KXh, g.KYh, kern.Kxx, kern.Kxz, kern.KTT,
                                  kern.Kzz, self.Au_L, self.Au_T, self.umask, self._linm, g.weight, Eh, nu,
                                  cd[0], cd[1], cd[2], base)
        inv2()
        N0 = self.N0ab
        E_quad = _nb.real_membrane_b(rd, r1[0], r1[1], Eh, nu, N0[0, 0], N0[0, 1], N0[1, 1], scale, rq)
        E = (N0[0, 0] * f[0, 0, 0].real + N0[1, 1] * f[2, 0, 0].real + 2 * N0[0, 1] * f[1, 0, 0].real
             + E_quad + E_lin_sub)
        c3 = 0.0
        L2h = self._zero
        if c3on:
            E += (2.0 / 3.0) * self.C3 / self.k_c * s3 * scale
            L2h = f[3]
            c3 = 2.0 * self.C3 / self.k_c
        if not want_grad:
            return float(E), None
        fwd2()
        G = np.empty(wh.shape, complex)
        _nb.assemble_gradient(base, qh[0], qh[1], g.KX, g.KY, g.mask, c3, g.K, L2h, G)
        return float(E), G

    def _energy_gradient_numpy(self, wh: np.ndarray, want_grad: bool = True):
        """Reference numpy implementation of :meth:`energy_gradient` (same result, slower)."""
        g, kern = self.grid, self.kern
        Eh, nu = self.Ebar, self.nu
        ikx, iky = 1j * g.KX, 1j * g.KY
        wx = g.inverse(ikx * wh)
        wy = g.inverse(iky * wh)
        w0 = self.w0h if self.w0h is not None else self._zero
        w0x, w0y = g.inverse(ikx * w0), g.inverse(iky * w0)
        fxx = g.forward(0.5 * (wx * wx - w0x * w0x))
        fxy = g.forward(0.5 * (wx * wy - w0x * w0y))
        fyy = g.forward(0.5 * (wy * wy - w0y * w0y))
        vh = wh - w0  # the substrate, bending and cubic terms act on v = w - w0
        # b = -i Eh [(1-nu) f k + nu tr f k]
        tr = fxx + fyy
        bx = -1j * Eh * ((1 - nu) * (fxx * g.KX + fxy * g.KY) + nu * tr * g.KX)
        by = -1j * Eh * ((1 - nu) * (fxy * g.KX + fyy * g.KY) + nu * tr * g.KY)
        bL = bx * g.KXh + by * g.KYh
        bT = -bx * g.KYh + by * g.KXh
        uL = np.where(self.umask, (-bL + 1j * kern.Kxz * vh) / self.Au_L, 0.0)
        uT = np.where(self.umask, -bT / self.Au_T, 0.0)
        ux = uL * g.KXh - uT * g.KYh
        uy = uL * g.KYh + uT * g.KXh
        # strains in real space
        # strain change d = sym grad u + f; e = e0 + d.  Membrane energy relative to the flat
        # state, written without cancellation: 1/2 N:e - 1/2 N0:e0 = N0:<f> + 1/2 <d:C:d>
        dxx = g.inverse(ikx * ux + fxx)
        dyy = g.inverse(iky * uy + fyy)
        dxy = g.inverse(0.5 * (iky * ux + ikx * uy) + fxy)
        trd = dxx + dyy
        Mxx = Eh * ((1 - nu) * dxx + nu * trd)
        Myy = Eh * ((1 - nu) * dyy + nu * trd)
        Mxy = Eh * (1 - nu) * dxy
        N0 = self.N0ab
        E_mem = (N0[0, 0] * fxx[0, 0].real + N0[1, 1] * fyy[0, 0].real + 2 * N0[0, 1] * fxy[0, 0].real
                 + 0.5 * float(np.mean(Mxx * dxx + Myy * dyy + 2 * Mxy * dxy)))
        Nxx = Mxx + N0[0, 0]
        Nyy = Myy + N0[1, 1]
        Nxy = Mxy + N0[0, 1]
        # substrate t^ and the linear w terms
        tL = kern.Kxx * uL - 1j * kern.Kxz * vh
        tT = kern.KTT * uT
        tz = kern.Kzz * vh + 1j * kern.Kxz * uL
        E_sub = 0.5 * (g.mean_product(uL, tL) + g.mean_product(uT, tT) + g.mean_product(vh, tz))
        lin = self.D * g.K2 ** 2 * vh + self.Delta * vh
        E_lin = 0.5 * g.mean_product(vh, lin)
        E = E_mem + E_sub + E_lin
        lw = None
        if self.C3 != 0.0:
            lw = g.inverse(g.K * vh)
            E += (2.0 / 3.0) * self.C3 / self.k_c * float(np.mean(lw ** 3))
        if not want_grad:
            return E, None
        Qx = g.forward(Nxx * wx + Nxy * wy)
        Qy = g.forward(Nxy * wx + Nyy * wy)
        G = lin + tz - (ikx * Qx + iky * Qy)
        if lw is not None:
            G = G + 2.0 * self.C3 / self.k_c * g.K * g.forward(lw * lw)
        G = np.where(g.mask, G, 0.0)
        return E, G

    def energy(self, wh: np.ndarray) -> float:
        return self.energy_gradient(wh, want_grad=False)[0]
