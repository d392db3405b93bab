"""Preconditioned L-BFGS on the reduced energy, a shifted spectral operator P(k) as preconditioner.

Minimises E[w] over the masked Fourier coefficients (docs/physics.md, 'Reduced model') with the
limited-memory BFGS method (Nocedal, Math. Comp. 35 (1980) 773; Liu & Nocedal, Math. Program. 45
(1989) 503; Nocedal & Wright, Numerical Optimization, 2nd ed. 2006, Alg. 7.4 and 7.5)::

    w^{n+1} = w^n + alpha_n d^n,     d^n = -H^n G^n,

with H^n the two-loop product of the last ``memory`` pairs (s = w^{n+1} - w^n, y = G^{n+1} - G^n)
on the initial inverse Hessian H0 = gamma_n / P(k), gamma_n = s.y / y.(y / P) of the newest pair,
and the diagonal Fourier preconditioner

    P(k) = L_stiff(k) - theta N_min k^2,      N_min = min_k L_stiff(k) / k^2 (= N_n(k_c) on the grid),

the stiff operator of the semi-implicit scheme (:mod:`.stepping`) shifted down towards the neutral
prestress (0 <= theta < 1 keeps P > 0).  It is the linear operator about the flat state with the
prestress replaced by theta times the neutral one: at high k it is the bending + substrate stiffness
the Hessian of the wrinkled state has there (so the stiff harmonics settle in a step, where a
uniform gamma / A over-relaxes them), and near k_c it is (1 - theta) N_n k_c^2, small as the
Hessian's soft amplitude/phase modes, which the pairs resolve (growth and defect motion); theta =
0.8 by default (the choice: validation/report/reduced/schemes.md).  Without pairs d = -G / P.

Inner product: the one in which G is the gradient, <a, b> = sum weight Re(conj(a) b) over the
masked half-plane (:meth:`Grid.mean_product`); the iteration runs on packed vectors
z = sqrt(weight) w^[mask] (real and imaginary parts), where it is the plain dot product (serial
Numba loops: deterministic, no BLAS threads).

Line search: backtracking from alpha = 1 with the Armijo condition E(w + alpha d) <= E(w) +
c1 alpha <G, d> (plus the stepper's round-off allowance 1e-12 |E|), quadratic interpolation of
the energy along d clamped to [0.1, 0.5] of the previous alpha; after two failed trials the
memory is dropped and the search restarts along -G / P.  So every accepted step lowers the
energy (non-increasing beyond round-off, as the semi-implicit scheme).  A pair is stored only if
s.y > 0 (curvature condition; skipped in the negative-curvature growth from the flat state), which
keeps H positive definite.  The fixed points are the steady states G = 0 (d = 0 exactly there).
Per accepted step one energy/gradient evaluation (10 FFTs, 12 with the cubic term), as the
semi-implicit scheme, plus 4 ``memory`` passes over the packed vectors.

Fine finish of the coarse-to-fine start (``finish``): the semi-implicit scheme.  On the prolonged
field only the stiff modes of the fine grid are out of equilibrium; the flow's first steps (small
dt) settle them without moving the soft modes, while an L-BFGS restart (no pairs, full step along
-G / P) kicks the soft modes and restarts the annealing on the 4x dearer grid
(validation/report/reduced/schemes.md).

Stop rules and hooks: those of :class:`.scheme.Scheme` (the same residual ||G|| / ||A w||), plus a
second-order check when the rule says 'steady' (:meth:`LBFGS._escape`): the lowest Ritz value of
the preconditioned Hessian D H D (D = P^-1/2) after ``saddle_iterations`` (12) Lanczos steps from a
fixed random start, H v by a forward difference of the exact gradient; below -``saddle_tol``
(5e-3) the point is a saddle, a step along the Ritz direction that lowers the energy is taken and
L-BFGS resumes without pairs (at most ``max_escapes`` times per run).  Why: a quasi-Newton method
converges the stable modes of a saddle in a few steps, before its unstable mode has grown (the
stripe state after a sequential release at zero stretch); the gradient flow's slow start gives the
instability that time.  The scale: the stripe saddles measured -0.014 to -0.11, wrinkled minima
and the annealing plateau +4e-3 to -6e-4 (validation/report/reduced/schemes.md).  Cost: 12 gradient
evaluations per stop.  ``info.time`` counts accepted steps x dt_max (the semi-implicit pseudo-time
per step at its cap; L-BFGS has no physical time).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numba import njit

from ..errors import SolverError
from .scheme import Scheme, StepInfo, register


@njit(cache=True, fastmath=True)
def dot(a, b):
    """Serial dot product of two float64 vectors (deterministic order; no BLAS threads)."""
    s = 0.0
    for i in range(a.size):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def axpy(x, y, a):
    """y += a x in place."""
    for i in range(y.size):
        y[i] += a * x[i]


@njit(cache=True, fastmath=True)
def scaled_dot(a, b, c):
    """sum a_i b_i c_i."""
    s = 0.0
    for i in range(a.size):
        s += a[i] * b[i] * c[i]
    return s


@njit(cache=True)
def pack_modes(fh, idx, sw, out):
    """out[2m], out[2m + 1] = sw[m] (Re, Im) fh.flat[idx[m]]: the packed vector of the masked modes."""
    f = fh.ravel()
    for m in range(idx.size):
        v = f[idx[m]]
        out[2 * m] = v.real * sw[m]
        out[2 * m + 1] = v.imag * sw[m]


@njit(cache=True)
def unpack_modes(z, idx, inv_sw, out):
    """out.flat[idx[m]] = (z[2m] + i z[2m + 1]) inv_sw[m], zero elsewhere (the inverse of pack_modes)."""
    o = out.ravel()
    o[:] = 0.0
    for m in range(idx.size):
        o[idx[m]] = complex(z[2 * m] * inv_sw[m], z[2 * m + 1] * inv_sw[m])


class _Packed:
    """Packing w^ (masked half-plane, complex) <-> z = sqrt(weight) w^[mask] viewed as float64
    (Numba loops over the flat indices of the mask: no boolean-index temporaries)."""

    def __init__(self, grid, A):
        self.grid = grid
        self.mask = grid.mask
        self.idx = np.flatnonzero(self.mask)
        self.sw = np.sqrt(grid.weight[self.mask])
        self.inv_sw = 1.0 / self.sw
        a = A[self.mask]
        self.inv_A = np.repeat(1.0 / a, 2)  # real and imaginary part of each mode

    def pack(self, fh: np.ndarray) -> np.ndarray:
        out = np.empty(2 * self.idx.size)
        pack_modes(np.ascontiguousarray(fh), self.idx, self.sw, out)
        return out

    def unpack(self, z: np.ndarray) -> np.ndarray:
        out = np.empty(self.grid.K.shape, complex)
        unpack_modes(z, self.idx, self.inv_sw, out)
        return self.grid.hermitian(out)


def two_loop(gz, pairs, inv_A, gamma):
    """H gz by the L-BFGS two-loop recursion (Nocedal & Wright, Alg. 7.4), H0 = gamma diag(inv_A)."""
    q = gz.copy()
    alphas = []
    for s, y, rho in reversed(pairs):
        a = rho * dot(s, q)
        axpy(y, q, -a)
        alphas.append(a)
    r = q * inv_A
    r *= gamma
    for (s, y, rho), a in zip(pairs, reversed(alphas)):
        b = rho * dot(y, r)
        axpy(s, r, a - b)
    return r


def lowest_curvature(energy, pk, z, gz, iterations=12, seed=0):
    """(theta, d): the lowest Ritz value of the preconditioned Hessian S = D H D (D = P^-1/2, packed
    variables) after ``iterations`` Lanczos steps with full reorthogonalisation (Golub & Van Loan,
    Matrix Computations, 4th ed. 2013, Sec. 10.1), and its direction d = D y in the packed variables.
    H v by a forward difference of the exact gradient, (G(z + h v) - G(z)) / h, one gradient
    evaluation per step; a fixed seed for the start vector keeps runs deterministic."""
    from scipy.linalg import eigh_tridiagonal

    D = np.sqrt(pk.inv_A)
    v = np.random.default_rng(seed).standard_normal(z.size)
    v /= math.sqrt(dot(v, v))
    h = 1e-6 * max(math.sqrt(dot(z, z)), 1e-12)
    V, alphas, betas = [], [], []
    for _ in range(iterations):
        V.append(v)
        u = D * v
        step = h / math.sqrt(dot(u, u))
        g1 = pk.pack(energy.energy_gradient(pk.unpack(z + step * u))[1])
        w = D * ((g1 - gz) / step)
        alphas.append(dot(w, v))
        for q in V:  # full reorthogonalisation (twice is enough)
            axpy(q, w, -dot(w, q))
        for q in V:
            axpy(q, w, -dot(w, q))
        b = math.sqrt(dot(w, w))
        if b < 1e-14 or len(V) == iterations:
            break
        betas.append(b)
        v = w / b
    vals, vecs = eigh_tridiagonal(np.array(alphas), np.array(betas[:len(alphas) - 1]))
    y = np.zeros(z.size)
    for c, q in zip(vecs[:, 0], V):
        axpy(q, y, c)
    return float(vals[0]), D * y


@register
class LBFGS(Scheme):
    """Preconditioned L-BFGS with Armijo backtracking (module docstring)."""

    name = "lbfgs"
    finish = "semi_implicit"

    def __init__(self, memory: int = 8, c1: float = 1e-4, scale: bool = True, theta: float = 0.8,
                 saddle_tol: float = 5e-3, saddle_iterations: int = 12, max_escapes: int = 50, **common):
        super().__init__(**common)
        self.saddle_tol, self.saddle_iterations = float(saddle_tol), int(saddle_iterations)
        self.max_escapes = int(max_escapes)
        self.theta = float(theta)
        self.memory = int(memory)
        self.c1 = float(c1)
        self.scale = bool(scale)

    def run(self, energy, wh):
        g = energy.grid
        A, rate = self.operator(energy)
        pk = _Packed(g, self.preconditioner(energy, A))
        A2 = np.repeat(A[g.mask] ** 2, 2)
        info = StepInfo()
        flat_stable = self.flat_stable(energy)
        wh = g.hermitian(np.where(g.mask, wh, 0.0))
        E, G = energy.energy_gradient(wh)
        z, gz = pk.pack(wh), pk.pack(G)
        pairs = deque(maxlen=self.memory)
        gamma = 1.0
        dt_max = self.dt_max if self.dt_max is not None else 2000.0 / rate
        escapes = 0
        while info.steps < self.max_steps:
            if self.stop_before_step(info, math.sqrt(dot(z, z)), flat_stable):
                break
            new, E1, G1, z1, gz1 = self._line_search(energy, pk, z, gz, E, pairs, gamma, info)
            s = z1 - z
            y = gz1 - gz
            sy = dot(s, y)
            if sy > 1e-12 * math.sqrt(dot(s, s) * dot(y, y)):
                pairs.append((s, y, 1.0 / sy))
                if self.scale:
                    gamma = sy / scaled_dot(y, y, pk.inv_A)
            dE = E - E1
            wh, E, G, z, gz = new, E1, G1, z1, gz1
            info.steps += 1
            info.time += dt_max
            res = math.sqrt(dot(gz, gz)) / math.sqrt(max(scaled_dot(z, z, A2), 1e-300))
            if self.after_step(info, wh, E, res, dE, math.sqrt(dot(z, z))):
                esc = self._escape(energy, pk, z, gz, E) if (info.reason == "steady"
                                                              and escapes < self.max_escapes) else None
                if esc is None:
                    break
                wh, E, G, z, gz = esc
                pairs.clear()
                escapes += 1
                info.steps += 1
                info.time += dt_max
                info.reason = ""
        else:
            info.reason = "max_steps"
        info.energy, info.dt = E, dt_max
        return wh, info

    def _escape(self, energy, pk, z, gz, E):
        """At a first-order steady state: if the lowest Ritz value of the preconditioned Hessian
        (:func:`lowest_curvature`) is below -saddle_tol, a step along its direction (descent sign
        first, 1 % of |z| = RMS w but at least 1e-4 h, halved up to 4 times, the other sign next) that lowers the energy;
        (w^, E, G, z, gz) of the new point, or None (a minimum to this test, or no lower point)."""
        if self.saddle_tol <= 0.0:
            return None
        th, d = lowest_curvature(energy, pk, z, gz, self.saddle_iterations)
        if not th < -self.saddle_tol:
            return None
        nd = math.sqrt(dot(d, d))
        a0 = 0.01 * max(math.sqrt(dot(z, z)), 1e-2) / max(nd, 1e-300)  # 1 % of RMS w (h), at least 1e-4 h
        sign = -1.0 if dot(gz, d) > 0.0 else 1.0
        for sg in (sign, -sign):
            a = a0
            for _ in range(5):
                new = pk.unpack(z + (sg * a) * d)
                E1, G1 = energy.energy_gradient(new)
                if np.isfinite(E1) and E1 < E - 1e-12 * abs(E):
                    return new, E1, G1, pk.pack(new), pk.pack(G1)
                a *= 0.5
        return None

    def preconditioner(self, energy, A):
        """P(k) = L_stiff(k) - theta N_min k^2 on the mask (module docstring); theta = 0: the flow's A."""
        if self.theta == 0.0:
            return A
        g = energy.grid
        Ls = energy.L_stiff
        n_min = float(np.min(Ls[g.mask] / g.K2[g.mask]))
        return np.where(g.mask, Ls - self.theta * n_min * g.K2, 0.0)

    def _line_search(self, energy, pk, z, gz, E, pairs, gamma, info):
        """Backtracking Armijo search along the L-BFGS direction; drops the memory (in place) and
        searches along -G / A after two failed trials.  Returns (w^, E, G, z, gz) of the new point."""
        d = -two_loop(gz, pairs, pk.inv_A, gamma) if pairs else -(gz * pk.inv_A)
        gd = dot(gz, d)
        if not gd < 0.0:  # not a descent direction (round-off at convergence): precondition only
            pairs.clear()
            d = -(gz * pk.inv_A)
            gd = dot(gz, d)
        alpha, fails = 1.0, 0
        for _ in range(60):
            z1 = z + alpha * d
            new = pk.unpack(z1)
            E1, G1 = energy.energy_gradient(new)
            if np.isfinite(E1) and E1 <= E + self.c1 * alpha * gd + 1e-12 * abs(E) + 1e-30:
                return new, E1, G1, pk.pack(new), pk.pack(G1)
            info.rejected += 1
            fails += 1
            if fails == 2 and pairs:
                pairs.clear()
                d = -(gz * pk.inv_A)
                gd = dot(gz, d)
                alpha = 1.0
                continue
            curv = (E1 - E - gd * alpha) if np.isfinite(E1) else math.inf
            a_q = -gd * alpha * alpha / (2.0 * curv) if curv > 0 else 0.1 * alpha
            alpha = min(max(a_q, 0.1 * alpha), 0.5 * alpha)
        raise SolverError(f"L-BFGS line search failed (alpha = {alpha:.3g}) at eps_p = {energy.eps_p:g}: "
                          "energy could not be decreased")
