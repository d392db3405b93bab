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

Schemes (extension point, ``reduced.scheme``): a :class:`~.scheme.Scheme` subclass registered in
:data:`~.scheme.SCHEMES` by its ``name`` (:mod:`.scheme`: the contract); :func:`relax` builds it with
the common options and runs it.  ``semi_implicit`` is the scheme above (:class:`SemiImplicit`, the
default and the fine-grid finish of both schemes); ``lbfgs`` (:mod:`.lbfgs`) is L-BFGS preconditioned
by a shifted spectral operator, with the same stop rule and fixed points and a non-increasing energy.

Observing a run: ``callback(info, E, res)`` after every accepted step (progress); ``monitor(info, wh,
E, res)`` likewise but with the current field w^ (the stepper never writes into an array it has handed
out), so a caller can measure the pattern along the run (validation/reduced_stopping.py); a true return
value stops the run.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SolverError
from . import _nb
from . import lbfgs  # noqa: F401  (registers the L-BFGS scheme)
from .scheme import SCHEMES, Scheme, StepInfo, register, rms  # noqa: F401  (StepInfo, rms: public here)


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

