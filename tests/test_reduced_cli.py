"""wrinkletk screen / demo: exit codes, summary.json and field npz contracts (DESIGN.md), outputs on demand."""

import json
from pathlib import Path

import numpy as np
import pytest

from wrinkletk.results import read_field
from wrinkletk_cli.main import main

SMALL = ["--set", "geometry.Lx=45", "--set", "geometry.Ly=45", "--set", "reduced.points_per_wavelength=8",
         "--set", "loading.eps_p=[0.075, 0.08]"]
SNAP_KEYS = {"eps_p", "stretch_y", "energy", "amplitude_rms", "amplitude_ptp", "wavelength", "pattern", "counts",
             "defects", "psi6", "field"}


def test_screen_json_and_files(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["screen", *SMALL, "--out", str(out), "--json", "--quiet"]) == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert {"model", "scene", "runtime_s", "snapshots", "files"} <= set(d)
    assert d["model"] == "reduced" and d["scene"]["reduced"]["cubic"] == "auto"
    assert [s["eps_p"] for s in d["snapshots"]] == [0.075, 0.08]
    for s in d["snapshots"]:
        assert SNAP_KEYS <= set(s)
        f = read_field(s["field"])
        assert f["w"].shape == (len(f["y"]), len(f["x"])) and f["periodic"] is True
        assert f["eps_p"] == s["eps_p"] and f["meta"]["model"] == "reduced"
        assert np.sqrt(np.mean((f["w"] - f["w"].mean()) ** 2)) == pytest.approx(s["amplitude_rms"], rel=1e-12)
    # eps_p = 0.075 is below the exact onset 0.0766: flat; 0.08 wrinkles
    assert d["snapshots"][0]["amplitude_rms"] < 1e-5 < 0.05 < d["snapshots"][1]["amplitude_rms"]
    files = [Path(f) for f in d["files"]]
    assert all(f.exists() for f in files)
    assert sum(f.suffix == ".png" for f in files) == 2
    assert json.loads((out / "summary.json").read_text()) == d


def test_only_requested_outputs_are_written(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["screen", *SMALL, "--set", "output.fields=false", "--set", "output.plots=false", "--out", str(out),
            "--quiet"]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert "eps_p = 0.08" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["reduced.cubic='cubic'", "output.von_mises=true", "reduced.stabilizer=-1"])
def test_bad_input_exits_2(bad, capsys):
    assert main(["screen", *SMALL, "--set", bad, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert bad.split("=")[0] in err and len(err.strip().splitlines()) == 1


def test_sequential_protocol(tmp_path, capsys):
    args = ["screen", *SMALL, "--set", "loading.protocol='sequential'", "--set", "loading.stretch_y=0.008",
            "--set", "loading.eps_p=[0.08]", "--set", "reduced.release_steps=2", "--json", "--quiet"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    s1, s2 = d["snapshots"]
    assert (s1["stretch_y"], s2["stretch_y"]) == (0.008, 0.0)
    assert s1["amplitude_rms"] > 0.05 and s2["amplitude_rms"] > 0.05
    assert s2["field"] is None  # no --out: nothing written


def test_demo_prints_summary_and_png(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--set", "geometry.Lx=45", "--set", "geometry.Ly=45", "--quiet"]) == 0
    text = capsys.readouterr().out
    png = text.strip().splitlines()[-1].split("PNG: ")[1]
    assert Path(png).exists() and "mu_f/mu_s = 10" in text


def test_sweep_csv_and_phase_diagram(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", "--vary", "material.mu_ratio=10,100", "--vary", "loading.eps_p=0.05,0.085",
            "--set", "geometry.Lx=45", "--set", "geometry.Ly=45", "--set", "reduced.points_per_wavelength=8",
            "--set", "output.fields=false", "--set", "output.plots=false", "--workers", "2", "--out", str(out),
            "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert Path(d["csv"]).exists() and Path(d["png"]).exists()
    rows = d["points"]
    assert [(r["material.mu_ratio"], r["loading.eps_p"]) for r in rows] == [(10, 0.05), (10, 0.085),
                                                                            (100, 0.05), (100, 0.085)]
    # mu_ratio 10: eps_p = 0.05 is below the exact onset (0.0766), 0.085 above; mu_ratio 100: both above
    assert rows[0]["amplitude_rms"] < 1e-5 and rows[1]["amplitude_rms"] > 0.05 and rows[2]["amplitude_rms"] > 0.05
    assert sorted(p.name for p in (out / "point_000").iterdir()) == ["summary.json"]


def test_sweep_bad_vary_exits_2(capsys):
    assert main(["sweep", "--vary", "material.mu_ratio=0.5,10"]) == 2
    assert "material.mu_ratio" in capsys.readouterr().err


def test_sweep_refuses_non_empty_out_and_draws_onset(tmp_path):
    from wrinkletk_cli.main import main

    out = tmp_path / "sw"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["sweep", "--vary", "material.mu_ratio=5,10", "--out", str(out)]) == 2
    assert (out / "keep.txt").read_text() == "mine"
    from wrinkletk_cli.cmd_sweep import _onset_curve
    from wrinkletk.scene import Scene
    from wrinkletk import theory

    pts = [({}, Scene.default().with_overrides([f"material.mu_ratio={r}"])) for r in (5.0, 100.0)]
    (label, (xs, ys)), = _onset_curve(pts).items()
    assert ys[0] == theory.onset(5.0).eps_c and abs(ys[-1] - theory.onset(100.0).eps_c) < 1e-12
