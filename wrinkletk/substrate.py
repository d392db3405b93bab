"""Substrate response in Fourier space (linear elastic, compressible, stress-free base state).

Problem.  An isotropic linear elastic substrate (shear modulus mu_s = 1, Lame ratio
lambda/mu = K/mu - 2/3) fills -H < z < 0 (H = ``depth``; ``inf`` = half-space).  Its top face
z = 0 is given the displacement of one real in-plane mode of wave number k::

    u_x = a sin(k x),   u_z = b cos(k x)          (longitudinal/normal, plane strain)
    u_y = c sin(k x)                              (transverse, anti-plane shear)

Bottom (finite H): roller, u_z = 0 and zero shear traction (sigma_xz = sigma_yz = 0).  The
nominal traction on the substrate's top face, t_i = sigma_iz (outward normal +z: the force per
area the film exerts on the substrate; positive sigma_zz pulls the surface up), is::

    [t_x, t_z] = mu_s k S(kH) @ [a, b]   (t_x ~ sin, t_z ~ cos),   t_y = mu_s k S_TT c.

S is symmetric positive definite (reciprocity; energy 1/2 <t.u> > 0).

Derivation (done here, Navier equations (lambda+mu) grad div u + mu lap u = 0).  With
u_x = U(z) sin kx, u_z = W(z) cos kx, in units k = 1 (z -> kz), the general solution is spanned by
(kappa = (lambda + 3 mu)/(lambda + mu) = 3 - 4 nu, zeta = z + q, q = kH)::

    m1: U = e^z,        W = -e^z
    m2: U = z e^z,      W = (kappa - z) e^z
    m3: U = e^-zeta,    W = e^-zeta
    m4: U = zeta e^-zeta, W = (kappa + zeta) e^-zeta

(substitute: the x-equation gives B = -A for e^z and A + B = kappa A1 / k for the z e^z
partner; likewise with z -> -z).  m3, m4 are written about the bottom so that every basis
function is bounded by O(1 + q) in the layer: the 4 x 4 solve is well conditioned at any kH,
and the half-space is m1, m2 alone.  Stresses: sigma_xz = mu (U' - k W) sin kx,
sigma_zz = [lambda (k U + W') + 2 mu W'] cos kx.  Anti-plane: u_y = c cosh(k(z+H))/cosh(kH)
sin kx, so S_TT = tanh(kH) (roller; shear-free bottom), 1 for the half-space.

Closed forms used as checks (tests): half-space S = [[4(1-nu)/(3-4nu), -2(1-2nu)/(3-4nu)],
[-2(1-2nu)/(3-4nu), 4(1-nu)/(3-4nu)]] in this real sin/cos basis (Huang, Hong & Suo, JMPS 53 (2005)
2101, whose complex convention writes the coupling as +i 2(1-2nu)/(3-4nu); docs/physics.md, 'Exact onset theory');
incompressible half-space diag(2, 2); thin roller layer k S_zz -> (lambda + 2 mu)/H (a Winkler
foundation of modulus lambda + 2 mu, uniaxial strain); and ``wrinkletk.theory.substrate_stiffness``
(an independent implementation).

Complex form used by the spectral model (f = sum f^ e^{i k.x}, k^ = k/|k|, u^_L = k^.u^,
u^_T = (-k^_y, k^_x).u^): u_x = a sin kx is u^_L = -i a, w = b cos kx is w^ = b, hence::

    t^_L = k (S_xx u^_L - i S_xz w^),   t^_z = k (i S_xz u^_L + S_zz w^),   t^_T = k S_TT u^_T

(a Hermitian 2 x 2 form).
"""

from __future__ import annotations

import math

import numpy as np


def lame_ratio(K_over_mu: float) -> float:
    """lambda/mu = K/mu - 2/3 (isotropic linear elasticity)."""
    return K_over_mu - 2.0 / 3.0


