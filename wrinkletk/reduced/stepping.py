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

Schemes (extension point, ``reduced.scheme``): a :class:`Scheme` subclass registered in
:data:`SCHEMES` by its ``name``; :func:`relax` builds it with the common options and runs it.
``semi_implicit`` is the scheme above (default); ``lbfgs`` (:mod:`.lbfgs`) is preconditioned L-BFGS
with A(k) as the initial inverse Hessian, same stop rule, same fixed points, energy non-increasing.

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


SCHEMES: dict[str, type] = {}


def register(cls):
    """Class decorator: add a :class:`Scheme` subclass to :data:`SCHEMES` under ``cls.name``."""
    SCHEMES[cls.name] = cls
    return cls


class Scheme:
    """A steady-state solver of the reduced energy at fixed load (the contract of ``reduced.scheme``).

    An implementation provides ``name`` (the scene key's value), a docstring with its update and
    sources, and ``run(energy, wh) -> (wh, StepInfo)``: from the masked half-plane coefficients w^,
    minimise ``energy`` (``energy_gradient(wh) -> (E, G)``) and return the final w^ and a
    :class:`StepInfo` (steps, rejected, time, reason, residual, energy, dt).  It must (a) accept only
    steps that do not raise the energy beyond round-off (or say in its docstring why a non-monotone
    path is safe), (b) stop by the common rule: :meth:`stop_before_step` before each step and
    :meth:`after_step` after each accepted one (residual ||G|| / ||A w|| with A from
    :meth:`operator`), so that every scheme's ``rtol`` means the same, and (c) never write into an
    array it has handed to ``monitor``.  ``finish`` names the scheme that finishes a stage on the
    model grid after the coarse-grid relaxation (:meth:`wrinkletk.reduced.model.ReducedModel._relax`);
    empty: the scheme itself.
    """

    name = ""
    finish = ""  # the scheme of the warm-started fine-grid finish (coarse-to-fine start); "" = this one

    def __init__(self, rtol: float = 1e-6, max_steps: int = 20000, dt: float | None = None,
                 dt_max: float | None = None, stab: float = 0.5, grow: float = 1.3, flat_tol: float = 1e-7,
                 t_max: float = math.inf, record_every: int = 0, callback=None, accelerate: bool = False,
                 beta_max: float = 0.95, monitor=None):
        self.rtol, self.max_steps, self.dt, self.dt_max = rtol, max_steps, dt, dt_max
        self.stab, self.grow, self.flat_tol, self.t_max = stab, grow, flat_tol, t_max
        self.record_every, self.callback, self.monitor = record_every, callback, monitor
        self.accelerate, self.beta_max = accelerate, beta_max

    def operator(self, energy):
        """(A, rate): the stabilised stiff operator A(k) = L_stiff + s N0 k^2 (0 off the mask) and the
        growth-rate scale N0 k_c^2 that sets the default dt and dt_max."""
        g = energy.grid
        A = energy.L_stiff + self.stab * energy.N0 * g.K2
        A = np.ascontiguousarray(np.where(g.mask, A, 0.0))
        return A, max(energy.N0 * energy.k_c ** 2, 1e-12)

    @staticmethod
    def flat_stable(energy) -> bool:
        """'flat' is a valid stop only if the flat state is linearly stable at this load (never with a
        permanent imperfection w0: then w -> 0 is not a steady state)."""
        g = energy.grid
        return bool(np.all(energy.L[g.mask] > 0)) and getattr(energy, "w0h", None) is None

    def stop_before_step(self, info, amp: float, flat_stable: bool) -> bool:
        """The 'flat' and 't_max' stops (``amp`` = RMS of w); sets ``info.reason``."""
        if amp < self.flat_tol and flat_stable:
            info.reason = "flat"
            return True
        if info.time >= self.t_max:
            info.reason = "t_max"
            return True
        return False

    def after_step(self, info, wh, E, res, dE, amp) -> bool:
        """Record (``amp`` = RMS of w), call the hooks, and test the steady-state rule after an
        accepted step; sets ``info.reason`` when the run stops."""
        info.residual = res
        if self.record_every and info.steps % self.record_every == 0:
            info.history.append((info.steps, info.time, E, res, amp))
        if self.callback is not None:
            self.callback(info, E, res)
        if self.monitor is not None and self.monitor(info, wh, E, res):
            info.reason = "monitor"
            return True
        if res < self.rtol and abs(dE) <= self.rtol * max(abs(E), 1e-300):
            info.reason = "steady"
            return True
        return False

    def run(self, energy, wh):  # pragma: no cover - the contract
        raise NotImplementedError


