"""Issue 17 items 5, 6, 7, 11, 12 and the rest of 4, through the CLI: no NaN in outputs (null / empty
with the meaning of docs/architecture.md "File contracts"), refused resumes, the user's umask for
every file, a one-line message for a file that is not a field npz, honest run statistics, and a
small box recorded in summary.json."""

import csv
import json
import os
import stat

import numpy as np
import pytest

from wrinkletk_cli.main import main

REDUCED = ["--set", "geometry.Lx=30", "--set", "geometry.Ly=30", "--set", "reduced.points_per_wavelength=8",
           "--set", "output.plots=false"]
FE_SMALL = ["--set", "geometry.Lx=12.0", "--set", "geometry.Ly=3.0", "--set", "geometry.depth=6.0",
            "--set", "fe.elements_per_wavelength=4", "--set", "loading.eps_p=[0.03, 0.05]",
            "--set", "output.plots=false"]


def no_nan(obj) -> bool:
    """No NaN float and no "nan" string anywhere in a JSON value."""
    if isinstance(obj, dict):
        return all(no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(no_nan(v) for v in obj)
    if isinstance(obj, float):
        return not np.isnan(obj)
    return not (isinstance(obj, str) and obj.lower() == "nan")


def one_error(capsys, *words):
    text = capsys.readouterr().err.strip()
    errors = [line for line in text.splitlines() if "error:" in line]
    assert "Traceback" not in text and len(errors) == 1, text
    err = errors[0]
    for w in words:
        assert w in err, err
    return err


@pytest.fixture(scope="module")
def fe_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fe") / "run"
    assert main(["fe", *FE_SMALL, "--out", str(out)]) == 0
    return out


def test_a_flat_reduced_summary_has_null_not_nan(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["screen", *REDUCED, "--set", "loading.eps_p=[0.02]", "--out", str(out), "--json", "--quiet"]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((out / "summary.json").read_text())
    for s in (printed, written):
        snap = s["snapshots"][0]
        assert snap["pattern"] == "flat" and snap["stop"] == "flat"
        assert no_nan(s)


def test_an_undefined_value_is_null_in_the_summary():
    from wrinkletk.results import Result, Snapshot

    snap = Snapshot(eps_p=0.02, stretch_y=0.0, x=None, y=None, w=None, energy=0.0,
                    info={"residual": float("nan"), "stop": "flat"},
                    descriptors={"amplitude_rms": 0.0, "wavelength": np.float64("nan"), "pattern": "flat"})
    s = Result(model="reduced", scene={}, snapshots=[snap]).summary()
    assert s["snapshots"][0]["residual"] is None and s["snapshots"][0]["wavelength"] is None


def test_fe_history_has_empty_cells_not_nan(fe_run):
    text = (fe_run / "history.csv").read_text()
    assert "nan" not in text.lower()
    rows = list(csv.DictReader(text.splitlines()))
    assert rows and any(r["min_newton_curvature"] == "" for r in rows)
    assert no_nan(json.loads((fe_run / "summary.json").read_text()))


def _resumable_copy(fe_run, tmp_path):
    import shutil

    cut = tmp_path / "cut"
    shutil.copytree(fe_run, cut)
    (cut / "summary.json").unlink()
    return cut


def test_resume_refuses_non_finite_displacements(fe_run, tmp_path, capsys):
    cut = _resumable_copy(fe_run, tmp_path)
    with np.load(cut / "checkpoint.npz") as z:
        u, meta = z["u"].copy(), z["meta"]
    u[0, 2] = np.nan
    np.savez(cut / "checkpoint.npz", u=u, meta=meta)
    capsys.readouterr()
    assert main(["fe", *FE_SMALL, "--out", str(cut), "--resume"]) == 2
    one_error(capsys, "--resume", "NaN or inf")
    assert not (cut / "summary.json").exists()


def test_resume_refuses_missing_snapshot_files(fe_run, tmp_path, capsys):
    cut = _resumable_copy(fe_run, tmp_path)
    (cut / "snapshot_000.npz").unlink()
    capsys.readouterr()
    assert main(["fe", *FE_SMALL, "--out", str(cut), "--resume"]) == 2
    one_error(capsys, "--resume", "snapshot_000.npz", "missing")
    assert not (cut / "summary.json").exists()


def test_every_output_file_follows_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        out = tmp_path / "r"
        args = ["screen", "--set", "geometry.Lx=30", "--set", "geometry.Ly=30",
                "--set", "reduced.points_per_wavelength=8", "--set", "loading.eps_p=[0.02]", "--quiet"]
        assert main([*args, "--out", str(out)]) == 0
        modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
        assert any(n.endswith(".png") for n in modes) and any(n.endswith(".npz") for n in modes)
        assert set(modes.values()) == {0o644}, modes
        os.umask(0o077)
        out2 = tmp_path / "r2"
        assert main([*args, "--out", str(out2)]) == 0
        assert {stat.S_IMODE(p.stat().st_mode) for p in out2.iterdir()} == {0o600}
    finally:
        os.umask(old)


def test_analyze_names_a_file_that_is_not_a_field_file(tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    single = tmp_path / "one.npy"
    np.save(single, np.zeros(3))
    pickled = tmp_path / "obj.npz"
    np.savez(pickled, x=np.array([{}], dtype=object), y=np.zeros(4), w=np.zeros((4, 4)), periodic=True, eps_p=0.1)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    for p in (text, single, pickled, other):
        assert main(["analyze", str(p)]) == 2
        err = one_error(capsys, "is not a wrinkletk field file", "x, y, w, periodic, eps_p", "File contracts")
        assert "allow_pickle" not in err


def test_screen_runtime_counts_what_the_user_waited_for(tmp_path, capsys):
    import time

    out = tmp_path / "r"
    t0 = time.perf_counter()
    assert main(["screen", *REDUCED, "--set", "loading.eps_p=[0.085]", "--quiet", "--out", str(out)]) == 0
    waited = time.perf_counter() - t0
    lines = capsys.readouterr().out.splitlines()
    s = json.loads((out / "summary.json").read_text())
    assert s["relax_s"] <= s["runtime_s"] <= waited
    assert s["runtime_s"] >= s["relax_s"] + 0.5 * (waited - s["relax_s"]) - 0.5  # set-up, analysis and files counted
    assert lines[-1].startswith(f"runtime {s['runtime_s']:.1f} s (relaxation {s['relax_s']:.1f} s")


def test_demo_counts_the_coarse_steps(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["demo", "--out", str(out), "--set", "geometry.Lx=45", "--set", "geometry.Ly=45", "--quiet"]) == 0
    text = capsys.readouterr().out
    snap = json.loads((out / "summary.json").read_text())["snapshots"][-1]
    if snap.get("coarse"):
        assert f"{snap['steps']} steps after {snap['coarse']['steps']} on the coarse" in text
    assert "relaxation" in text and "runtime" in text


def test_fe_says_what_each_dof_number_counts(fe_run, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fe", *FE_SMALL, "--out", str(out)]) == 0
    cap = capsys.readouterr()
    mesh = json.loads((out / "summary.json").read_text())["mesh"]
    assert mesh["node_dof"] == 3 * mesh["nodes"] >= mesh["dof"]
    assert f"{mesh['node_dof']:,} mesh-node DOF" in cap.err
    assert f"{mesh['dof']:,} unknowns of {mesh['node_dof']:,} mesh-node DOF" in cap.out.splitlines()[-1]


@pytest.mark.parametrize("Ly, n_notes", [(15, 2), (30, 1), (45, 0)])
def test_a_small_box_is_recorded_and_never_labelled(Ly, n_notes, tmp_path, capsys):
    out = tmp_path / "r"
    args = ["screen", "--set", "geometry.Lx=15" if n_notes else "geometry.Lx=45", "--set", f"geometry.Ly={Ly}",
            "--set", "loading.eps_p=[0.085]", "--set", "reduced.points_per_wavelength=8",
            "--set", "output.plots=false", "--quiet", "--out", str(out), "--json"]
    assert main(args) == 0
    cap = capsys.readouterr()
    s = json.loads((out / "summary.json").read_text())
    assert json.loads(cap.out) == s
    assert len(s.get("warnings", [])) == n_notes
    for note in s.get("warnings", []):
        assert f"warning: {note}" in cap.err
    snap = s["snapshots"][-1]
    if n_notes == 2:
        assert snap["amplitude_rms"] > 0.01 and snap["pattern"] is None and "fewer than two" in snap["pattern_note"]
    else:
        assert snap["pattern"] not in (None, "flat") and "pattern_note" not in snap


def test_a_side_of_two_wavelengths_rounded_counts_as_two():
    from wrinkletk.results import small_box
    lam = 11.180692793508227  # mu 10: 2 lambda = 22.36139 h
    assert small_box(22.3613, 22.3613, lam) == ([], None)
    notes, reason = small_box(22.35, 22.35, lam)  # 1.9990 wavelengths: fewer than two
    assert len(notes) == 2 and "1.998 onset wavelengths" in notes[0] and reason

def test_fe_summary_records_a_small_box(fe_run):
    s = json.loads((fe_run / "summary.json").read_text())
    assert len(s["warnings"]) == 2 and all(x["pattern"] in (None, "flat") for x in s["snapshots"])


def test_demo_prints_a_flat_small_box(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["demo", "--out", str(out), "--set", "geometry.Lx=15", "--set", "geometry.Ly=15",
                 "--set", "loading.eps_p=[0.02]", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "pattern flat" in cap.out and "no pattern label is given" in cap.err