def stiffness_nd(q, K_over_mu: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """Dimensionless surface stiffness for q = k H (array; ``inf`` = half-space).

    Returns (S, S_TT): S of shape q.shape + (2, 2) ordered [x (tangential, sin), z (normal, cos)],
    S_TT of shape q.shape.  Multiply by mu_s k for tractions.
    """
    q = np.asarray(q, dtype=float)
    shape = q.shape
    qf = q.ravel()
    lam = lame_ratio(K_over_mu)
    kap = (lam + 3.0) / (lam + 1.0)
    S = np.empty(qf.shape + (2, 2))
    STT = np.ones_like(qf)

    def top_rows(U, dU, W, dW):
        # rows (u_x, u_z, t_x, t_z) at the top, columns = basis functions
        return U, W, dU - W, lam * (U + dW) + 2.0 * dW

    inf = ~np.isfinite(qf)
    # half-space: m1, m2 at z = 0
    if inf.any():
        U = np.array([1.0, 0.0]); W = np.array([-1.0, kap])
        dU = np.array([1.0, 1.0]); dW = np.array([-1.0, kap - 1.0])
        ux, uz, tx, tz = top_rows(U, dU, W, dW)
        A = np.array([ux, uz])          # displacement from coefficients
        T = np.array([tx, tz])
        S[inf] = T @ np.linalg.inv(A)
    fin = ~inf
    if fin.any():
        qq = qf[fin]
        n = qq.size
        e = np.exp(-qq)
        # values at the top z = 0 (zeta = q) and at the bottom z = -q (zeta = 0)
        # m1
        top = np.zeros((n, 4, 4)); bot = np.zeros((n, 2, 4))
        cols_top = []
        # basis at top: (U, dU, W, dW)
        b_top = [
            (np.ones(n), np.ones(n), -np.ones(n), -np.ones(n)),
            (np.zeros(n), np.ones(n), np.full(n, kap), np.full(n, kap - 1.0)),
            (e, -e, e, -e),
            (qq * e, (1.0 - qq) * e, (kap + qq) * e, (1.0 - kap - qq) * e),
        ]
        z = -qq
        b_bot = [
            (e, e, -e, -e),
            (z * e, (1.0 + z) * e, (kap - z) * e, (kap - z - 1.0) * e),
            (np.ones(n), -np.ones(n), np.ones(n), -np.ones(n)),
            (np.zeros(n), np.ones(n), np.full(n, kap), np.full(n, 1.0 - kap)),
        ]
        T = np.zeros((n, 2, 4))
        for j in range(4):
            U, dU, W, dW = b_top[j]
            ux, uz, tx, tz = top_rows(U, dU, W, dW)
            top[:, 0, j] = ux; top[:, 1, j] = uz
            T[:, 0, j] = tx; T[:, 1, j] = tz
            Ub, dUb, Wb, dWb = b_bot[j]
            top[:, 2, j] = Wb                  # u_z = 0 at the bottom
            top[:, 3, j] = dUb - Wb            # sigma_xz = 0 at the bottom (and u_z = 0 there)
        rhs = np.zeros((n, 4, 2)); rhs[:, 0, 0] = 1.0; rhs[:, 1, 1] = 1.0
        coef = np.linalg.solve(top, rhs)       # (n, 4, 2)
        S[fin] = T @ coef
        STT[fin] = np.tanh(qq)
        del cols_top, bot
    S = 0.5 * (S + np.swapaxes(S, -1, -2))     # exact symmetry up to round-off
    return S.reshape(shape + (2, 2)), STT.reshape(shape)


def half_space_closed_form(K_over_mu: float = 20.0) -> np.ndarray:
    """Closed-form half-space S (Huang, Hong & Suo 2005), for tests."""
    lam = lame_ratio(K_over_mu)
    nu = lam / (2.0 * (lam + 1.0))
    d = 3.0 - 4.0 * nu
    return np.array([[4 * (1 - nu) / d, 2 * (1 - 2 * nu) / d], [2 * (1 - 2 * nu) / d, 4 * (1 - nu) / d]])


class SubstrateKernel:
    """Fourier multipliers of the substrate on a grid of wave numbers |k| (units 1/h, mu_s = 1).

    Attributes (arrays shaped like ``kmag``): ``Kxx``, ``Kxz``, ``Kzz`` (= k S_ij), ``KTT`` (= k S_TT).
    Zero at k = 0 (a half-space has no stiffness against uniform translation; the model pins the
    mean of w and the mean in-plane displacement instead).
    """

    def __init__(self, kmag: np.ndarray, K_over_mu: float = 20.0, depth: float = math.inf):
        self.K_over_mu = float(K_over_mu)
        self.depth = float(depth)
        kmag = np.asarray(kmag, dtype=float)
        # evaluate on the distinct |k| values only (many grid points share them)
        uniq, inv = np.unique(kmag.ravel(), return_inverse=True)
        q = uniq * self.depth if math.isfinite(self.depth) else np.full_like(uniq, np.inf)
        q = np.where(uniq > 0, q, 1.0)  # k = 0: any finite q (the multipliers carry a factor k)
        S, STT = stiffness_nd(q, self.K_over_mu)
        k = uniq
        self.Kxx = (k * S[:, 0, 0])[inv].reshape(kmag.shape)
        self.Kxz = (k * S[:, 0, 1])[inv].reshape(kmag.shape)
        self.Kzz = (k * S[:, 1, 1])[inv].reshape(kmag.shape)
        self.KTT = (k * STT)[inv].reshape(kmag.shape)


def substrate_S(k: float, K_over_mu: float = 20.0, depth: float = math.inf) -> np.ndarray:
    """S(kH) for one wave number (2 x 2), same convention as ``theory.substrate_stiffness``."""
    q = k * depth if math.isfinite(depth) else math.inf
    S, _ = stiffness_nd(np.array([q]), K_over_mu)
    return S[0]
