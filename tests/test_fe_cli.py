"""``wrinkletk fe``: outputs and contracts, resume after a kill, refusals (memory, non-empty folder)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from wrinkletk.analysis import load_field

SMALL = ["--set", "geometry.Lx=12.0", "--set", "geometry.Ly=3.0", "--set", "geometry.depth=6.0",
         "--set", "fe.elements_per_wavelength=4", "--set", "loading.eps_p=[0.03, 0.05]",
         "--set", "output.plots=false"]


def fe(args, env=None):
    import os

    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "wrinkletk_cli.main", "fe", *args], capture_output=True, text=True,
                          env=e)


def test_fe_run_writes_the_contract_files(tmp_path):
    out = tmp_path / "run"
    r = fe([*SMALL, "--set", "output.von_mises=true", "--set", "output.vtu=true", "--out", str(out), "--json"])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert "memory estimate" in r.stderr
    assert s["model"] == "fe" and s["scene"]["geometry"]["Lx"] == 12.0
    assert [round(x["eps_p"], 12) for x in s["snapshots"]] == [0.03, 0.05]
    for key in ("eps_p", "stretch_y", "energy", "amplitude_rms", "amplitude_ptp", "wavelength", "pattern",
                "counts", "defects", "psi6", "field"):
        assert key in s["snapshots"][0]
    assert json.loads((out / "summary.json").read_text())["snapshots"] == s["snapshots"]
    f = load_field(out / s["snapshots"][1]["field"])
    nx, ny = s["mesh"]["nx"], s["mesh"]["ny"]
    assert (nx, ny) == (5, 2)  # ceil(L * 4 / lambda_c), lambda_c = 11.18
    assert f.w.shape == (2 * ny + 1, 2 * nx + 1) and not f.periodic and f.von_mises is not None
    assert np.isclose(f.x[-1], 12.0) and np.isclose(f.y[-1], 3.0)
    # below the onset the surface is the flat state plus the imposed 1 % noise
    assert s["snapshots"][1]["pattern"] == "flat" and s["snapshots"][1]["amplitude_ptp"] < 0.1
    assert (out / "snapshot_001.vtu").is_file() and (out / "history.csv").is_file()
    assert s["max_dissipation_ratio"] <= 0.05
    # never overwrite
    r2 = fe([*SMALL, "--out", str(out)])
    assert r2.returncode == 2 and "not empty" in r2.stderr


def test_resume_after_a_kill_gives_the_same_result(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert fe([*SMALL, "--out", str(ref)]).returncode == 0
    r = fe([*SMALL, "--out", str(cut)], env={"WRINKLETK_FE_STOP_AFTER": "3"})
    assert r.returncode == 1 and "stopped after 3" in r.stderr
    assert (cut / "checkpoint.npz").is_file() and not (cut / "summary.json").exists()
    r = fe([*SMALL, "--out", str(cut), "--resume"])
    assert r.returncode == 0, r.stderr
    a = json.loads((ref / "summary.json").read_text())
    b = json.loads((cut / "summary.json").read_text())
    assert len(a["snapshots"]) == len(b["snapshots"]) == 2
    for sa, sb in zip(a["snapshots"], b["snapshots"]):
        assert np.isclose(sa["energy"], sb["energy"], rtol=1e-10)
        wa, wb = load_field(ref / sa["field"]).w, load_field(cut / sb["field"]).w
        assert np.allclose(wa, wb, rtol=0, atol=1e-10)
    assert a["increments"] == b["increments"]
    # a different scene cannot resume that folder
    r = fe([*SMALL, "--set", "material.mu_ratio=20", "--out", str(cut), "--resume"])
    assert r.returncode == 2 and "scene differs" in r.stderr


def test_refuses_a_scene_that_does_not_fit(tmp_path):
    r = fe(["--set", "geometry.Lx=4000.0", "--set", "geometry.Ly=4000.0", "--out", str(tmp_path / "big")])
    assert r.returncode == 2 and "GiB" in r.stderr and "available" in r.stderr
    assert not (tmp_path / "big").exists()


def test_sequential_on_a_periodic_box_is_the_mean_strain_state():
    """Periodic box, sequential: the y-stretch is the imposed mean strain (periodic jump).  Below the
    onset and without noise every snapshot is the stretched homogeneous state: the same energies as
    the roller box with the y walls displaced, stretch out and back."""
    import tempfile
    from pathlib import Path

    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    base = [a for a in SMALL[1::2]] + ["loading.protocol='sequential'", "loading.stretch_y=0.1",
                                       "imperfection.amplitude=0.0"]
    out = {}
    for bc in ("periodic", "rollers"):
        sc = Scene.default().with_overrides(base + [f"fe.boundary='{bc}'"])
        with tempfile.TemporaryDirectory() as d:
            out[bc] = FEModel(sc, progress=lambda s: None).run(Path(d))
    p, r = out["periodic"]["snapshots"], out["rollers"]["snapshots"]
    assert np.allclose([x["stretch_y"] for x in p], [0.1 * 0.03 / 0.05, 0.1, 0.0])
    assert np.allclose([x["energy"] for x in p], [x["energy"] for x in r], rtol=1e-9)
    assert max(x["amplitude_ptp"] for x in p) < 1e-9
    assert abs(p[1]["energy"] - p[2]["energy"]) > 1e-3 * abs(p[2]["energy"])  # the stretch did something


def test_sequential_protocol_walls_out_and_back():
    """Model layer: y walls at u_y = s Ly during the expansion, back at 0 in the final snapshot;
    below the onset every snapshot is the exact stretched homogeneous state."""
    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene
    import tempfile
    from pathlib import Path

    sc = Scene.default().with_overrides([a for a in SMALL[1::2]] + ["loading.protocol='sequential'",
                                                                      "loading.stretch_y=0.1",
                                                                      "imperfection.amplitude=0.0"])
    m = FEModel(sc, progress=lambda s: None)
    with tempfile.TemporaryDirectory() as d:
        s = m.run(Path(d))
    st = [x["stretch_y"] for x in s["snapshots"]]
    assert np.allclose(st, [0.1 * 0.03 / 0.05, 0.1, 0.0])
    assert [x["eps_p"] for x in s["snapshots"]] == [0.03, 0.05, 0.05]
    # flat, noise-free, below onset: height relative to the homogeneous state is round-off
    assert max(x["amplitude_ptp"] for x in s["snapshots"]) < 1e-9
