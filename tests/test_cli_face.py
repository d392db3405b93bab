"""The face as a new user meets it (issue 17 items 1-4, 8, 10, 13): refusals before any work, one line
on stderr, exit 2; ``fe`` prints its summary; a killed sweep leaves no workers or temporaries."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wrinkletk.reduced.grid import fft_friendly, memory_estimate
from wrinkletk_cli.main import main

SMALL = ["--set", "geometry.Lx=30", "--set", "geometry.Ly=30", "--set", "reduced.points_per_wavelength=8",
         "--set", "loading.eps_p=[0.085]", "--set", "output.plots=false"]
FE_SMALL = ["--set", "geometry.Lx=12.0", "--set", "geometry.Ly=3.0", "--set", "geometry.depth=6.0",
            "--set", "fe.elements_per_wavelength=4", "--set", "loading.eps_p=[0.03, 0.05]",
            "--set", "output.plots=false"]


def one_error(capsys, *words):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


# ---------------------------------------------------------------------------- item 1: memory of screen
def _brute_fft_friendly(n):
    m = max(n, 4)
    while True:
        r = m
        for p in (2, 3, 5, 7):
            while r % p == 0:
                r //= p
        if m % 2 == 0 and r == 1:
            return m
        m += 1


def test_fft_friendly_is_the_smallest_and_instant_for_any_size():
    assert [fft_friendly(n) for n in range(3000)] == [_brute_fft_friendly(n) for n in range(3000)]
    t = time.perf_counter()
    assert fft_friendly(10**12) == 10**12 and fft_friendly(10**12 + 1) > 10**12
    assert fft_friendly(10**300) >= 10**300
    assert time.perf_counter() - t < 0.5
    assert memory_estimate(10**300, 10**300) > 10**600  # exact integers, no overflow


@pytest.mark.parametrize("L", ["1e6", "1e12", "1e300"])
def test_screen_refuses_a_grid_that_does_not_fit_at_once(L, capsys, tmp_path):
    main(["screen", "--set", "geometry.Lx=1e6", "--set", "geometry.Ly=1e6"])  # imports warm
    capsys.readouterr()
    t = time.perf_counter()
    assert main(["screen", "--set", f"geometry.Lx={L}", "--set", f"geometry.Ly={L}", "--out", str(tmp_path / "r")]) == 2
    assert time.perf_counter() - t < 1.0
    one_error(capsys, "GiB", "available", "geometry.Lx/Ly")
    assert not (tmp_path / "r").exists()


def test_sweep_refuses_a_reduced_point_that_does_not_fit(capsys, tmp_path):
    assert main(["sweep", "--vary", "geometry.Lx=30,1e7", "--set", "geometry.Ly=1e7", "--out", str(tmp_path / "s")]) == 2
    one_error(capsys, "GiB")
    assert not (tmp_path / "s").exists()


# ---------------------------------------------------------------------------- item 2: output folders
def _bad_outs(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "precious.txt").write_text("x\n")
    (tmp_path / "file").write_text("a file\n")
    return {"": "empty folder name", str(tmp_path / "full"): "not empty", str(tmp_path / "file"): "not a folder",
            str(tmp_path / "file" / "sub"): "is a file", "/proc/wrinkletk-test-out": "cannot write"}


@pytest.mark.parametrize("command", [["screen", *SMALL], ["fe", *FE_SMALL], ["demo", "--quiet"],
                                     ["sweep", *SMALL, "--vary", "material.mu_ratio=10,11", "--workers", "1"],
                                     ["bench", "assembly", "--elements", "40", "--repeats", "1"]],
                         ids=["screen", "fe", "demo", "sweep", "bench"])
def test_every_command_checks_its_out_folder_before_any_work(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cwd.txt").write_text("the current folder is not empty\n")
    for out, why in _bad_outs(tmp_path).items():
        before = sorted(p.name for p in tmp_path.rglob("*"))
        t = time.perf_counter()
        assert main([*command, "--out", out]) == 2, out
        one_error(capsys, why)
        assert time.perf_counter() - t < 20  # refused before the run (the runs take longer)
        assert sorted(p.name for p in tmp_path.rglob("*")) == before


# ---------------------------------------------------------------------------- item 3: repeated sweep key
def test_sweep_key_given_twice_is_an_error(tmp_path, capsys):
    args = ["sweep", *SMALL, "--vary", "material.mu_ratio=5,10", "--vary", "material.mu_ratio=20",
            "--out", str(tmp_path / "s")]
    assert main(args) == 2
    one_error(capsys, "material.mu_ratio", "twice")
    assert not (tmp_path / "s").exists()


def test_library_expand_refuses_a_key_given_twice():
    from wrinkletk import sweep
    from wrinkletk.errors import InputError
    from wrinkletk.scene import Scene

    with pytest.raises(InputError, match="twice"):
        sweep.expand(Scene.default(), [("material.mu_ratio", [5.0]), ("material.mu_ratio", [20.0])])


# ---------------------------------------------------------------------------- item 4: box vs wavelength
@pytest.mark.parametrize("extra", [["--set", "geometry.Lx=5", "--set", "geometry.Ly=5"],
                                   ["--set", "geometry.Lx=40", "--set", "geometry.Ly=40",
                                    "--set", "material.mu_ratio=1e6"]], ids=["mu10-5h", "mu1e6-40h"])
@pytest.mark.parametrize("command", ["screen", "fe"])
def test_a_box_that_cannot_hold_a_wavelength_is_refused(command, extra, tmp_path, capsys):
    assert main([command, *extra, "--out", str(tmp_path / "r")]) == 2
    one_error(capsys, "cannot hold one wrinkle wavelength")
    assert not (tmp_path / "r").exists()


def test_a_box_of_one_or_two_wavelengths_is_warned(tmp_path, capsys):
    args = ["screen", "--set", "geometry.Lx=15", "--set", "geometry.Ly=30", "--set", "loading.eps_p=[0.085]",
            "--set", "output.plots=false", "--quiet", "--out", str(tmp_path / "r")]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "warning: geometry.Lx = 15 h holds 1.3 onset wavelengths" in err and "geometry.Ly" not in err


# ---------------------------------------------------------------------------- item 8: fe prints a summary
def test_fe_prints_the_summary_and_paths_like_screen(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["fe", *FE_SMALL, "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and all(x.startswith("eps_p = ") and "pattern = " in x for x in lines[:2])
    assert lines[2].startswith("runtime ") and str(out / "summary.json") in lines[2]


# ---------------------------------------------------------------------------- item 10: a killed sweep
def _descendants(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return kids + [d for k in kids for d in _descendants(k)]


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] not in ("Z", "X")
    except OSError:
        return False


def test_a_killed_sweep_leaves_no_workers_and_resume_removes_its_temporaries(tmp_path, capsys):
    out = tmp_path / "sw"
    args = ["sweep", *SMALL, "--vary", "material.mu_ratio=10,11,12,13", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "wrinkletk_cli.main", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and not (out / "point_001").is_dir():
        time.sleep(0.01)
    workers = _descendants(proc.pid)
    assert workers
    os.kill(proc.pid, signal.SIGKILL)  # the sweep process only, not its group
    proc.wait()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 15 and any(_alive(p) for p in workers):
        time.sleep(0.1)
    left = [p for p in workers if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, "workers outlived the killed sweep"
    stale = out / ".sweep.csv.abc123.tmp"  # as a kill mid-rewrite of sweep.csv leaves it
    stale.write_text("partial")
    assert main([*args, "--resume", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == 0
    assert not stale.exists() and not list(out.glob(".*.tmp"))


# ---------------------------------------------------------------------------- item 13: theory ranges
@pytest.mark.parametrize("args,words", [
    (["--mu-ratio", "1.5", "--K-over-mu", "1.1"], ["does not wrinkle", "--K-over-mu to 2 or more"]),
    (["--mu-ratio", "1e6", "--depth", "0.5"], ["--depth 0.5", "use a depth of at least"]),
])
def test_theory_says_what_to_change_when_there_is_no_onset(args, words, capsys):
    assert main(["theory", *args]) == 2
    one_error(capsys, *words)
    assert main(["theory", "--mu-ratio", "3", "--K-over-mu", "2", "--depth", "0.1", "--json"]) == 0


@pytest.mark.parametrize("command", ["screen", "fe"])
def test_a_bulk_modulus_the_onset_cannot_handle_is_refused_before_work(command, tmp_path, capsys):
    """material.K_over_mu below 1e-3 (nu < -0.998; the fuzz found 5e-324 ending in a ZeroDivisionError of
    the onset solve, exit 1) is bad input: exit 2, one line naming the key and the allowed range."""
    out = tmp_path / "o"
    assert main([command, "--set", "material.K_over_mu=5e-324", "--set", "material.mu_ratio=418632.77",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "material.K_over_mu" in err[0] and ">= 0.001" in err[0]
    assert not out.exists()


def test_a_substrate_depth_that_overflows_the_onset_solve_is_refused(tmp_path, capsys):
    """geometry.depth = 1.1e-304 (the 10,000-example fuzz found it ending in a traceback: the layer matrices
    overflow and the root finder meets a NaN): exit 2, one stderr line naming the depth and what to use."""
    out = tmp_path / "o"
    assert main(["screen", "--set", "geometry.depth=1.1086258695573804e-304", "--set", "geometry.Ly=30",
                 "--set", 'reduced.cubic="value"', "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "geometry.depth" in err[0] and "depth = inf" in err[0]
    assert not out.exists()
