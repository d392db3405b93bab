"""Adaptive load increments in the film expansion eps_p (paper Sec. 2: monotonic expansion).

Each increment eps -> eps + d solves R(u; eps + d) = 0 by :func:`newton.newton` from a
predictor: the previous solution plus the increment of the homogeneous state,
u_pred = u_n + u_hom(l(eps + d)) - u_hom(l(eps)) (:mod:`.states`; the homogeneous part of
the response is then exact and Newton only corrects the inhomogeneous part), when a film
stretch function ``stretch(eps_p) -> l`` is given, else the secant extrapolation
u_n + (u_n - u_{n-1}) d / d_{n-1}.  Step control (ABAQUS-like): a failed increment (no
convergence in ``max_iter`` or a SolverError) is cut back by ``cut``; an increment that
converges in at most ``easy_iterations`` grows the next one by ``grow``, up to ``d_max``;
the targets in ``eps_targets`` are hit exactly (snapshots).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import SolverError
from .assembly import Assembler
from .linsolve import LinearSolver
from .newton import newton
from .states import homogeneous_displacement


@dataclass
class RampResult:
    snapshots: list = field(default_factory=list)  # (eps_p, u copy, NewtonResult) at each target
    history: list = field(default_factory=list)  # per attempted increment: eps_from, eps_to, ok, iterations


def ramp(
    asm: Assembler,
    fixed_dofs: np.ndarray,
    solver: LinearSolver,
    eps_targets,
    layer: Callable[[float], dict],
    stretch: Callable[[float], float] | None = None,
    u0: np.ndarray | None = None,
    d0: float = 0.01,
    d_min: float = 1e-6,
    d_max: float = 0.05,
    cut: float = 0.5,
    grow: float = 1.5,
    easy_iterations: int = 4,
    newton_options: dict | None = None,
) -> RampResult:
    """Ramp eps_p from 0 through ``eps_targets`` (increasing) with adaptive increments.

    ``layer(eps)`` returns the keyword arguments of :meth:`Assembler.set_layers` at eps
    (e.g. ``lambda e: dict(mu_f=10.0, eps_p=e)``).
    """
    mesh = asm.mesh
    opts = {"rtol": 1e-10, "atol": 1e-12, "max_iter": 12} | (newton_options or {})
    targets = [float(t) for t in eps_targets]
    if any(b <= a for a, b in zip([0.0] + targets, targets)):
        raise ValueError("eps_targets must be positive and increasing")
    u = np.zeros((mesh.n_nodes, 3)) if u0 is None else np.array(u0, dtype=np.float64).reshape(-1, 3)
    u_prev, d_prev = None, None
    eps, d = 0.0, d0
    out = RampResult()
    for target in targets:
        while eps < target:
            to = min(eps + d, target)
            if target - to < 0.25 * d:  # do not leave a sliver before a target
                to = target
            step = to - eps
            if stretch is not None:
                pred = u + homogeneous_displacement(mesh, stretch(to)) - homogeneous_displacement(mesh, stretch(eps))
            elif u_prev is not None:
                pred = u + (u - u_prev) * (step / d_prev)
            else:
                pred = u.copy()
            asm.set_layers(**layer(to))
            try:
                res = newton(asm, pred, fixed_dofs, solver, **opts)
                ok = res.converged
            except SolverError:
                res, ok = None, False
            out.history.append({"eps_from": eps, "eps_to": to, "ok": ok,
                                "iterations": res.iterations if res is not None else -1})
            if not ok:
                d = cut * step
                if d < d_min:
                    raise SolverError(f"load stepping: increment below d_min = {d_min:g} at eps_p = {eps:.6g}")
                continue
            u_prev, d_prev, u, eps = u, step, res.u, to
            if res.iterations <= easy_iterations:
                d = min(grow * step, d_max)
            else:
                d = step
        out.snapshots.append((eps, u.copy(), res))
    return out
