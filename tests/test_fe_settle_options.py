"""The snapshot settle's options as data: ``settle_steps`` caps the Psi-tc steps (scene key
``fe.settle_steps``) and ``on_settle_step`` hands out every step's row (the callback that
validation/bench_fe_fig4.py --log-solves prints), without changing the result."""

import numpy as np

from wrinkletk import theory
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.loading import ramp
from wrinkletk.fe.stabilize import Stabilization
from wrinkletk.scene import Scene

from test_fe_stabilize import MU, strip_problem


def _settle_on_strip(**options):
    th, m, nm, asm, fixed = strip_problem()

    def layer(e):
        return dict(mu_f=MU, eps_p=e, energy_per="expanded")

    def stretch(e):
        return theory.homogeneous_state(e, MU).l

    out = ramp(asm, fixed, DirectSolver(), [1.15 * th.eps_c], layer, stretch=stretch, d0=0.15 * th.eps_c,
               d_max=0.15 * th.eps_c, stab=Stabilization(asm.mass_data()), **options)
    return out


def test_on_settle_step_sees_every_step_and_changes_nothing():
    rows = []
    seen = _settle_on_strip(on_settle_step=rows.append)
    plain = _settle_on_strip()
    settle = [h for h in seen.history if h["kind"] == "settle"]
    assert len(settle) == 1 and settle[0]["ok"]
    assert len(rows) == settle[0]["iterations"] > 0  # one row per pseudo-time step (accepted or not)
    assert sum(r["krylov_iterations"] for r in rows) == settle[0]["krylov_iterations"]
    assert all({"shift", "residual", "ok"} <= set(r) for r in rows)
    assert np.array_equal(seen.snapshots[-1][1], plain.snapshots[-1][1])


def test_settle_steps_caps_the_relaxation():
    out = _settle_on_strip(settle_steps=2)
    settle = [h for h in out.history if h["kind"] == "settle"]
    assert len(settle) == 1 and settle[0]["iterations"] <= 2
    assert not out.history[-1].get("static", True)  # 2 steps do not reach the equilibrium: flagged


def test_scene_key_settle_steps():
    sc = Scene.default()
    assert sc.fe.settle_steps == 100
    assert Scene.default().with_overrides(["fe.settle_steps=7"]).fe.settle_steps == 7


def test_the_settle_relaxer_is_injectable():
    """march's ``relaxer`` replaces fe.relax.relax at the settle (the hook of validation/fe_settle_rules.py)."""
    from wrinkletk.fe.relax import relax

    calls = []

    def counting(*args, **kw):
        calls.append(kw.get("max_steps"))
        return relax(*args, **kw)

    out = _settle_on_strip(relaxer=counting, settle_steps=3)
    assert calls == [3]
    assert [h["kind"] for h in out.history].count("settle") == 1