def finish_scheme(scheme: str) -> str:
    """The scheme that finishes a stage of ``scheme`` on the model grid (:attr:`Scheme.finish`)."""
    return SCHEMES[scheme].finish or scheme


def relax(energy, wh: np.ndarray, scheme: str = "semi_implicit", **options) -> tuple[np.ndarray, StepInfo]:
    """Relax w^ at the energy's current load to a steady state with the scheme named ``scheme``
    (:data:`SCHEMES`); ``options`` are the common ones of :class:`Scheme` plus the scheme's own.
    Returns (w^, StepInfo)."""
    try:
        cls = SCHEMES[scheme]
    except KeyError:
        raise ValueError(f"unknown reduced scheme {scheme!r}: expected one of {sorted(SCHEMES)}") from None
    return cls(**options).run(energy, wh)


@register
class SemiImplicit(Scheme):
    """The stabilised semi-implicit gradient flow of the module docstring.

    ``accelerate``: heavy-ball momentum on top of the semi-implicit step, w^{n+1} = S(w^n) +
    beta_n (w^n - w^{n-1}), beta_n = min(beta_max, (m - 1)/(m + 2)) with m the steps since the last
    restart; a step that would raise the energy restarts the momentum (m = 0) and is retried
    without it (adaptive restart, O'Donoghue & Candes, Found. Comput. Math. 15 (2015) 715).  Same
    steady states and the same energy monotonicity; the path is no longer the gradient flow.
    """

    name = "semi_implicit"

    def run(self, energy, wh):
        g = energy.grid
        A, rate = self.operator(energy)
        dt = 0.5 / rate if self.dt is None else self.dt
        dt_max = 2000.0 / rate if self.dt_max is None else self.dt_max
        info = StepInfo()
        flat_stable = self.flat_stable(energy)
        wh = g.hermitian(np.where(g.mask, wh, 0.0))
        E, G = energy.energy_gradient(wh)
        prev = wh.copy()
        m = 0
        w2, _, _ = _nb.step_norms(wh, G, A, g.weight)
        while info.steps < self.max_steps:
            if self.stop_before_step(info, math.sqrt(max(w2, 0.0)), flat_stable):
                break
            new, E1, G1, dt, m = self._try_step(energy, A, wh, G, E, prev, dt, m, info)
            dE = E - E1
            prev = wh
            wh, E, G = new, E1, G1
            m += 1
            info.steps += 1
            info.time += dt
            w2, aw2, gg = _nb.step_norms(wh, G, A, g.weight)
            res = math.sqrt(max(gg, 0.0)) / math.sqrt(max(aw2, 1e-300))
            if self.after_step(info, wh, E, res, dE, math.sqrt(max(w2, 0.0))):
                break
            dt = min(dt * self.grow, dt_max)
        else:
            info.reason = "max_steps"
        info.energy, info.dt = E, dt
        return wh, info

    def _try_step(self, energy, A, wh, G, E, prev, dt, m, info):
        """One accepted step: retry without momentum, then with dt halved, until the energy does not
        increase.  Returns (w^, E, G, dt, m) of the new state."""
        g = energy.grid
        tiny = 1e-12
        for _ in range(60):
            beta = min(self.beta_max, (m - 1.0) / (m + 2.0)) if (self.accelerate and m > 0) else 0.0
            new = np.empty_like(wh)
            _nb.step_update(wh, G, A, dt, g.mask, prev, beta, new)
            g.hermitian(new)
            E1, G1 = energy.energy_gradient(new)
            if np.isfinite(E1) and E1 <= E + tiny * abs(E) + 1e-30:
                return new, E1, G1, dt, m
            if beta > 0.0:
                m = 0  # restart the momentum, retry the plain step
            else:
                dt *= 0.5
            info.rejected += 1
        raise SolverError(f"time step collapsed (dt = {dt:.3g}) at eps_p = {energy.eps_p:g}: "
                          "energy could not be decreased")


from . import lbfgs  # noqa: E402,F401  (registers the L-BFGS scheme)
