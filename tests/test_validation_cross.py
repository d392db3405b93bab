"""The helpers of validation/cross_models.py and validation/pareto.py (no FE solve: quick)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import cross_models as cm  # noqa: E402
import pareto  # noqa: E402

from wrinkletk.fe.mesh import scene_mesh  # noqa: E402
from wrinkletk import theory  # noqa: E402


@pytest.fixture(scope="module")
def box():
    return cm.box_scene(10.0)


def test_box_holds_a_hexagonal_lattice(box):
    sc, ec, lam = box
    # triad k1 = (k_c, 0), k2,3 = (-k_c/2, +-k_c sqrt(3)/2) must be wave vectors of the periodic box
    for ky, kx in ((1.0, 0.0), (-0.5, math.sqrt(3) / 2), (-0.5, -math.sqrt(3) / 2)):
        nx = kx * (2 * math.pi / lam) * sc.geometry.Lx / (2 * math.pi)
        ny = ky * (2 * math.pi / lam) * sc.geometry.Ly / (2 * math.pi)
        assert abs(nx - round(nx)) < 1e-9 and abs(ny - round(ny)) < 1e-9
    assert sc.geometry.depth == pytest.approx(0.75 * lam, rel=1e-2)
    assert theory.onset_for_scene(sc).eps_c == pytest.approx(ec)


def test_fe_noise_is_sampled_on_the_reduced_grid(box):
    sc, ec, lam = box
    noise = cm.fe_noise_on_lattice(sc)
    mesh = scene_mesh(sc, theory.onset_for_scene(sc).wavelength)
    grid = mesh.top_grid()
    # corner nodes carry the raw seeded noise; the lattice sample is exactly their Z offset
    top = mesh.z_levels[-1]
    assert noise[0, 0] == pytest.approx(mesh.X[grid[0, 0], 2] - top)
    assert noise[2, 4] == pytest.approx(mesh.X[grid[2, 4], 2] - top)
    # a face centre (no hex20 node) is the mean of its 4 corners
    c = [mesh.X[grid[j, i], 2] - top for j, i in ((0, 0), (0, 2), (2, 0), (2, 2))]
    assert noise[1, 1] == pytest.approx(np.mean(c))
    assert np.isfinite(noise).all() and 0.003 < noise.std() < 0.012  # 0.01 h at the corners, averaged elsewhere
    m = cm.reduced_model(sc, noise)
    assert (m.grid.ny, m.grid.nx) == noise.shape
    assert np.allclose(m.grid.x, mesh.X[grid[0, :-1], 0]) and np.allclose(m.grid.y, mesh.X[grid[:-1, 0], 1])
    # the initial state is the FE noise, dealiased (2/3 rule): its low modes are unchanged
    w0 = m.grid.inverse(m.initial_state())
    F0, Fn = np.fft.rfft2(w0), np.fft.rfft2(noise - noise.mean())
    assert np.allclose(F0[1:3, 1:3], Fn[1:3, 1:3], atol=1e-10)


def test_takeoff_interpolates_the_crossing():
    assert cm.takeoff([1.0, 2.0, 3.0], [0.0, 0.05, 0.25], 0.1) == pytest.approx(2.25)
    assert cm.takeoff([1.0, 2.0], [0.0, 0.01], 0.1) is None


def test_spectral_on_is_exact_for_resolved_modes():
    ny, nx = 48, 40
    y, x = np.meshgrid(np.arange(ny) / ny, np.arange(nx) / nx, indexing="ij")
    f = lambda X, Y: np.cos(2 * np.pi * 3 * X) + 0.5 * np.sin(2 * np.pi * (2 * X + 5 * Y))  # noqa: E731
    yc, xc = np.meshgrid(np.arange(24) / 24, np.arange(20) / 20, indexing="ij")
    assert np.allclose(pareto.spectral_on(f(x, y), (24, 20)), f(xc, yc), atol=1e-12)


def test_pareto_front_keeps_only_undominated_points():
    rows = [dict(runtime_s=t, error=e) for t, e in ((1, 1e-1), (2, 1e-3), (3, 1e-2), (4, 1e-4), (0.5, 1.0))]
    front = pareto.pareto_front(rows)
    assert [(r["runtime_s"], r["error"]) for r in front] == [(0.5, 1.0), (1, 1e-1), (2, 1e-3), (4, 1e-4)]


def test_triad_cell_tells_hexagons_from_stripes(box):
    sc, ec, lam = box
    Lx, Ly = sc.geometry.Lx, sc.geometry.Ly
    ny, nx = 40, 24
    y, x = np.meshgrid(np.arange(ny) * Ly / ny, np.arange(nx) * Lx / nx, indexing="ij")
    k = 2 * math.pi / lam
    waves = [np.cos(k * (math.cos(math.radians(a)) * x + math.sin(math.radians(a)) * y)) for a in (90, -30, 210)]
    hexa = cm.triad_cell(sum(waves), Lx, Ly, lam)
    assert hexa["cell"] == "hexagons" and hexa["balance"] == pytest.approx(1.0)
    assert hexa["triad"] == pytest.approx([1.0, 1.0, 1.0])
    assert cm.triad_cell(waves[0] + 0.1 * waves[1], Lx, Ly, lam)["cell"] == "stripes"
    assert cm.triad_cell(waves[0] + 0.6 * waves[1] + 0.2 * waves[2], Lx, Ly, lam)["cell"] == "rhombic"
    with pytest.raises(ValueError):
        cm.triad_cell(sum(waves), Lx * 1.1, Ly, lam)


def test_profile_error_ignores_the_wrinkle_phase():
    L = 10.0
    xr = np.arange(200) * L / 200
    x = np.arange(24) * L / 24
    f = lambda t: np.cos(2 * np.pi * t / L) + 0.3 * np.cos(4 * np.pi * t / L)  # noqa: E731
    assert pareto.profile_error(x, f(x + 3.1), xr, f(xr)) < 2e-3  # shifted copy: only interpolation error
    assert pareto.profile_error(x, 1.1 * f(x), xr, f(xr)) == pytest.approx(0.1, abs=2e-3)


def test_fe_cache_is_reused_only_for_the_same_scene_and_settle_rule(box, tmp_path):
    """cross_models.cached_fe: a summary made with another settle rule (or scene) is not reused."""
    import json
    import shutil

    sc = cm.box_scene(10.0)[0]
    # a cache entry as fe_run writes it (summary.json with the scene and the settle rule), made here
    committed = tmp_path / "made" / "summary.json"
    committed.parent.mkdir()
    committed.write_text(json.dumps({"scene": sc.to_dict(), "settle_steps": cm.SETTLE_STEPS,
                                     "settle_method": cm.SETTLE_METHOD, "snapshots": []}))
    folder = tmp_path / "fe_mu10"
    folder.mkdir()
    shutil.copy(committed, folder / "summary.json")
    s = cm.cached_fe(sc, folder)
    assert s is not None and s["cached"] and s["settle_method"] == cm.SETTLE_METHOD
    for key, value in (("settle_method", "psi-tc"), ("settle_steps", cm.SETTLE_STEPS + 1)):
        d = json.loads(committed.read_text())
        d[key] = value
        (folder / "summary.json").write_text(json.dumps(d))
        assert cm.cached_fe(sc, folder) is None
    shutil.copy(committed, folder / "summary.json")
    assert cm.cached_fe(cm.box_scene(5.0)[0], folder) is None  # another scene
    assert cm.cached_fe(sc, tmp_path / "missing") is None


def test_fe_cache_key_tolerates_the_last_digits_of_the_box(tmp_path):
    """A box whose size (from the computed theory wavelength) differs in the 8th digit hits the cache; one
    that differs by 1e-4 does not (validation/cache.py, RTOL)."""
    import json

    sc = cm.box_scene(10.0)[0]
    folder = tmp_path / "fe_mu10"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"scene": sc.to_dict(), "settle_steps": cm.SETTLE_STEPS,
                                                     "settle_method": cm.SETTLE_METHOD}))
    near = sc.with_overrides([f"geometry.Lx={sc.geometry.Lx * (1 + 3e-8)}",
                              f"geometry.depth={sc.geometry.depth * (1 - 2e-8)}"])
    assert cm.cached_fe(near, folder) is not None
    far = sc.with_overrides([f"geometry.Lx={sc.geometry.Lx * (1 + 1e-4)}"])
    assert cm.cached_fe(far, folder) is None
    (folder / "summary.json").write_text("{not json")
    assert cm.cached_fe(sc, folder) is None  # a truncated entry is rebuilt, not an error


def test_fe_cache_entry_written_before_a_scene_key_was_added_still_hits(tmp_path):
    """An entry whose stored scene lacks keys added to the schema since (here fe.settle_steps and
    fe.modified_newton) is the same run as the scene with those keys at the values it ran with:
    cache.scene_key fills today's defaults, and for a key whose default changed since
    (fe.modified_newton: false then, true now) the value of then."""
    import json

    sc = cm.box_scene(10.0)[0]
    old = sc.to_dict()
    for k in ("settle_steps", "modified_newton"):
        old["fe"].pop(k)
    folder = tmp_path / "fe_mu10"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"scene": old, "settle_steps": cm.SETTLE_STEPS,
                                                     "settle_method": cm.SETTLE_METHOD}))
    assert cm.cached_fe(sc.with_overrides(["fe.modified_newton=false"]), folder) is not None
    assert cm.cached_fe(sc, folder) is None  # today's default (modified Newton) is another run


def test_stress_wavelength_criterion_is_the_unstable_band():
    """validation/stress.py: a reduced run's wavelength passes iff the flat state is unstable to it at
    the applied eps_p (the measured full-mode cases at 2 eps_c pass; near onset the band is narrow)."""
    import stress

    from wrinkletk.reduced import onset as onset_link

    ec, kc, _ = onset_link.onset(5.0, 20.0, math.inf, "expanded")
    lam = 2 * math.pi / kc
    assert stress.neutral_eps(lam, 5.0, 20.0, "expanded") == pytest.approx(ec, rel=1e-6)
    assert stress.neutral_eps(1.17 * lam, 5.0, 20.0, "expanded") < 2.0 * ec  # the measured 2 eps_c case
    assert not stress.neutral_eps(1.17 * lam, 5.0, 20.0, "expanded") < 1.005 * ec  # outside the band near onset
    assert not stress.neutral_eps(0.2 * lam, 5.0, 20.0, "expanded") < 2.0 * ec  # a grid-scale wavelength fails
    assert math.isnan(stress.neutral_eps(None, 5.0, 20.0, "expanded"))


def test_fe_cache_entry_outlives_a_change_of_a_reduced_model_key(tmp_path):
    """The FE run does not read the reduced section (wrinkletk.scene.model_inputs): an entry made when
    reduced.scheme was 'semi_implicit' is the same FE run with today's default; an FE key still counts."""
    import json

    sc = cm.box_scene(10.0)[0]
    old = sc.to_dict()
    old["reduced"]["scheme"] = "semi_implicit" if sc.reduced.scheme != "semi_implicit" else "lbfgs"
    folder = tmp_path / "fe_mu10"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"scene": old, "settle_steps": cm.SETTLE_STEPS,
                                                     "settle_method": cm.SETTLE_METHOD}))
    assert cm.cached_fe(sc, folder) is not None
    assert cm.cached_fe(sc.with_overrides([f"fe.rtol={sc.fe.rtol * 10}"]), folder) is None
