"""wrinkletk.sweep (the library half of `wrinkletk sweep`): failing points are reported, not fatal."""

import csv
import json
from concurrent.futures import ThreadPoolExecutor

import pytest

from fault_injection import DieAt, StopAfter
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


def test_row_counts_the_coarse_start_steps_apart_from_the_model_grid_steps(tmp_path):
    """With a coarse-to-fine start (here 8 -> 16 points per wavelength) the relaxation runs
    mostly on the coarse grid: the row reports both step counts."""
    coarse = Scene.default().with_overrides(SMALL + ["reduced.points_per_wavelength=16", "reduced.coarse_ppw=8"])
    direct = Scene.default().with_overrides(SMALL + ["reduced.points_per_wavelength=16", "reduced.coarse_ppw=0"])
    r_coarse = sweep.row_of(sweep.Point({}, coarse), sweep.run_point(coarse.to_dict(), None), "point_000")
    r_direct = sweep.row_of(sweep.Point({}, direct), sweep.run_point(direct.to_dict(), None), "point_001")
    assert r_coarse["status"] == r_direct["status"] == "ok"
    assert r_coarse["coarse_steps"] > r_coarse["steps"] >= 1
    assert r_direct["coarse_steps"] is None and r_direct["steps"] > r_coarse["steps"]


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


# ---------------------------------------------------------------------------- retries, journal, resume
def test_pool_worker_killed_every_time_is_reported_and_the_others_are_present(tmp_path, monkeypatch):
    """Own spawn pool, 2 workers, retries 0: point_001's worker dies every time; it is charged once
    (alone: at once; beside another point: after an uncharged rerun alone), the others are ok."""
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("material.mu_ratio", [10.0, 11.0, 12.0])])
    rows = sweep.run_sweep(pts, tmp_path / "kill", workers=2, retries=0, point_runner=DieAt("point_001"))
    assert [rows[0]["status"], rows[2]["status"]] == ["ok", "ok"]
    assert rows[1]["status"].startswith("error: worker died (BrokenProcessPool") and rows[1]["attempts"] in (1, 2)
    lines = (tmp_path / "kill" / "journal.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["point"] for x in lines) == ["point_000", "point_001", "point_002"]


@pytest.mark.slow
def test_pool_worker_killed_mid_point_is_retried_or_reported_and_the_others_are_present(tmp_path, monkeypatch):
    """Own spawn pool, 2 workers: point_001's worker dies once (ok on attempt 2), point_002's every
    time (reported after 1 + retries attempts); the broken pool is rebuilt and nothing else is lost."""
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("material.mu_ratio", [10.0, 11.0, 12.0, 13.0])])
    notes = []
    rows = sweep.run_sweep(pts, tmp_path / "kill", workers=2, retries=1, notify=notes.append,
                           point_runner=DieAt("point_001:once", "point_002"))
    assert [r["status"] for r in rows][::3] == ["ok", "ok"] and rows[1]["status"] == "ok"
    assert rows[1]["attempts"] == 2
    assert rows[2]["status"].startswith("error: worker died (BrokenProcessPool") and rows[2]["attempts"] in (2, 3)
    assert rows[2]["amplitude_rms"] is None and rows[0]["amplitude_rms"] > 0.01
    # a point that ran beside a dying one is rerun (alone, uncharged): 1 or 2 runs, never an error
    assert rows[0]["attempts"] in (1, 2) and rows[3]["attempts"] in (1, 2)
    lines = (tmp_path / "kill" / "journal.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["point"] for x in lines) == [f"point_{i:03d}" for i in range(4)]
    assert not list((tmp_path / "kill").glob("point_*/.started-*"))  # markers cleaned up


def test_an_error_is_retried_but_an_input_error_is_not(tmp_path, monkeypatch):
    """Threads (in-process, so run_point can be replaced): a point raising once succeeds on its
    retry; one raising every time is reported after 1 + retries runs; an InputError runs once."""
    calls = {}
    real = sweep.run_point

    def flaky(scene_dict, out, model="reduced", token=None):
        name = out.rsplit("/", 1)[-1]
        calls[name] = calls.get(name, 0) + 1
        if name == "point_000" and calls[name] == 1 or name == "point_001":
            return {"status": "error: SolverError: no convergence", "summary": None, "retry": True}
        return real(scene_dict, out, model, token)

    monkeypatch.setattr(sweep, "run_point", flaky)
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("output.vtu", [False, False, True])])
    notes = []
    with ThreadPoolExecutor(2) as ex:
        rows = sweep.run_sweep(pts, tmp_path, executor=ex, retries=2, notify=notes.append)
    assert calls == {"point_000": 2, "point_001": 3, "point_002": 1}
    assert rows[0]["status"] == "ok" and rows[0]["attempts"] == 2
    assert rows[1]["status"] == "error: SolverError: no convergence" and rows[1]["attempts"] == 3
    assert rows[2]["status"].startswith("error: InputError: output.vtu") and rows[2]["attempts"] == 1
    assert len(notes) == 3 and "retry 2 of 2" in notes[-1]


