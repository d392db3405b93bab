"""The paper table's FE column (validation/paper_table.py): box scenes, cache reuse, verdict logic."""

import importlib
import itertools
import json
import math
import sys
from pathlib import Path

import pytest

VAL = Path(__file__).resolve().parents[1] / "validation"
sys.path.insert(0, str(VAL))
pt = importlib.import_module("paper_table")
cm = importlib.import_module("cross_models")


def test_fe_boxes_are_at_the_papers_eps_p_and_the_cross_model_box():
    """Every FE box is the cross_models box of its ratio, at exactly the paper's eps_p."""
    for name, b in pt.FE_BOXES.items():
        sc = pt.fe_box_scene(name)
        assert sc.loading.eps_p == list(b["eps"]), name
        assert sc.material.mu_ratio == b["mu"]
        assert sc.fe.elements_per_wavelength == b["epw"]
        lam = cm.box_scene(b["mu"])[2]
        Lx, Ly = (2 * lam / math.sqrt(3), 2 * lam) if b["cells"] == 2 else (2 * lam, 4 * lam / math.sqrt(3))
        if b.get("transpose"):
            Lx, Ly = Ly, Lx
        assert sc.geometry.Lx == pytest.approx(Lx, rel=1e-12) and sc.geometry.Ly == pytest.approx(Ly, rel=1e-12)
    slow = pt.fe_box_scene("fe_fig3a")  # measured too slow, but its scene is defined for a run elsewhere
    assert slow.fe.elements_per_wavelength == 9.0 and slow.loading.eps_p == [0.004] and "fe_fig3a" not in pt.FE_BOXES
    seq = pt.fe_box_scene("fe_fig5_sequential")
    assert seq.loading.protocol == "sequential" and seq.loading.stretch_y == 0.008
    assert pt.fe_box_scene("fe_fig5_one_step").loading.protocol == "monotonic"


def write_entry(folder, scene, **more):
    """A cache entry as cross_models.fe_run writes it: summary.json with the scene and the settle rule."""
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({"scene": scene.to_dict(), "settle_steps": cm.SETTLE_STEPS,
                                                     "settle_method": cm.SETTLE_METHOD, **more}))


def test_committed_fe_caches_are_reused(tmp_path):
    """A cache folder is reused by the quick suite (no --fe-run) only if its scene is the box's."""
    out = tmp_path / "paper"
    for name in pt.FE_BOXES:
        write_entry(out / name, pt.fe_box_scene(name))
    write_entry(out / "fe_fig4_other", pt.fe_box_scene("fe_fig5_one_step"))
    have = [n for n in pt.FE_BOXES if (out / n / "summary.json").is_file()]
    assert "fe_fig4" in have
    for name in have:
        s = pt.fe_box(out, name, run=False)
        assert s is not None, f"{name}: committed cache does not match its scene"
        assert s["scene"] == json.loads(json.dumps(pt.fe_box_scene(name).to_dict()))
    (out / "fe_fig4" / "summary.json").write_text((out / "fe_fig4_other" / "summary.json").read_text())
    assert pt.fe_box(out, "fe_fig4", run=False) is None  # another box's scene: not reused, not run


def test_two_cell_box_holds_only_one_triad_at_the_critical_wave_number():
    """The Fig. 3b verdict's claim: the 2-cell box's Fourier modes with |k| = k_c are the 6 vectors of one
    hexagonal triad (3m^2 + n^2 = 4), so no orthogonal pair (a square cell) exists; the transposed box (Fig. 5)
    and the 4-cell box have k_c along x (the stripes the y-stretch favours fit)."""
    lam = 1.0
    for cells, Lx, Ly in ((2, 2 * lam / math.sqrt(3), 2 * lam), ("2t", 2 * lam, 2 * lam / math.sqrt(3)),
                          (4, 2 * lam, 4 * lam / math.sqrt(3))):
        modes = [(m / Lx, n / Ly) for m, n in itertools.product(range(-8, 9), repeat=2)
                 if abs(math.hypot(m / Lx, n / Ly) - 1 / lam) < 1e-9]
        assert len(modes) == 6, cells
        for a, b in itertools.combinations(modes, 2):
            assert abs(a[0] * b[0] + a[1] * b[1]) > 1e-6, f"orthogonal pair {a}, {b} in the {cells}-cell box"
        if cells != 2:
            assert (1 / lam, 0.0) in [(round(kx, 12), round(ky, 12)) for kx, ky in modes]


