"""The steady-state schemes of the reduced model (wrinkletk.reduced.stepping.SCHEMES, reduced.scheme):
the L-BFGS scheme reaches the same steady state as the semi-implicit flow on small boxes, its energy
never rises, it stops by the same rule, and the scene key names the registry's schemes."""

import math

import numpy as np
import pytest

from wrinkletk.reduced import onset as onset_link
from wrinkletk.reduced.lbfgs import two_loop
from wrinkletk.reduced.model import ReducedModel
from wrinkletk.reduced.stepping import SCHEMES, Scheme, finish_scheme, relax
from wrinkletk.results import describe
from wrinkletk.scene import SCHEMA, Scene, SceneError


def small_model(n_lambda, factor, mu=10.0, extra=()):
    eps_c, k_c, _ = onset_link.onset(mu, 20.0, math.inf, "expanded")
    L = n_lambda * 2 * math.pi / k_c
    s = Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{factor * eps_c}]",
        "reduced.points_per_wavelength=8", "reduced.coarse_ppw=0", *extra])
    m = ReducedModel(s)
    m.energy.set_load(factor * eps_c, 0.0, 0.0)
    return m


@pytest.fixture(scope="module")
def hex_model():
    """mu 10 at 1.05 eps_c on an 8 x 8 wavelength box: relaxes to a defect-free hexagon lattice."""
    return small_model(8, 1.05)


def test_registry_and_scene_key_agree():
    key = SCHEMA["reduced"][1]["scheme"]
    assert set(key.choices) == set(SCHEMES)
    assert key.default == "lbfgs"
    assert all(issubclass(c, Scheme) and c.name == n for n, c in SCHEMES.items())
    assert Scene.default().with_overrides(["reduced.scheme=lbfgs"]).reduced.scheme == "lbfgs"
    # the fine finish of the coarse-to-fine start: the semi-implicit flow for both
    assert finish_scheme("lbfgs") == finish_scheme("semi_implicit") == "semi_implicit"


def test_bad_scheme_name_is_refused():
    with pytest.raises(SceneError) as exc:
        Scene.default().with_overrides(["reduced.scheme=lbfsg"])
    assert "reduced.scheme" in str(exc.value) and "lbfgs" in str(exc.value)
    with pytest.raises(ValueError, match="semi_implicit"):
        relax(None, None, scheme="newton")


def test_lbfgs_reaches_the_semi_implicit_steady_state(hex_model):
    m = hex_model
    g = m.grid
    wa, ia = relax(m.energy, m.w0h.copy(), scheme="semi_implicit", accelerate=True, rtol=1e-7)
    wb, ib = relax(m.energy, m.w0h.copy(), scheme="lbfgs", rtol=1e-7)
    assert ia.reason == ib.reason == "steady"
    assert ib.residual < 1e-7
    da, db = describe(g.inverse(wa), g.x, g.y, True), describe(g.inverse(wb), g.x, g.y, True)
    assert da["pattern"] == db["pattern"] == "hexagons"
    assert da["defects"] == db["defects"] == 0
    assert db["wavelength"] == pytest.approx(da["wavelength"], rel=1e-3)
    assert ib.energy == pytest.approx(ia.energy, rel=1e-6)
    # the same state up to a translation: the same amplitude and spectrum magnitude
    assert np.abs(wb).max() == pytest.approx(np.abs(wa).max(), rel=1e-3)


def test_lbfgs_energy_never_increases_and_the_gradient_vanishes(hex_model):
    m = hex_model
    energies = []
    wh, info = relax(m.energy, m.w0h.copy(), scheme="lbfgs", rtol=1e-8,
                     monitor=lambda info, wh, E, res: energies.append(E) and False)
    assert info.reason == "steady"
    assert len(energies) == info.steps
    dE = np.diff(energies)
    assert np.all(dE <= 1e-12 * np.abs(energies[1:]) + 1e-30)
    E, G = m.energy.energy_gradient(wh)
    assert E == pytest.approx(info.energy, rel=1e-14)
    assert math.sqrt(m.grid.mean_product(G, G)) < 1e-6 * math.sqrt(m.grid.mean_product(wh, wh))