def test_retries_zero_reports_a_dead_worker_at_once(tmp_path, monkeypatch):
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("material.mu_ratio", [10.0])])
    rows = sweep.run_sweep(pts, tmp_path / "k0", workers=1, retries=0, point_runner=DieAt("point_000"))
    assert rows[0]["status"].startswith("error: worker died") and rows[0]["attempts"] == 1


def test_a_finished_point_folder_is_reused_not_rerun(tmp_path):
    """Killed between the run and its journal line: the point's summary.json (same scene) is taken."""
    s = Scene.default().with_overrides(SMALL)
    a = sweep.run_point(s.to_dict(), str(tmp_path / "p"))
    b = sweep.run_point(s.to_dict(), str(tmp_path / "p"))
    assert a["status"] == b["status"] == "ok"
    assert b["summary"]["runtime_s"] == a["summary"]["runtime_s"]  # read back, not run again
    other = s.with_overrides(["material.mu_ratio=11.0"])
    c = sweep.run_point(other.to_dict(), str(tmp_path / "p"))
    assert c["status"] == "ok" and c["summary"]["scene"]["material"]["mu_ratio"] == 11.0


def _cli(*extra):
    import sys

    args = [sys.executable, "-m", "wrinkletk_cli.main", "sweep", "--vary", "material.mu_ratio=10,11,12,13,14",
            "--workers", "1", *extra]
    for kv in SMALL:
        args += ["--set", kv]
    return args