def fake_cross_run(cross, mu):
    """A cross_models cache entry fe_mu{mu} with hexagonal top fields at the box's snapshots (no FE solve)."""
    import numpy as np

    from wrinkletk.analysis import save_field

    sc, ec, lam = cm.box_scene(mu)
    Lx, Ly = sc.geometry.Lx, sc.geometry.Ly
    ny, nx = 20, 12
    y, x = np.meshgrid(np.arange(ny) * Ly / ny, np.arange(nx) * Lx / nx, indexing="ij")
    k = 2 * math.pi / lam
    w = sum(np.cos(k * (math.cos(math.radians(a)) * x + math.sin(math.radians(a)) * y)) for a in (90, -30, 210))
    folder = cross / f"fe_mu{mu:g}"
    snaps = [dict(eps_p=e, field=f"snapshot_{i:03d}.npz", amplitude_rms=0.3, pattern="hexagons")
             for i, e in enumerate(sc.loading.eps_p)]
    write_entry(folder, sc, snapshots=snaps, mesh={"dof": 1, "nx": 6, "ny": 10, "nz": 8}, runtime_s=1.0,
                onset={"eps_c": ec})
    for s in snaps:
        save_field(folder / s["field"], x[0], y[:, 0], 0.3 * w, True, s["eps_p"])


def test_fig3b_uses_the_cross_snapshot_nearest_the_papers_eps_p(tmp_path):
    fake_cross_run(tmp_path, 100.0)
    fe, folder = pt.fe_entry("Fig. 3b", {}, cross=tmp_path)
    if fe is None:
        pytest.skip("no report/cross/fe_mu100 cache")
    assert abs(fe["eps_p"] / 0.0173 - 1) < 0.005
    assert fe["cell"] in ("hexagons", "rhombic", "stripes", "flat")
    assert fe["epw"] == 5.0 and fe["mu"] == 100.0


def _fe(cell, stretched=(), rms=0.2):
    return {"pattern": "mixed", "amplitude_rms": rms, "cell": cell, "polarity": "dimples", "mu": 10.0,
            "stretched": [{"cell": c, "balance": 0.1, "stretch_y": 0.008, "rms": 0.1} for c in stretched]}


def test_fe_verdicts_of_the_new_rows():
    assert pt.fe_verdict("Fig. 5 two-step", _fe("hexagons", ["stripes"])).startswith("match (mechanism)")
    assert pt.fe_verdict("Fig. 5 two-step", _fe("hexagons", ["rhombic"])).startswith("partial: hexagons after the "
                                                                                     "release, but NO stripe stage")
    assert pt.fe_verdict("Fig. 5 two-step", _fe("rhombic", ["stripes"])).startswith("MISMATCH")
    assert pt.fe_verdict("Fig. 5 two-step", _fe("stripes", ["stripes"])).startswith("MISMATCH")
    assert "NO stripe stage: no snapshot before the release" in pt.fe_verdict("Fig. 5 two-step", _fe("hexagons"))
    assert pt.fe_verdict("Fig. 5 one-step", _fe("hexagons")).startswith("match")
    v3a = pt.fe_verdict("Fig. 3a", {**_fe("stripes"), "mu": 1000.0}, over_c_mesh=1.045)
    assert v3a.startswith("consistent") and "COARSE MESH" in v3a and "1.045 x its own onset" in v3a
    assert pt.fe_verdict("Fig. 3a", {**_fe("hexagons"), "mu": 1000.0}).startswith("MISMATCH")
    assert pt.fe_verdict("Fig. 3b", _fe("stripes")).startswith("MISMATCH")
    assert pt.fe_verdict("Fig. 3a", {**_fe("stripes", rms=0.01), "mu": 1000.0}).startswith("MISMATCH: flat")
    v = pt.fe_verdict("Fig. 3c", {**_fe("hexagons"), "static": False})
    assert "NOT a static equilibrium" in v
