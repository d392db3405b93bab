"""Psi-tc relaxation (wrinkletk.fe.relax) and inexact Newton (Eisenstat-Walker forcing terms).

- forcing_term follows choice 2 of Eisenstat & Walker with its safeguards (formula checks);
- Newton with forcing terms reaches the same solution as with exact solves (AMG solver);
- relax from the unstable flat state past the onset (periodic strip, 1.15 eps_c) ends in a
  stable wrinkled minimum: static residual at the tolerance, no negative eigenvalue of the
  static tangent (LDL^T inertia), energy below the saddle, the same minimum with the direct
  and the p-multigrid (solve_descent) solvers;
- march counts the work of failed attempts (Newton and Krylov iterations) in its history and
  hands those rows to on_attempt.
"""

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver, PMGSolver
from wrinkletk.fe.loading import _factor_negative, ramp
from wrinkletk.fe.newton import EW_ETA_MAX, EW_GAMMA, forcing_term, newton
from wrinkletk.fe.relax import relax
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_stabilize import MU, strip_problem, top_ptp


def test_forcing_term_choice_2_and_safeguards():
    assert forcing_term(1.0, None, None, 1e-12, 1e-10) == EW_ETA_MAX  # eta_0
    eta = forcing_term(1e-2, 1.0, 1e-2, 1e-12, 1e-10)  # quadratic: 0.9 (1e-2)^2
    assert np.isclose(eta, EW_GAMMA * 1e-4)
    # a residual that grows is capped at eta_max
    assert forcing_term(2.0, 1.0, 1e-3, 1e-12, 1e-10) == EW_ETA_MAX
    # no oversolving of the last step: eta >= 0.5 tol / ||R||
    assert np.isclose(forcing_term(1e-6, 1e-3, 1e-3, 1e-8, 1e-12), 0.5 * 1e-8 / 1e-6)
    # never below the solver's own rtol
    assert forcing_term(1e-9, 1.0, 1e-3, 1e-20, 1e-10) == 1e-10
    # the safeguard against sudden tightening: gamma eta_prev^2 > 0.1 keeps eta up
    assert np.isclose(forcing_term(1e-6, 1.0, 0.9, 1e-15, 1e-12, eta_max=0.9), EW_GAMMA * 0.9**2)


def test_inexact_newton_reaches_the_exact_newton_solution():
    th, m, nm, asm, fixed = strip_problem()
    eps = 0.9 * th.eps_c  # below the onset: a unique stable solution
    asm.set_layers(mu_f=MU, eps_p=eps, energy_per="expanded")
    X = asm.X[np.unique(nm, return_index=True)[1]]
    from wrinkletk.fe.bcs import reduce_field

    u0 = reduce_field(nm, homogeneous_displacement(m, theory.homogeneous_state(eps, MU).l))  # predictor
    out = {}
    for forcing in ("ew", None):
        s = AMGSolver(X, rtol=1e-12)
        r = newton(asm, u0, fixed, s, rtol=1e-11, atol=1e-14, max_iter=30, forcing=forcing)
        assert r.converged
        out[forcing] = r
    ew, ex = out["ew"], out[None]
    # both are solutions to their residual: |u_a - u_b|_2 <= (|R_a|_2 + |R_b|_2) / lambda_min(K_ff)
    free = np.ones(asm.n_dof, dtype=bool)
    free[fixed] = False
    norms = []
    for r in (ew, ex):
        asm.assemble(r.u, tangent=True)
        norms.append(np.linalg.norm(asm.R.reshape(-1)[free]))
    lam = np.linalg.eigvalsh(asm.matrix().toarray()[np.ix_(free, free)])[0]
    assert lam > 0  # a stable solution below the onset
    diff = np.linalg.norm((ew.u - ex.u).reshape(-1))
    assert diff <= sum(norms) / lam
    assert diff <= 1e-8 * np.linalg.norm(ex.u)
    etas = [h["eta"] for h in ew.history if h.get("eta") is not None]
    assert etas and etas[0] == EW_ETA_MAX and all(e >= 1e-12 for e in etas)
    assert all(h.get("eta") is None for h in out[None].history)


