"""The contract of the reduced model's steady-state schemes (``reduced.scheme``) and their registry.

A scheme relaxes the reduced energy (:mod:`.energy`) at a fixed load to a steady state G = 0 and
stops by the common rule (:meth:`Scheme.after_step`; docs/physics.md, 'Reduced model'); the
implementations are :class:`.stepping.SemiImplicit` and :class:`.lbfgs.LBFGS`, run through
:func:`.stepping.relax`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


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
    :meth:`operator`), so that every scheme's ``rtol`` means the same (it may go on past a 'steady'
    verdict at a point it finds to be a saddle, as :class:`.lbfgs.LBFGS` does, never stop before it), and (c) never write into an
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
        """The options every scheme takes (:func:`.stepping.relax`; ``rtol``, ``max_steps``, ``stab``,
        ``accelerate`` come from the scene's [reduced]).  ``dt``, ``grow``, ``accelerate``, ``beta_max``
        steer the semi-implicit flow's time step and momentum; a scheme without them ignores them."""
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
