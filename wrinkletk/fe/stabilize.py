"""Viscous stabilisation as ABAQUS/Standard's "automatic stabilization" (docs/physics.md, 'FE model').

Viscous forces F_v = c M* v, v = (u - u_n)/dt, M* the mass matrix with unit density,
are added to the equilibrium equations of every increment (pseudo time t, step period T):

    R(u_{n+1}) + (c / dt) M* (u_{n+1} - u_n) = 0                                        (1)

i.e. one implicit-Euler step of the gradient flow c M* du/dt = -R(u), the stationarity of
Pi(u) = E(u) + c/(2 dt) (u - u_n)^T M* (u - u_n) (:func:`.newton.newton`, ``stab=``).  Far
from instabilities the velocities are small and (1) is close to equilibrium; past a
bifurcation (negative stiffness along the wrinkling mode) the viscous term keeps the
Jacobian K + (c/dt) M* positive and lets the structure move to the wrinkled state in a
sequence of small, well-posed increments instead of landing on the unstable flat branch.

Damping factor from the dissipated-energy fraction f (ABAQUS default 2e-4): the first
increment of a step is solved without stabilisation (assumed stable); with its
displacement increment du_1 over dt_1 and strain energy W_1, linear extrapolation to the
whole step (velocity du_1/dt_1 held, energy growing as (t/dt_1)^2) gives the dissipated
energy c du_1^T M* du_1 T / dt_1^2 and the strain energy W_1 (T/dt_1)^2; equating the
first to f times the second,

    c = f W_1 T / (du_1^T M* du_1).                                                      (2)

Well-posed increments.  Along an eigenmode w of the static tangent, K w = lambda M* w, the
linearised flow c M* dw/dt = -K w gives c dw/dt = -lambda w, and one implicit-Euler increment of
(1) multiplies w by

    1 / (1 + lambda dt / c),                                                             (3)

singular at dt = c / (-lambda) and of the wrong sign beyond it.  Past the onset of wrinkling
(lambda_min < 0 on the flat branch, falling linearly with the load) an increment with
c/dt < -lambda_min no longer follows the flow: K + (c/dt) M* is indefinite, Pi is not convex
about the predictor, and Newton searches for a distant minimum (measured values of -lambda_min dt / c
on the Fig. 4 box: docs/physics.md, 'Well-posed increments').  The first
Krylov solve of Newton proves K + (c/dt) M* indefinite at no extra cost (a CG direction of
negative curvature), so :func:`.loading.march` (``well_posed``) cuts such an increment after
that one solve (:func:`.newton.newton`, ``reject_indefinite_start``).

Energy check (ABAQUS ALLSD / ALLIE): the dissipated energy of an increment is the work of
the viscous forces, c/dt du^T M* du, summed over increments (ALLSD); the ratio ALLSD/E
(E: strain energy at the end of the increment) is logged and must stay at or below
``max_ratio`` (ABAQUS adaptive default 0.05); an increment that would exceed it is
repeated with c halved (adaptive stabilisation), at most ``max_reductions`` times.

Sources: ABAQUS Analysis User's Guide, "Automatic stabilization of unstable problems"
(Sec. 7.1.1, viscous forces F_v = c M* v; dissipated energy fraction 2e-4; adaptive
stabilization with the accuracy tolerance 0.05 on ALLSD/ALLIE).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Stabilization:
    """State of the stabilisation of one analysis step (c calibrated at its first increment)."""

    M_data: np.ndarray  # scalar block values m_ab of M* = m_ab I3 (Assembler.mass_data())
    fraction: float = 2e-4
    max_ratio: float = 0.05
    max_reductions: int = 6
    c: float | None = None  # damping factor; None until calibrated
    period: float = 1.0  # T, pseudo-time length of the step (same units as dt)
    dissipated: float = 0.0  # ALLSD, accumulated over the analysis
    history: list = field(default_factory=list)
    last_shift: float = 0.0  # c/dt of the last accepted increment: the start of the settle at a target
    settle_state: dict | None = None  # an unfinished settle's relax state (relax(resume=)) and its t; None: none

    def calibrate(self, strain_energy: float, du1: np.ndarray, Mv) -> float:
        """Equation (2); returns c (0 if the first increment did not move: nothing to scale by)."""
        q = float(du1 @ (Mv @ du1))
        self.c = self.fraction * abs(strain_energy) * self.period / q if q > 0 else 0.0
        return self.c

    def shift(self, dt: float) -> float:
        """c / dt, the coefficient of M* in (1)."""
        return 0.0 if not self.c else self.c / dt

    def dissipation(self, du: np.ndarray, dt: float, Mv) -> float:
        """Work of the viscous forces over one increment: c/dt du^T M* du."""
        return self.shift(dt) * float(du @ (Mv @ du))

    def to_dict(self) -> dict:
        return {"fraction": self.fraction, "max_ratio": self.max_ratio, "c": self.c,
                "period": self.period, "dissipated": self.dissipated}