def unstable_flat_state(factor=1.15):
    """Strip problem at factor x eps_c in the homogeneous (flat, unstable) state + 1e-3 h noise."""
    th, m, nm, asm, fixed = strip_problem()
    eps = factor * th.eps_c
    asm.set_layers(mu_f=MU, eps_p=eps, energy_per="expanded")
    from wrinkletk.fe.bcs import reduce_field

    u = reduce_field(nm, homogeneous_displacement(m, theory.homogeneous_state(eps, MU).l))
    rng = np.random.default_rng(7)
    free_z = np.ones(asm.n_dof, dtype=bool)
    free_z[fixed] = False
    du = np.zeros(asm.n_dof)
    du[2::3] = 1e-3 * rng.standard_normal(asm.n_nodes)
    du[~free_z] = 0.0
    return th, m, nm, asm, fixed, u + du.reshape(-1, 3)


def test_relax_from_the_unstable_flat_state_ends_in_a_stable_wrinkled_minimum():
    th, m, nm, asm, fixed, u0 = unstable_flat_state()
    E_saddle = asm.energy(u0)
    free = np.ones(asm.n_dof, dtype=bool)
    free[fixed] = False
    asm.assemble(u0, tangent=True)
    assert _factor_negative(asm.matrix(), free) >= 1  # the flat state is a saddle
    M = asm.mass_data()
    r = relax(asm, u0, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12)
    assert r.converged and r.residual <= max(1e-12, 1e-9 * r.history[0]["residual"])
    assert r.energy < E_saddle
    assert top_ptp(m, nm, r.u) > 0.5  # wrinkles of amplitude ~ h, not the 1e-3 noise
    assert _factor_negative(asm.matrix(), free) == 0  # asm holds K at r.u: a stable minimum
    # every accepted step lowered the energy
    acc = [h for h in r.history if h["ok"]]
    E = [h["energy"] for h in acc] + [r.energy]
    assert all(b <= a + 64 * np.finfo(float).eps * abs(a) for a, b in zip(E, E[1:]))

    # the p-multigrid solver (solve_descent path, inexact solves) finds the same minimum
    s = PMGSolver(m, nm, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    r2 = relax(asm, u0, fixed, s, M, rtol=1e-9, atol=1e-12)
    assert r2.converged
    assert abs(r2.energy - r.energy) <= 1e-10 * abs(r.energy)
    assert np.abs(r2.u - r.u).max() <= 1e-5 * np.abs(r.u).max()


def test_march_counts_the_work_of_failed_attempts():
    from test_fe_loading import layer, setup

    m, asm, fixed = setup()
    rows = []
    # one increment to eps_p 0.05 from the zero state (no predictor) in at most 2 Newton
    # iterations: fails, is cut, then passes
    out = ramp(asm, fixed, DirectSolver(), [0.05], layer, d0=0.05, d_max=0.05, newton_options={"max_iter": 2},
               on_attempt=rows.append)
    failed = [h for h in out.history if not h["ok"]]
    assert failed, "the first increment should fail with max_iter = 2"
    assert all(h["iterations"] == 2 and h["krylov_iterations"] == 2 for h in failed)
    assert rows == failed  # every failed attempt reached on_attempt (converged increments did not)
    assert out.snapshots[-1][2].converged


class _Killed(Exception):
    pass


def test_a_settle_killed_midway_resumes_from_its_checkpoint_to_the_same_equilibrium():
    """march's on_relax hands out the partly relaxed state every 5 accepted steps; a run killed
    there and restarted from that state at the snapshot load (as FEModel.run --resume does)
    ends in the same equilibrium as the uninterrupted run."""
    from wrinkletk.fe.stabilize import Stabilization

    th, m, nm, asm, fixed = strip_problem()
    targets = [1.15 * th.eps_c]

    def layer(e):
        return dict(mu_f=MU, eps_p=e, energy_per="expanded")

    def stretch(e):
        return theory.homogeneous_state(e, MU).l

    opts = dict(stretch=stretch, d0=0.15 * th.eps_c, d_max=0.15 * th.eps_c)
    full = ramp(asm, fixed, DirectSolver(), targets, layer, stab=Stabilization(asm.mass_data()), **opts)
    _, u_full, r_full = full.snapshots[-1]
    assert r_full.converged

    saved = {}

    def kill(u, t, row):
        assert row["ok"] and row["step"] == 5
        saved.update(u=u.copy(), t=t)
        raise _Killed

    st = Stabilization(asm.mass_data())
    with pytest.raises(_Killed):
        ramp(asm, fixed, DirectSolver(), targets, layer, stab=st, on_relax=kill, **opts)
    assert saved["t"] == targets[0]
    st2 = Stabilization(asm.mass_data(), c=st.c, period=st.period, dissipated=st.dissipated)
    from wrinkletk.fe.bcs import reduce_field
    from wrinkletk.fe.loading import LoadPoint, march

    def load(t):
        return LoadPoint(layer(t), None, reduce_field(nm, homogeneous_displacement(m, stretch(t))))

    res = march(asm, fixed, DirectSolver(), load, targets, t0=targets[0], u0=saved["u"], stab=st2,
                d0=0.15 * th.eps_c, d_max=0.15 * th.eps_c)
    _, u_res, r_res = res.snapshots[-1]
    assert r_res.converged
    assert [h["kind"] for h in res.history] == ["settle", "static"]  # no increment redone
    assert abs(r_res.energy - r_full.energy) <= 1e-10 * abs(r_full.energy)
    assert np.abs(u_res - u_full).max() <= 1e-6 * np.abs(u_full).max()


def test_relax_forcing_ratio_is_taken_against_the_best_earlier_residual():
    """(3) of fe.relax: a step that only recovers from a rise of the (non-monotone) residual is
    not solved tightly.  At 1.3 eps_c the residual rises 0.02 -> 1.2 -> 0.41 -> 2.2 -> 0.16: the
    choice-2 ratio against the previous residual (0.07) would ask for eta = 4.6e-3; against the
    best earlier residual (0.02) the ratio is > 1 and eta = eta_max.  The gentle re-growth of the
    shift (regrow) ends in the same minimum as the plain rule."""
    th, m, nm, asm, fixed, u0 = unstable_flat_state(1.3)
    M = asm.mass_data()
    runs = {}
    for rg in (2.0, None):
        s = PMGSolver(m, nm, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
        runs[rg] = relax(asm, u0, fixed, s, M, rtol=1e-9, atol=1e-12, regrow=rg)
        assert runs[rg].converged
    r = runs[2.0]
    acc = [h for h in r.history if h["ok"]]
    recoveries = 0
    for k in range(1, len(acc)):
        res, best = acc[k]["residual"], min(h["residual"] for h in acc[:k])
        if res >= best:
            assert acc[k]["eta"] == EW_ETA_MAX
            recoveries += res < 0.1 * acc[k - 1]["residual"]  # where the ratio to R_{k-1} would tighten
    assert recoveries >= 1
    assert abs(runs[None].energy - r.energy) <= 1e-10 * abs(r.energy)
    assert np.abs(runs[None].u - r.u).max() <= 1e-5 * np.abs(r.u).max()


def test_a_resumed_settle_counts_the_work_done_before_the_kill(tmp_path):
    """FEModel.run killed right after a settle checkpoint (step 5 of 8), then resumed: the checkpoint's
    history carries the unfinished settle's work (a partial 'settle' row), so the resumed run's totals
    are the relaxation steps and Krylov iterations of both processes; the equilibrium is the same."""
    import json

    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    from test_fe_cli import WARM

    sc = Scene.default().with_overrides(WARM[1::2])
    full = FEModel(sc, progress=lambda m: None).run(tmp_path / "full")

    def die_at_relax_checkpoint(msg):
        if msg.startswith("fe: relaxing at"):
            raise _Killed

    out = tmp_path / "cut"
    with pytest.raises(_Killed):
        FEModel(sc, progress=die_at_relax_checkpoint).run(out)
    with np.load(out / "checkpoint.npz") as z:
        meta = json.loads(str(z["meta"]))
    hist = meta["history"]
    assert meta["stab"]["settle"]["t"] == meta["t"] and meta["stab"]["settle"]["relax"]["s"] >= 0
    partial = [h for h in hist if h.get("partial")]
    assert len(partial) == 1 and partial[0]["kind"] == "settle" and not partial[0]["ok"]
    assert partial[0]["iterations"] >= 5 and partial[0]["krylov_iterations"] >= partial[0]["iterations"]
    res = FEModel(sc, progress=lambda m: None).run(out, resume=True)
    settles = [h for h in res_hist(out) if h["kind"] == "settle"]
    assert [bool(h.get("partial")) for h in settles] == [True, False]
    assert res["relax_steps"] == sum(h["iterations"] for h in settles) > settles[-1]["iterations"]
    # the checkpoint carried the settle's shift and stop test: the resumed settle took the
    # uninterrupted path (same number of steps), not a restarted one
    st = json.loads(str(np.load(out / "checkpoint.npz")["meta"]))["stab"]
    assert st["settle"] is None  # cleared once the settle finished
    assert res["relax_steps"] == full["relax_steps"]
    assert abs(res["snapshots"][-1]["energy"] - full["snapshots"][-1]["energy"]) <= 1e-9 * abs(full["snapshots"][-1]["energy"])


def res_hist(out):
    import csv

    with open(out / "history.csv") as f:
        rows = list(csv.DictReader(f))
    for h in rows:
        h["iterations"] = int(float(h["iterations"])) if h.get("iterations") not in (None, "") else 0
        h["partial"] = h.get("partial") == "True"
    return rows


def test_relax_with_forcing_choice_1_reaches_the_same_minimum():
    """The experimental Eisenstat-Walker choice 1 forcing of fe.relax (inexact p-MG solves) ends in the
    minimum of the default rule; an unknown forcing name is refused."""
    th, m, nm, asm, fixed, u0 = unstable_flat_state(1.15)
    M = asm.mass_data()
    runs = {}
    for fc in ("best", "choice1"):
        s = PMGSolver(m, nm, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
        runs[fc] = relax(asm, u0, fixed, s, M, rtol=1e-9, atol=1e-12, forcing=fc)
        assert runs[fc].converged
    assert any(h["eta"] > 1e-9 for h in runs["choice1"].history)  # inexact solves were used
    assert abs(runs["choice1"].energy - runs["best"].energy) <= 1e-10 * abs(runs["best"].energy)
    assert np.abs(runs["choice1"].u - runs["best"].u).max() <= 1e-5 * np.abs(runs["best"].u).max()
    with pytest.raises(ValueError, match="forcing"):
        relax(asm, u0, fixed, DirectSolver(), M, forcing="choice3")


def test_relax_resumed_from_a_saved_state_takes_the_uninterrupted_path():
    """relax(resume=) from the state and record handed out after accepted step k goes on with the
    shifts, residuals and stop test of the uninterrupted iteration (direct solver: the same
    arithmetic), and ends in the same minimum with the same number of steps.  Without the record
    the shift restarts at s0 (the path of a resume before the record existed), which differs."""
    import json

    th, m, nm, asm, fixed, u0 = unstable_flat_state(1.3)
    M = asm.mass_data()
    saved = []
    full = relax(asm, u0, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12,
                 on_state=lambda u, row: saved.append((u.copy(), json.loads(json.dumps(row["resume"])))))
    assert full.converged
    acc = [h for h in full.history if h["ok"]]
    assert len(acc) >= 8 and len(saved) == len(acc)
    k = 4  # resume after the 5th accepted step, as a settle checkpoint does
    u_k, rec = saved[k]
    cut = full.history.index(acc[k]) + 1  # the steps the resumed run has still to take
    res = relax(asm, u_k, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12, resume=rec)
    assert res.converged and res.steps == full.steps - cut
    rest = full.history[cut:]
    assert [h["ok"] for h in res.history] == [h["ok"] for h in rest]
    assert np.allclose([h["shift"] for h in res.history], [h["shift"] for h in rest], rtol=1e-9, atol=0)
    assert np.allclose([h["residual"] for h in res.history], [h["residual"] for h in rest], rtol=1e-6, atol=1e-14)
    assert abs(res.energy - full.energy) <= 1e-12 * abs(full.energy)
    assert np.abs(res.u - full.u).max() <= 1e-9 * np.abs(full.u).max()
    # the step budget counts the steps before the resume: as uninterrupted with max_steps = full.steps - 2
    short = relax(asm, u0, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12, max_steps=full.steps - 2)
    short_res = relax(asm, u_k, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12, max_steps=full.steps - 2, resume=rec)
    assert not short.converged and not short_res.converged
    assert short_res.steps == short.steps - cut and np.abs(short_res.u - short.u).max() <= 1e-9 * np.abs(short.u).max()
    # the record matters: from the same state with the first shift instead, the path differs
    fresh = relax(asm, u_k, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12, s0=full.history[0]["shift"])
    assert fresh.history[0]["shift"] != res.history[0]["shift"]


def test_relax_refuses_a_resume_record_it_did_not_write():
    th, m, nm, asm, fixed, u0 = unstable_flat_state()
    with pytest.raises(ValueError, match="resume"):
        relax(asm, u0, fixed, DirectSolver(), asm.mass_data(), resume={"s": 1.0})


def test_relax_with_a_looser_krylov_cap_reaches_the_same_minimum():
    """relax(eta_max=0.1): the forcing terms (3) capped at 0.1 instead of Newton's 1e-2 (inexact p-MG
    solves, every truncated CG iterate of an SPD system a descent direction); the iteration ends in
    the minimum of the direct solver, and every accepted step lowers the energy."""
    th, m, nm, asm, fixed, u0 = unstable_flat_state(1.15)
    M = asm.mass_data()
    ref = relax(asm, u0, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12)
    s = PMGSolver(m, nm, rtol=1e-10, maxiter=3000, coarse_direct_below=10**6)
    r = relax(asm, u0, fixed, s, M, rtol=1e-9, atol=1e-12, eta_max=0.1)
    assert r.converged
    etas = [h["eta"] for h in r.history]
    assert max(etas) == 0.1 and all(e <= 0.1 for e in etas)
    assert abs(r.energy - ref.energy) <= 1e-10 * abs(ref.energy)
    assert np.abs(r.u - ref.u).max() <= 1e-5 * np.abs(ref.u).max()
    acc = [h for h in r.history if h["ok"]]
    E = [h["energy"] for h in acc] + [r.energy]
    assert all(b <= a + 64 * np.finfo(float).eps * abs(a) for a, b in zip(E, E[1:]))


def test_a_warm_start_killed_in_its_relaxation_resumes_there(tmp_path):
    """FEModel.run warm-started from a reduced field, killed right after a checkpoint of the warm-start
    relaxation, then resumed without the reduced source (as `wrinkletk fe --resume` does): the checkpoint
    carries the partly relaxed state, the relax state and the warm start's record, so the resumed run
    goes on in the relaxation on its uninterrupted path (same total of relaxation steps, same
    equilibrium), with no increment, and its summary still names the warm start."""
    import json

    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    from test_fe_cli import WARM, fake_reduced

    red = tmp_path / "red"
    fake_reduced(red, WARM[1::2])
    sc = Scene.default().with_overrides(WARM[1::2])
    full = FEModel(sc, progress=lambda m: None, from_reduced=red).run(tmp_path / "full")
    assert full["relax_steps"] > 5  # long enough to be checkpointed midway

    def die_at_warm_checkpoint(msg):
        if msg.startswith("fe: warm-start relaxation at") and "checkpoint written" in msg:
            raise _Killed

    out = tmp_path / "cut"
    with pytest.raises(_Killed):
        FEModel(sc, progress=die_at_warm_checkpoint, from_reduced=red).run(out)
    with np.load(out / "checkpoint.npz") as z:
        meta = json.loads(str(z["meta"]))
    assert meta["warm_relax"]["t"] == meta["t"] == 0.084 and meta["warm_relax"]["relax"]["steps"] >= 5
    assert meta["warm_start"]["eps_p"] == 0.084 and meta["snapshots"] == []
    partial = [h for h in meta["history"] if h.get("partial")]
    assert len(partial) == 1 and partial[0]["kind"] == "warm" and partial[0]["iterations"] >= 5
    res = FEModel(sc, progress=lambda m: None).run(out, resume=True)
    assert res["increments"] == 0 and res["warm_start"] == full["warm_start"]
    assert res["relax_steps"] == full["relax_steps"]
    assert res["krylov_iterations"] == full["krylov_iterations"]
    e_res, e_full = res["snapshots"][-1]["energy"], full["snapshots"][-1]["energy"]
    assert res["snapshots"][-1]["static"] and abs(e_res - e_full) <= 1e-9 * abs(e_full)
    meta = json.loads(str(np.load(out / "checkpoint.npz")["meta"]))
    assert meta["warm_relax"] is None  # cleared once the relaxation finished


def test_a_long_relaxation_is_checkpointed_by_steps_or_by_time():
    """RelaxCheckpoints: due after every 5th accepted step, and after a step that ends more than the
    given seconds after the last checkpoint (the clock restarts at each); fast steps follow the step
    rule alone."""
    from wrinkletk.fe.checkpoint import RelaxCheckpoints

    now = [0.0]
    fast = RelaxCheckpoints(5, 300.0, clock=lambda: now[0])
    got = []
    for _ in range(12):
        now[0] += 0.1
        got.append(fast.due())
    assert [i + 1 for i, d in enumerate(got) if d] == [5, 10]
    now[0] = 0.0
    slow = RelaxCheckpoints(5, 300.0, clock=lambda: now[0])
    got = []
    for dt in (200.0, 200.0, 50.0, 260.0, 10.0, 400.0):  # steps 1-6
        now[0] += dt
        got.append(slow.due())
    # step 2 ends 400 s after the start, step 4 310 s after step 2, step 5 is the 5th, step 6 400 s after it
    assert got == [False, True, False, True, True, True]


def test_a_warm_start_that_is_not_static_within_the_settle_budget_goes_on_flagged(tmp_path):
    """The warm-start relaxation has the snapshot settle's budget (fe.settle_steps): a mapped field that
    is not relaxed within it gives the snapshot flagged static = false and the run ends normally (as
    an unfinished settle does), instead of an error after hours of a large box."""
    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    from test_fe_cli import WARM, fake_reduced

    red = tmp_path / "red"
    fake_reduced(red, WARM[1::2])
    sc = Scene.default().with_overrides(WARM[1::2] + ["fe.settle_steps=2"])
    lines = []
    res = FEModel(sc, progress=lines.append, from_reduced=red).run(tmp_path / "o")
    assert res["relax_steps"] == 2 and res["increments"] == 0
    assert res["snapshots"][-1]["static"] is False
    assert any("flagged static = false" in m for m in lines)