def test_resume_after_sigkill_runs_only_the_missing_points(tmp_path, capsys):
    """A CLI sweep killed (SIGKILL of its process group) while point_003 runs; --resume runs the
    others only: every point is once in the journal, the finished ones keep their rows and folders."""
    import os
    import signal
    import subprocess
    import time

    out = tmp_path / "sw"
    proc = subprocess.Popen(_cli("--out", str(out)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    journal = out / "journal.jsonl"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and proc.poll() is None:  # the kill lands while point_003 runs
        if (out / "point_003").is_dir() and journal.is_file() and len(journal.read_text().splitlines()) >= 3:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {json.loads(x)["point"]: json.loads(x) for x in journal.read_text().splitlines()}
    assert list(before) == ["point_000", "point_001", "point_002"]
    assert (out / "point_003").is_dir() and not (out / "point_003" / "summary.json").exists()
    with open(out / "sweep.csv") as fh:  # the partial CSV (rewritten at most every second): ok, then pending
        st = [g["status"] for g in csv.DictReader(fh)]
    k = st.count("ok")
    assert k <= 3 and st == ["ok"] * k + ["pending"] * (5 - k)
    stamps = {p: (out / p / "summary.json").stat().st_mtime_ns for p in before}
    # the folder of a killed sweep is refused without --resume (nothing overwritten)
    assert main(_cli("--out", str(out))[3:]) == 2
    assert "not empty" in capsys.readouterr().err
    # --resume with other points is refused too (one line, before anything runs)
    assert main(_cli("--out", str(out), "--resume", "--set", "material.K_over_mu=30")[3:]) == 2
    err = capsys.readouterr().err
    assert "--resume: the points (--vary values or scene keys) differ" in err and err.count("\n") == 1
    assert main(_cli("--out", str(out), "--resume", "--json")[3:]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == 0
    lines = [json.loads(x) for x in journal.read_text().splitlines()]
    assert sorted(x["point"] for x in lines) == [f"point_{i:03d}" for i in range(5)]  # each point once
    assert lines[:len(before)] == list(before.values())
    assert {p: (out / p / "summary.json").stat().st_mtime_ns for p in before} == stamps
    with open(out / "sweep.csv") as fh:
        got = list(csv.DictReader(fh))
    assert [g["status"] for g in got] == ["ok"] * 5 and [g["point"] for g in got] == [f"point_{i:03d}" for i in range(5)]
    assert [float(g["material.mu_ratio"]) for g in got] == [10, 11, 12, 13, 14]


def test_resume_needs_a_sweep_folder(tmp_path, capsys):
    args = ["sweep", "--vary", "material.mu_ratio=10", "--resume", "--out", str(tmp_path)]
    assert main(args) == 2
    assert "--resume: no readable sweep.json" in capsys.readouterr().err


def test_fe_sweep_tiny_hex8(tmp_path, capsys):
    """--model fe: one FEModel run per point, the same CSV columns; below vs above the onset
    (eps_c = 0.0766 at mu_ratio 10) the amplitude grows by orders of magnitude."""
    out = tmp_path / "fe"
    args = ["sweep", "--model", "fe", "--vary", "loading.eps_p=[0.05],[0.1]", "--workers", "1", "--out", str(out),
            "--json"]
    for kv in FE_SMALL:
        args += ["--set", kv]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    with open(out / "sweep.csv") as fh:
        got = list(csv.DictReader(fh))
    assert [g["status"] for g in got] == ["ok", "ok"]
    assert list(got[0]) == ["loading.eps_p", *sweep.ROW_KEYS, "coarse_steps", "runtime_s", "point", "status",
                            "attempts"]
    assert [float(g["eps_p"]) for g in got] == [0.05, 0.1]
    a0, a1 = float(got[0]["amplitude_rms"]), float(got[1]["amplitude_rms"])
    assert a0 < 0.01 < 0.1 < a1
    assert got[0]["steps"] == "" and got[0]["coarse_steps"] == "" and got[0]["pattern"]  # FE: no reduced steps
    summary = json.loads((out / "point_001" / "summary.json").read_text())
    assert summary["model"] == "fe" and summary["mesh"]["solver"]
    assert d["png"] and (out / "phase_diagram.png").is_file()


def test_scheduler_without_dask_is_an_input_error(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # as if dask.distributed were not installed
    out = tmp_path / "x"
    assert main(["sweep", "--vary", "material.mu_ratio=10", "--scheduler", "local", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--scheduler 'local': dask.distributed is not installed" in err and err.count("\n") == 1
    assert not out.exists()


FE_SMALL = ["geometry.Lx=12.0", "geometry.Ly=6.0", "geometry.depth=6.0", "fe.element='hex8'",
            "fe.elements_per_wavelength=4", "output.plots=false", "output.fields=false"]


@pytest.mark.slow
def test_fe_point_continues_from_its_checkpoint(tmp_path):
    """An FE point whose run was cut (checkpoint.npz left, no summary.json) continues from the
    checkpoint when the sweep reruns it, and ends as the uncut run does."""
    import numpy as np

    from wrinkletk.errors import SolverError
    from wrinkletk.fe.model import FEModel

    sc = Scene.default().with_overrides(FE_SMALL + ["loading.eps_p=[0.03, 0.1]"])
    ref = sweep.run_point(sc.to_dict(), str(tmp_path / "ref"), "fe")
    cut = tmp_path / "cut"
    cut.mkdir()
    with pytest.raises(SolverError, match="stopped after 2"):
        FEModel(sc, progress=StopAfter(2)).run(cut)
    assert (cut / "checkpoint.npz").is_file() and not (cut / "summary.json").exists()
    res = sweep.run_point(sc.to_dict(), str(cut), "fe")
    assert ref["status"] == res["status"] == "ok"
    a, b = ref["summary"], res["summary"]
    assert a["increments"] == b["increments"]
    assert np.isclose(a["snapshots"][-1]["energy"], b["snapshots"][-1]["energy"], rtol=1e-10)


def test_journal_survives_a_torn_last_line(tmp_path):
    sweep.append_journal(tmp_path, {"point": "point_000", "status": "ok", "x": float("nan")})
    with open(tmp_path / sweep.JOURNAL, "a") as fh:
        fh.write('{"point": "point_001", "sta')  # killed mid-write
    sweep.append_journal(tmp_path, {"point": "point_002", "status": "ok"})
    rows = sweep.read_journal(tmp_path)
    assert sorted(rows) == ["point_000", "point_002"] and rows["point_000"]["x"] == "nan"
