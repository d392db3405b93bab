"""``wrinkletk fe``: outputs and contracts, resume after a kill, refusals (memory, non-empty folder)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wrinkletk.analysis import load_field
from wrinkletk.errors import InputError

SMALL = ["--set", "geometry.Lx=12.0", "--set", "geometry.Ly=3.0", "--set", "geometry.depth=6.0",
         "--set", "fe.elements_per_wavelength=4", "--set", "loading.eps_p=[0.03, 0.05]",
         "--set", "output.plots=false"]


FAULTS = Path(__file__).resolve().parent / "fault_injection.py"


def fe(args, env=None, stop_after=None):
    """``wrinkletk fe ARGS`` in a subprocess; ``stop_after``: cut by a fault the test injects after that
    many increments (tests/fault_injection.py)."""
    import os

    e = dict(os.environ, **(env or {}))
    cli = ["-m", "wrinkletk_cli.main"] if stop_after is None else [str(FAULTS), "stop-after", str(stop_after)]
    return subprocess.run([sys.executable, *cli, "fe", *args], capture_output=True, text=True, env=e)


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
    r = fe([*SMALL, "--out", str(cut)], stop_after=3)
    assert r.returncode == 1 and "stopped after 3" in r.stderr
    assert (cut / "checkpoint.npz").is_file() and not (cut / "summary.json").exists()
    # a checkpoint written before a scene key existed (here fe.backend, at its default) still resumes
    with np.load(cut / "checkpoint.npz", allow_pickle=False) as z:
        u, meta = z["u"].copy(), json.loads(str(z["meta"]))
    assert meta["scene"]["fe"].pop("backend") == "pyamg"
    np.savez(cut / "checkpoint.npz", u=u, meta=np.str_(json.dumps(meta)))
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
    assert r.returncode == 2 and "scene differs" in r.stderr and "material.mu_ratio" in r.stderr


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


WARM = ["--set", "geometry.Lx=11.181", "--set", "geometry.Ly=11.181", "--set", "material.mu_ratio=10.0",
        "--set", "loading.eps_p=[0.084]", "--set", "fe.element='hex8'", "--set", "fe.elements_per_wavelength=8",
        "--set", "fe.boundary='periodic'", "--set", "fe.depth_wavelengths=1.0", "--set", "fe.solver='direct'",
        "--set", "output.plots=false"]


def fake_reduced(folder, scene_overrides, eps_list=(0.05, 0.084)):
    """A reduced-model result folder (summary.json + field npz) written by wrinkletk.results, one mode."""
    from wrinkletk.results import Result, Snapshot, write_result
    from wrinkletk.scene import Scene

    sc = Scene.default().with_overrides(scene_overrides)
    n = 16
    x = np.arange(n) * sc.geometry.Lx / n
    X, Y = np.meshgrid(x, x)
    snaps = [Snapshot(eps_p=e, stretch_y=0.0, x=x, y=x.copy(), w=0.3 * np.cos(2 * np.pi * X / sc.geometry.Lx),
                      energy=0.0) for e in eps_list]
    write_result(Result(model="reduced", scene=sc.to_dict(), snapshots=snaps), folder, plots=False)
    return sc


def test_from_reduced_refusals(tmp_path):
    """--from-reduced: another physics, a folder without a reduced result, no snapshot at or below the
    FE start load: InputError naming the problem (model layer); on the command line exit 2 with one
    line and nothing created, also for --resume together with it."""
    from wrinkletk.fe.model import FEModel
    from wrinkletk.scene import Scene

    red = tmp_path / "red"
    fake_reduced(red, WARM[1::2])
    cases = [(["material.mu_ratio=20.0"], red, "material.mu_ratio"),
             (["geometry.Ly=12.0"], red, "geometry.Ly"),
             (["material.energy_per='reference'"], red, "material.energy_per"),
             (["material.K_over_mu=100.0"], red, "material.K_over_mu"),
             (["loading.eps_p=[0.04]"], red, "at or below the FE start load eps_p = 0.04"),
             ([], tmp_path, "summary.json")]
    for extra, src, msg in cases:
        sc = Scene.default().with_overrides(WARM[1::2] + extra)
        with pytest.raises(InputError, match=msg.replace(".", "[.]")):
            FEModel(sc, progress=lambda m: None, from_reduced=src)
    m = FEModel(Scene.default().with_overrides(WARM[1::2]), progress=lambda m: None, from_reduced=red)
    assert m.warm.eps_p == 0.084 and m.warm.w.shape == (16, 16)
    out = tmp_path / "o"
    r = fe([*WARM, "--set", "material.mu_ratio=20.0", "--from-reduced", str(red), "--out", str(out)])
    assert r.returncode == 2 and "material.mu_ratio" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
    r = fe([*WARM, "--from-reduced", str(red), "--resume", "--out", str(out)])
    assert r.returncode == 2 and "--resume" in r.stderr and not out.exists()


@pytest.mark.slow
def test_from_reduced_warm_start(tmp_path):
    """`screen` then `fe --from-reduced` (1 wavelength periodic box, Hex8): the FE run starts at the
    reduced snapshot's load (no ramp increments) and ends wrinkled."""
    red = tmp_path / "red"
    r = subprocess.run([sys.executable, "-m", "wrinkletk_cli.main", "screen", *WARM, "--set",
                        "reduced.points_per_wavelength=16", "--out", str(red)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rs = json.loads((red / "summary.json").read_text())["snapshots"][-1]
    assert rs["amplitude_ptp"] > 0.3  # wrinkled: the warm start has something to map
    r = fe([*WARM, "--from-reduced", str(red), "--out", str(tmp_path / "w"), "--json"])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["warm_start"]["eps_p"] == 0.084 and s["increments"] == 0
    last = s["snapshots"][-1]
    assert last["eps_p"] == 0.084 and last["pattern"] != "flat" and last["amplitude_ptp"] > 0.1


@pytest.mark.slow
@pytest.mark.parametrize("case", ["direct:6", "pmg:9"])
def test_memory_estimate_within_a_factor_of_the_measured_peak(case):
    """memory_estimate vs the peak RSS of a fresh process that builds, assembles, sets up the solver and
    solves once (validation/fe_memory.py): the estimate is an upper bound of a whole run past the onset
    (shifted operator, rebuilt hierarchies, heap growth: tests/test_fe_memory.py), so it bounds this
    pre-onset single solve from above, and not blindly (measured 2.64 direct:6, 1.91 pmg:9)."""
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "validation" / "fe_memory.py"
    r = subprocess.run([sys.executable, str(script), "--case", case], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert 1.0 <= d["estimate"] / d["peak"] <= 3.0, d


def test_from_twin_runs_the_reduced_twin_then_the_warm_fe(tmp_path):
    """--from-twin on a roller box: the mirror-doubled reduced twin is written into DIR/reduced, the FE
    warm-starts from it (mirrored) at the first load and ends static there; refusals with --resume,
    --from-reduced and a sequential protocol exit 2 before anything is created."""
    out = tmp_path / "twin"
    scene = ["--set", "geometry.Lx=11.181", "--set", "geometry.Ly=11.181", "--set", "material.mu_ratio=10.0",
             "--set", "loading.eps_p=[0.084]", "--set", "fe.element='hex8'", "--set", "fe.elements_per_wavelength=8",
             "--set", "fe.depth_wavelengths=1.0", "--set", "fe.solver='direct'", "--set", "output.plots=false"]
    r = fe([*scene, "--from-twin", "--out", str(out), "--json"])
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    red = json.loads((out / "reduced" / "summary.json").read_text())
    assert red["model"] == "reduced" and red["scene"]["geometry"]["Lx"] == pytest.approx(2 * 11.181, rel=1e-12)
    assert red["scene"]["imperfection"]["kind"] == "permanent"
    assert s["warm_start"]["mirrored"] is True and s["snapshots"][-1]["static"] is True
    assert s["increments"] == 0 and "reduced twin" in r.stderr
    for extra, msg in ((["--resume"], "--from-twin with --resume"),
                       (["--from-reduced", str(out / "reduced")], "--from-twin with --from-reduced"),
                       (["--set", "loading.protocol='sequential'", "--set", "loading.stretch_y=0.05"],
                        "loading.protocol = 'sequential'")):
        bad = tmp_path / "bad"
        r = fe([*scene, "--from-twin", *extra, "--out", str(bad)])
        assert r.returncode == 2 and msg in r.stderr and not bad.exists(), r.stderr
