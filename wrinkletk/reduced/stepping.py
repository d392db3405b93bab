"""Semi-implicit gradient flow dw/dt = -dE/dw with an adaptive, energy-monitored step.

Scheme (stabilised semi-implicit, linear stiff part implicit in Fourier space; cf. the spectral
wrinkling flows of Huang & Im, PRE 74 (2006) 026214, and docs/physics.md, 'Reduced model')::

    w^{n+1} = [w^n - dt (G^n - A w^n)] / (1 + dt A),     A(k) = L_stiff(k) + s N0 k^2

with G the exact gradient (:mod:`.energy`), L_stiff = k^2 N_n(k) > 0 (bending + substrate + exact
onset correction) and s N0 k^2 a stabiliser for the explicit membrane nonlinearity (scaled by
the prestress N0, which sets the size of the membrane forces of the wrinkled state at any r).  For the
linear part the amplification is (1 + dt(A - L))/(1 + dt A), which has the right sign at every dt
(> 1 exactly where L < 0), and the fixed points of the scheme are exactly the steady states G = 0.

Adaptivity: a step is accepted only if the energy does not increase (beyond round-off); otherwise
dt is halved and the step retried; after an accepted step dt grows by ``grow`` up to ``dt_max``.
So the energy is non-increasing at fixed load by construction.  After every step w^ is re-projected
onto a real field and the mean of w stays pinned (:meth:`Grid.hermitian`: the projection
rfft(irfft(.)) done in place without FFTs; ``mask``).  Per accepted step: one energy/gradient
evaluation (10 FFTs, 12 with the cubic term) and fused Numba loops for the update and the norms.

Stop: steady state when the relative residual ||G|| / ||A w|| < rtol and the relative energy change
of the step < rtol; 'flat' when the RMS of w falls below ``flat_tol`` (h) and every resolved mode is
linearly stable (L > 0) (not with a permanent imperfection); 't_max' when the pseudo-time reaches
``t_max``; 'monitor' when ``monitor`` asks to stop; 'max_steps' otherwise.

What 'steady' means (validation/report/reduced/stopping_rule.md, measured past the stop on the paper
scenes): after the fast growth the pattern enters a plateau where the residual hovers at 1e-5..1e-4
while defects glide and annihilate one event at a time, so an rtol in that band stops at an
arbitrary stage of the annealing.  The default 1e-4 (``reduced.rtol``) converges the pattern label
and the wavelength, not the defect count (Fig. 3c: 391 defects at 1e-4 after 775 steps, 242 at 1e-6
after 11,869, 238 at 18,125); defect counts are reported at rtol 1e-6 (the paper protocol).

Observing a run: ``callback(info, E, res)`` after every accepted step (progress); ``monitor(info, wh,
E, res)`` likewise but with the current field w^ (the stepper never writes into an array it has handed
out), so a caller can measure the pattern along the run (validation/reduced_stopping.py); a true return
value stops the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from . import _nb


@dataclass
class StepInfo:
    steps: int = 0
    rejected: int = 0
    time: float = 0.0
    reason: str = ""
    residual: float = math.nan
    energy: float = math.nan
    dt: float = math.nan
    history: list = field(default_factory=list)  # (step, time, energy, residual, rms)


def rms(grid, wh) -> float:
    return math.sqrt(max(grid.mean_product(wh, wh), 0.0))


def relax(energy, wh: np.ndarray, rtol: float = 1e-6, max_steps: int = 20000, dt: float | None = None,
          dt_max: float | None = None, stab: float = 0.5, grow: float = 1.3, flat_tol: float = 1e-7,
          t_max: float = math.inf, record_every: int = 0, callback=None, accelerate: bool = False,
          beta_max: float = 0.95, monitor=None) -> tuple[np.ndarray, StepInfo]:
    """Relax w^ at the energy's current load to a steady state.  Returns (w^, StepInfo).

    ``accelerate``: heavy-ball momentum on top of the semi-implicit step, w^{n+1} = S(w^n) +
    beta_n (w^n - w^{n-1}), beta_n = min(beta_max, (m - 1)/(m + 2)) with m the steps since the last
    restart; a step that would raise the energy restarts the momentum (m = 0) and is retried
    without it (adaptive restart, O'Donoghue & Candes, Found. Comput. Math. 15 (2015) 715).  Same
    steady states and the same energy monotonicity; the path is no longer the gradient flow.
    """
    g = energy.grid
    A = energy.L_stiff + stab * energy.N0 * g.K2
    A = np.ascontiguousarray(np.where(g.mask, A, 0.0))
    rate = max(energy.N0 * energy.k_c ** 2, 1e-12)
    if dt is None:
        dt = 0.5 / rate
    if dt_max is None:
        dt_max = 2000.0 / rate
    info = StepInfo()
    # 'flat' is a valid stop only if the flat state is linearly stable at this load
    # (never with a permanent imperfection w0: then w -> 0 is not a steady state)
    flat_stable = bool(np.all(energy.L[g.mask] > 0)) and getattr(energy, "w0h", None) is None
    wh = g.hermitian(np.where(g.mask, wh, 0.0))
    E, G = energy.energy_gradient(wh)
    tiny = 1e-12
    prev = wh.copy()
    m = 0
    w2, _, _ = _nb.step_norms(wh, G, A, g.weight)
    while info.steps < max_steps:
        amp = math.sqrt(max(w2, 0.0))
        if amp < flat_tol and flat_stable:
            info.reason = "flat"
            break
        if info.time >= t_max:
            info.reason = "t_max"
            break
        for _ in range(60):
            beta = min(beta_max, (m - 1.0) / (m + 2.0)) if (accelerate and m > 0) else 0.0
            new = np.empty_like(wh)
            _nb.step_update(wh, G, A, dt, g.mask, prev, beta, new)
            g.hermitian(new)
            E1, G1 = energy.energy_gradient(new)
            if np.isfinite(E1) and E1 <= E + tiny * abs(E) + 1e-30:
                break
            if beta > 0.0:
                m = 0  # restart the momentum, retry the plain step
            else:
                dt *= 0.5
            info.rejected += 1
        else:
            raise SolverError(f"time step collapsed (dt = {dt:.3g}) at eps_p = {energy.eps_p:g}: "
                              "energy could not be decreased")
        dE = E - E1
        prev = wh
        wh, E, G = new, E1, G1
        m += 1
        info.steps += 1
        info.time += dt
        w2, aw2, gg = _nb.step_norms(wh, G, A, g.weight)
        res = math.sqrt(max(gg, 0.0)) / math.sqrt(max(aw2, 1e-300))
        info.residual = res
        if record_every and info.steps % record_every == 0:
            info.history.append((info.steps, info.time, E, res, math.sqrt(max(w2, 0.0))))
        if callback is not None:
            callback(info, E, res)
        if monitor is not None and monitor(info, wh, E, res):
            info.reason = "monitor"
            break
        if res < rtol and abs(dE) <= rtol * max(abs(E), 1e-300):
            info.reason = "steady"
            break
        dt = min(dt * grow, dt_max)
    else:
        info.reason = "max_steps"
    info.energy, info.dt = E, dt
    return wh, info
