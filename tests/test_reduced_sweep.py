"""wrinkletk.sweep (the library half of `wrinkletk sweep`): failing points are reported, not fatal."""

import csv
import json
from concurrent.futures import ThreadPoolExecutor

from wrinkletk import sweep
from wrinkletk.scene import Scene
from wrinkletk_cli.main import main

SMALL = ["geometry.Lx=30", "geometry.Ly=30", "reduced.points_per_wavelength=8", "loading.eps_p=[0.085]",
         "output.fields=false", "output.plots=false"]


def test_expand_is_the_product_grid_in_order():
    pts = sweep.expand(Scene.default(), [("material.mu_ratio", [10.0, 100.0]), ("loading.eps_p", [[0.1], [0.2]])])
    assert [p.values for p in pts] == [
        {"material.mu_ratio": 10.0, "loading.eps_p": [0.1]}, {"material.mu_ratio": 10.0, "loading.eps_p": [0.2]},
        {"material.mu_ratio": 100.0, "loading.eps_p": [0.1]}, {"material.mu_ratio": 100.0, "loading.eps_p": [0.2]}]
    assert [p.scene.loading.eps_p[-1] for p in pts] == [0.1, 0.2, 0.1, 0.2]


def test_run_point_never_raises():
    s = Scene.default().with_overrides(SMALL + ["output.vtu=true"])
    res = sweep.run_point(s.to_dict(), None)
    assert res["summary"] is None
    assert res["status"].startswith("error: ") and "output.vtu" in res["status"] and "\n" not in res["status"]


def test_failing_point_is_a_row_with_its_error_and_the_others_run(tmp_path):
    """Any concurrent.futures executor (here threads: a stand-in for a later Dask executor)."""
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("output.vtu", [False, True])])
    seen = []
    with ThreadPoolExecutor(2) as ex:
        rows = sweep.run_sweep(pts, tmp_path, executor=ex, progress=lambda i, r: seen.append(i))
    assert sorted(seen) == [0, 1]
    assert rows[0]["status"] == "ok" and rows[0]["amplitude_rms"] > 0.01 and rows[0]["pattern"]
    assert rows[1]["status"].startswith("error: InputError: output.vtu")
    assert rows[1]["pattern"] is None and rows[1]["runtime_s"] is None
    sweep.write_csv(rows, tmp_path / "s.csv")
    with open(tmp_path / "s.csv") as fh:
        got = list(csv.DictReader(fh))
    assert [r["status"][:6] for r in got] == ["ok", "error:"]


def test_cli_sweep_reports_failed_point_in_csv_and_exits_1(tmp_path, capsys):
    out = tmp_path / "sw"
    args = ["sweep", "--vary", "output.vtu=false,true", "--workers", "1", "--out", str(out), "--json"]
    for kv in SMALL:
        args += ["--set", kv]
    assert main(args) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["failed"] == 1
    with open(out / "sweep.csv") as fh:
        got = list(csv.DictReader(fh))
    assert got[0]["status"] == "ok" and got[1]["status"].startswith("error: InputError")