def test_lbfgs_below_onset_is_flat_and_stripes_stay_stripes():
    """Below onset the noise decays to the 'flat' stop; at mu 1000 (no cubic preference for
    hexagons at this amplitude) both schemes agree on the label."""
    m = small_model(4, 0.9)
    wh, info = relax(m.energy, m.w0h.copy(), scheme="lbfgs", rtol=1e-6)
    assert info.reason == "flat"
    m = small_model(6, 1.1, mu=1000.0)
    g = m.grid
    labels = []
    for name, kw in (("semi_implicit", {"accelerate": True}), ("lbfgs", {})):
        w, i = relax(m.energy, m.w0h.copy(), scheme=name, rtol=1e-6, **kw)
        assert i.reason == "steady"
        labels.append(describe(g.inverse(w), g.x, g.y, True)["pattern"])
    assert labels[0] == labels[1]


def test_two_loop_without_pairs_is_the_preconditioner_and_is_symmetric_positive():
    rng = np.random.default_rng(3)
    n = 40
    inv_A = rng.uniform(0.5, 2.0, n)
    pairs = []
    for _ in range(3):
        s = rng.standard_normal(n)
        y = s / inv_A + 0.1 * rng.standard_normal(n)  # s.y > 0
        pairs.append((s, y, 1.0 / float(s @ y)))
    g = rng.standard_normal(n)
    assert np.allclose(two_loop(g, [], inv_A, 2.0), 2.0 * inv_A * g)
    H = np.column_stack([two_loop(e, pairs, inv_A, 1.0) for e in np.eye(n)])
    assert np.allclose(H, H.T)
    assert np.all(np.linalg.eigvalsh(0.5 * (H + H.T)) > 0)
    s, y, _ = pairs[-1]
    assert np.allclose(two_loop(y, pairs, inv_A, 1.0), s)  # secant condition H y = s


def test_model_runs_with_the_lbfgs_scheme():
    eps_c, k_c, _ = onset_link.onset(10.0, 20.0, math.inf, "expanded")
    L = 8 * 2 * math.pi / k_c
    s = Scene.default().with_overrides([
        "material.mu_ratio=10", f"geometry.Lx={L}", f"geometry.Ly={L}", f"loading.eps_p=[{1.05 * eps_c}]",
        "reduced.points_per_wavelength=12", "reduced.scheme=lbfgs", "reduced.rtol=1e-6"])
    snap = ReducedModel(s).run().snapshots[-1]
    assert snap.info["stop"] == "steady" and snap.info["coarse"]["stop"] == "steady"
    d = describe(snap.w, snap.x, snap.y, True)
    assert d["pattern"] == "hexagons"


def test_lbfgs_does_not_stop_on_a_saddle(hex_model):
    """The flat state above onset is a stationary point (G = 0) with negative curvature: the
    first-order rule alone stops there at once (as the flow does, which cannot leave w = 0); the
    second-order check (lowest Ritz value of the preconditioned Hessian) finds the unstable
    direction and L-BFGS relaxes to the wrinkled state; at that state the check finds no direction
    below its tolerance."""
    from wrinkletk.reduced.lbfgs import LBFGS, _Packed, lowest_curvature

    m = hex_model
    zero = np.zeros_like(m.w0h)
    w_first, i_first = relax(m.energy, zero.copy(), scheme="lbfgs", rtol=1e-6, saddle_tol=0.0)
    assert i_first.reason == "steady" and np.abs(w_first).max() == 0.0
    wh, info = relax(m.energy, zero.copy(), scheme="lbfgs", rtol=1e-6)
    g = m.grid
    assert info.reason == "steady" and float(np.std(g.inverse(wh))) > 0.1
    sch = LBFGS()
    A, _ = sch.operator(m.energy)
    pk = _Packed(g, sch.preconditioner(m.energy, A))
    th0, _ = lowest_curvature(m.energy, pk, pk.pack(zero), pk.pack(m.energy.energy_gradient(zero)[1]))
    th1, _ = lowest_curvature(m.energy, pk, pk.pack(wh), pk.pack(m.energy.energy_gradient(wh)[1]))
    assert th0 < -sch.saddle_tol < th1
