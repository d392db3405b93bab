"""Adaptive eps_p increments: targets hit, homogeneous state at every snapshot, cut-back works."""

import numpy as np
import pytest

from wrinkletk.errors import SolverError
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver
from wrinkletk.fe.loading import ramp
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_homogeneous import homogeneous_state

MU = 10.0


def setup(n=3):
    rule = el.element_rule("hex8fbar")
    m = fm.box_mesh(float(n), float(n), 4.0, n, n, element="hex8", film_layers=3, grading=1.3, max_aspect=1.0)
    return m, fa.Assembler(m, rule), bcs.roller_dofs(m)


def layer(e):
    return {"mu_f": MU, "K_over_mu": 20.0, "eps_p": e}


def stretch(e):
    return homogeneous_state(e, MU)[0]


def check_snapshots(m, out, targets):
    assert [s[0] for s in out.snapshots] == targets
    for eps, u, res in out.snapshots:
        assert res.converged
        assert np.abs(u - homogeneous_displacement(m, stretch(eps))).max() < 1e-10


def test_ramp_with_secant_predictor_and_direct_solver():
    m, asm, fixed = setup()
    targets = [0.02, 0.05]
    out = ramp(asm, fixed, DirectSolver(), targets, layer, d0=0.01)
    check_snapshots(m, out, targets)
    steps = [h["eps_to"] - h["eps_from"] for h in out.history if h["ok"]]
    assert max(steps) > 0.01  # easy increments grew


def test_ramp_with_homogeneous_predictor_needs_no_correction():
    m, asm, fixed = setup()
    targets = [0.03, 0.06]
    out = ramp(asm, fixed, AMGSolver(m.X, rtol=1e-12), targets, layer, stretch=stretch, d0=0.03)
    check_snapshots(m, out, targets)
    assert all(h["ok"] and h["iterations"] <= 1 for h in out.history)


def test_cut_back_on_failure():
    m, asm, fixed = setup()
    out = ramp(asm, fixed, DirectSolver(), [0.06], layer, d0=0.06, newton_options={"max_iter": 2})
    check_snapshots(m, out, [0.06])
    assert not out.history[0]["ok"] and out.history[-1]["ok"]
    with pytest.raises(SolverError, match="d_min"):
        ramp(asm, fixed, DirectSolver(), [0.06], layer, d0=0.06, d_min=0.02, newton_options={"max_iter": 1})


def test_increments_below_free_below_are_not_capped():
    """march's free_below: below it easy increments grow past d_max (fewer increments, the same
    snapshots); beyond it no increment exceeds d_max, and the crossing one ends at free_below."""
    m, asm, fixed = setup()
    targets = [0.05, 0.06]
    capped = ramp(asm, fixed, DirectSolver(), targets, layer, d0=0.004, d_max=0.004)
    free = ramp(asm, fixed, DirectSolver(), targets, layer, d0=0.004, d_max=0.004, free_below=0.045)
    check_snapshots(m, capped, targets)
    check_snapshots(m, free, targets)
    ok = [h for h in free.history if h["ok"] and h.get("kind") == "increment"]
    n_capped = len([h for h in capped.history if h["ok"] and h.get("kind") == "increment"])
    assert len(ok) < n_capped
    below = [h for h in ok if h["t_to"] <= 0.045 + 1e-15]
    assert max(h["t_to"] - h["t_from"] for h in below) > 0.004  # grew past the cap
    assert any(abs(h["t_to"] - 0.045) < 1e-15 for h in ok)  # the crossing increment stops at free_below
    assert all(h["t_to"] - h["t_from"] <= 0.004 + 1e-15 for h in ok if h["t_from"] >= 0.045 - 1e-15)


class _Killed(Exception):
    pass


