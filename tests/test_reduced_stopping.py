"""The stepper's monitor hook (wrinkletk.reduced.stepping.relax(monitor=)) that the stopping-rule study
(validation/reduced_stopping.py) rests on: it sees the current field, can stop the run, and a run with
the stop rule off passes through exactly the states of the runs with it on."""

import math

import numpy as np
import pytest

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.reduced.stepping import relax
from wrinkletk.scene import Scene


@pytest.fixture(scope="module")
def model():
    """mu 10 at 1.05 eps_c on a 6 x 6 wavelength box, 8 points per wavelength (no coarse start); the
    relaxations below use the momentum the model uses by default (reduced.accelerate)."""
    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    L = 6 * 2 * math.pi / k_c
    s = Scene.default().with_overrides([
        "material.mu_ratio=10", f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{1.05 * eps_c}]",
        "reduced.points_per_wavelength=8", "reduced.coarse_ppw=0"])
    m = ReducedModel(s)
    m.energy.set_load(1.05 * eps_c, 0.0, 0.0)
    return m


def test_monitor_sees_the_current_field_and_it_is_never_overwritten(model):
    seen = []

    def mon(info, wh, E, res):
        seen.append((info.steps, wh, wh.copy(), E))
        return False

    wh_end, info = relax(model.energy, model.w0h.copy(), accelerate=True, rtol=1e-4, monitor=mon)
    assert info.reason == "steady"
    assert [s[0] for s in seen] == list(range(1, info.steps + 1))
    for n, wh, copy, E in seen[:: max(1, len(seen) // 7)]:
        # the array handed out at step n still holds the step-n field at the end of the run ...
        assert np.array_equal(wh, copy)
        # ... and it is the state whose energy the stepper reported
        assert model.energy.energy_gradient(wh, want_grad=False)[0] == pytest.approx(E, rel=1e-12, abs=1e-18)
    assert np.array_equal(seen[-1][1], wh_end)


def test_monitor_true_stops_the_run_where_max_steps_would(model):
    k = 37
    wh_m, im = relax(model.energy, model.w0h.copy(), accelerate=True, rtol=1e-4, monitor=lambda info, wh, E, res: info.steps >= k)
    wh_k, ik = relax(model.energy, model.w0h.copy(), accelerate=True, rtol=1e-4, max_steps=k)
    assert (im.reason, im.steps) == ("monitor", k)
    assert ik.reason == "max_steps"
    assert np.array_equal(wh_m, wh_k)
    assert im.energy == ik.energy and im.time == ik.time


@pytest.mark.parametrize("rtol", [1e-3, 1e-4, 1e-5])
def test_rule_off_run_passes_through_the_state_of_each_rtol(model, rtol):
    """The study's premise: with rtol 0 the first step where ||G||/||A w|| < r and |dE|/|E| <= r is the
    step where relax(rtol=r) stops, with the same field."""
    wh_r, ir = relax(model.energy, model.w0h.copy(), accelerate=True, rtol=rtol)
    assert ir.reason == "steady"
    hit = {}
    prev = [None]

    def mon(info, wh, E, res):
        dE = math.inf if prev[0] is None else abs(prev[0] - E) / abs(E)
        prev[0] = E
        if not hit and res < rtol and dE <= rtol:
            hit.update(step=info.steps, wh=wh)
            return True
        return False

    _, i0 = relax(model.energy, model.w0h.copy(), accelerate=True, rtol=0.0, max_steps=ir.steps + 50, monitor=mon)
    assert i0.reason == "monitor"
    assert hit["step"] == ir.steps
    assert np.array_equal(hit["wh"], wh_r)