def test_a_run_killed_after_a_failed_attempt_resumes_with_the_cut_increment(tmp_path):
    """FEModel.run past the onset with one large increment (to 1.44 eps_c of mu 10 in one step from
    just below the onset): it fails in 15 Newton iterations and is cut back.  A run killed right after that
    failure resumes from the checkpoint written then: it does not repeat the failed attempt (one
    failed row in the history, with its work counted once), starts with the cut-back increment and
    ends in the uninterrupted run's equilibrium."""
    import csv

    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    from test_fe_cli import WARM

    # fe.well_posed off: the attempt runs to Newton's limit (with it, it stops after one solve: next test)
    sc = Scene.default().with_overrides(WARM[1::2] + ["loading.eps_p=[0.11]", "fe.max_increment=1.0",
                                                      "fe.well_posed=false"])
    full = FEModel(sc, progress=lambda m: None).run(tmp_path / "full")

    def rows(out):
        with open(out / "history.csv") as f:
            return [h for h in csv.DictReader(f) if h["kind"] == "increment"]

    ref = rows(tmp_path / "full")
    assert [h["ok"] for h in ref][:3] == ["True", "False", "True"]  # the scene has the failure it tests

    def die_after_the_failure(msg):
        if "failed" in msg and "checkpoint written" in msg:
            raise _Killed

    out = tmp_path / "cut"
    with pytest.raises(_Killed):
        FEModel(sc, progress=die_after_the_failure).run(out)
    res = FEModel(sc, progress=lambda m: None).run(out, resume=True)
    got = rows(out)
    assert [h["ok"] for h in got] == [h["ok"] for h in ref]  # the failed attempt once, not repeated
    assert [float(h["t_to"]) for h in got] == pytest.approx([float(h["t_to"]) for h in ref], rel=1e-12)
    assert res["failed_attempts"] == full["failed_attempts"] == 1
    assert res["newton_iterations"] == full["newton_iterations"]
    e_full, e_res = full["snapshots"][-1]["energy"], res["snapshots"][-1]["energy"]
    assert abs(e_res - e_full) <= 1e-9 * abs(e_full)


def test_a_checkpoint_is_compared_on_the_sections_the_fe_model_reads(tmp_path):
    """load_checkpoint accepts a scene that differs from the checkpoint's in a reduced-model key only
    (the FE model does not read it, wrinkletk.scene.MODEL_SECTIONS) and refuses one that differs in an
    FE key, naming it."""
    from wrinkletk.errors import InputError
    from wrinkletk.fe.checkpoint import load_checkpoint, save_checkpoint
    from wrinkletk.scene import Scene

    sc = Scene.default()
    other = "semi_implicit" if sc.reduced.scheme != "semi_implicit" else "lbfgs"
    u = np.zeros((4, 3))
    save_checkpoint(tmp_path, sc.with_overrides([f"reduced.scheme={other}"]).to_dict(), 0, 0.01, u, None, 0.005,
                    [], [], 1.0)
    meta = load_checkpoint(tmp_path, sc, 4)
    assert meta["t"] == 0.01 and meta["d_next"] == 0.005
    with pytest.raises(InputError, match="fe.rtol"):
        load_checkpoint(tmp_path, sc.with_overrides([f"fe.rtol={sc.fe.rtol * 10}"]), 4)


def test_an_ill_posed_increment_is_cut_after_one_solve(tmp_path):
    """fe.well_posed: the scene above (one increment from below the onset to 1.44 eps_c, mu 10) is
    ill posed at its predictor, K + (c/dt) M* indefinite (the direct solver's LDL^T inertia proves
    it).  With the rule every such attempt stops after that one solve (not after 15 Newton
    iterations), is cut back, and the run ends in the same equilibrium.  (On this cell the rule
    costs Newton iterations: the increments that follow the flow are smaller, fe_at_scale.md
    section 15; the test asserts the rule, not a saving.)"""
    import csv

    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    from test_fe_cli import WARM

    base = WARM[1::2] + ["loading.eps_p=[0.11]", "fe.max_increment=1.0"]
    runs = {}
    for flag in ("false", "true"):
        sc = Scene.default().with_overrides(base + [f"fe.well_posed={flag}"])
        runs[flag] = FEModel(sc, progress=lambda m: None).run(tmp_path / flag)
    rows = {}
    for flag in runs:
        with open(tmp_path / flag / "history.csv") as f:
            rows[flag] = [h for h in csv.DictReader(f) if h["kind"] == "increment"]
    failed_off = [h for h in rows["false"] if h["ok"] == "False"]
    failed_on = [h for h in rows["true"] if h["ok"] == "False"]
    assert len(failed_off) == 1 and int(failed_off[0]["iterations"]) == 15  # the rule off: Newton's limit
    assert failed_on and all(h["ill_posed"] == "True" and int(h["iterations"]) == 1 for h in failed_on)
    assert float(failed_on[0]["t_to"]) == float(failed_off[0]["t_to"])  # the same first attempt
    off, on = runs["false"], runs["true"]
    e_off, e_on = off["snapshots"][-1]["energy"], on["snapshots"][-1]["energy"]
    assert abs(e_on - e_off) <= 1e-6 * abs(e_off)
    assert on["snapshots"][-1]["pattern"] == off["snapshots"][-1]["pattern"]
