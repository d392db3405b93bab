"""wrinkletk design (issue 18): bisection, targets, the map on small boxes, argument errors, resume.

Model runs are small (4-6 onset wavelengths a side, one worker); the bisection is tested on a
synthetic verdict (pure Python, no model)."""

from __future__ import annotations

import csv
import json

import pytest

from wrinkletk.design import Request, base_scene, run_design, stretch_limit
from wrinkletk.design import bisect
from wrinkletk.design.targets import get_target
from wrinkletk_cli.main import main

GRID = (0.9, 1.02, 1.1, 1.25, 1.5)


# ------------------------------------------------------------------ bisection (no model)
@pytest.mark.parametrize("lo,hi,tol", [(1.0137, 1.2391, 0.01), (0.951, 1.101, 0.02), (1.2, 1.47, 0.005)])
def test_bisection_finds_known_edges_of_a_synthetic_verdict(lo, hi, tol):
    calls = []

    def verdict(x):
        calls.append(x)
        return lo < x < hi

    known, rounds = bisect.bisect_edges(GRID, verdict, tol)
    w = bisect.main_window(known)
    assert w is not None and w.lower is not None and w.upper is not None
    for edge, true in ((w.lower, lo), (w.upper, hi)):
        assert edge.hi - edge.lo <= tol
        assert edge.lo <= true <= edge.hi
        assert abs(edge.x - true) <= edge.uncertainty <= tol / 2
    assert len(calls) == len(set(calls))  # no point evaluated twice
    assert len(calls) < len(GRID) + 2 * 12  # bisection, not a dense grid


def test_bisection_open_and_empty_windows():
    known, _ = bisect.bisect_edges(GRID, lambda x: x > 1.17, 0.01)
    w = bisect.main_window(known)
    assert w.upper is None and w.lower is not None and abs(w.lower.x - 1.17) <= w.lower.uncertainty
    known, rounds = bisect.bisect_edges(GRID, lambda x: False, 0.01)
    assert bisect.main_window(known) is None and rounds == 0
    # documented limit: a window with no starting grid point inside it is not seen
    known, rounds = bisect.bisect_edges(GRID, lambda x: 1.3 < x < 1.47, 0.01)
    assert bisect.main_window(known) is None and rounds == 0


def test_hexagon_target_thresholds():
    t = get_target("hexagons")
    good = {"pattern": "hexagons", "psi6": 0.95, "defects_per_100": 2.0}
    assert t.hit(good)
    assert not t.hit({**good, "psi6": 0.85})
    assert not t.hit({**good, "defects_per_100": 6.0})
    assert not t.hit({**good, "pattern": "mixed"})
    assert not t.hit({"pattern": "hexagons", "psi6": None, "defects_per_100": None})


def test_stripe_stage_stretch_limit_vanishes_at_onset_and_grows_above():
    base = base_scene()
    assert abs(stretch_limit(base, 10.0, 1.0)) < 1e-9
    s = [stretch_limit(base, 10.0, x) for x in (0.95, 1.05, 1.2)]
    assert s[0] < 0 < s[1] < s[2]


# ------------------------------------------------------------------ the map on small boxes
def test_map_below_onset_flat_and_mu10_at_1_05_hexagons(tmp_path, capsys):
    out = tmp_path / "map"
    rc = main(["design", "--mu", "10", "--protocol", "one-step", "--grid", "0.9,1.05", "--seeds", "1",
               "--wavelengths", "6", "--max-rounds", "0", "--fe-table", "none", "--workers", "1", "--out", str(out),
               "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    rows = {float(r["eps_over_c"]): r for r in csv.DictReader(open(res["csv"])) if r["kind"] == "seed"}
    assert rows[0.9]["pattern"] == "flat" and rows[0.9]["hit"] == "False"
    assert rows[1.05]["pattern"] == "hexagons" and rows[1.05]["hit"] == "True"
    assert float(rows[1.05]["psi6"]) >= 0.9
    spread = [r for r in csv.DictReader(open(res["csv"])) if r["kind"] == "spread"]
    assert len(spread) == 2
    m = res["recommendation"]["materials"][0]["one_step"]
    assert m["found"] and m["lower"]["bracket"] == [0.9, 1.05] and m["upper"]["open"]
    assert (out / "design_map.png").stat().st_size > 1000


@pytest.mark.parametrize("args,words", [
    (["--grid", "1.2,1.1"], ["--grid", "increasing"]),
    (["--mu", "0.5"], ["material.mu_ratio", "0.5"]),
    (["--seeds", "0"], ["--seeds", "0"]),
    (["--set", "loading.eps_p=[0.1]"], ["loading.eps_p", "set by the design map"]),
    (["--set", "reduced.rtol=2"], ["reduced.rtol", "2"]),
    (["--stretch-fractions", "1.5"], ["--stretch-fractions", "1.5", "(0, 1]"]),
    (["--tol", "0.5"], ["--tol", "0.5"]),
    (["--mu", "5:x"], ["--mu", "LO:HI:N"]),
    (["--workers", "-1"], ["--workers"]),
])
def test_argument_errors_exit_2_before_any_work(tmp_path, capsys, args, words):
    out = tmp_path / "new"
    assert main(["design", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("wrinkletk design: error:")
    for w in words:
        assert w in err
    assert not out.exists()


def test_existing_folder_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    assert main(["design", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["design", "--resume", "--out", str(out)]) == 2
    assert "design.json" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"] and (out / "mine.txt").read_text() == "keep"


class Interrupt(Exception):
    pass


def test_resume_of_an_interrupted_map_reruns_nothing_finished(tmp_path):
    req = Request(mu_ratios=(10.0,), protocols=("monotonic",), x_grid=(0.9, 1.05, 1.3), seeds=2,
                  wavelengths=4, tol=0.1)
    base = base_scene()
    out = tmp_path / "map"
    finished = []

    def stop_after_three(r, i, row):
        finished.append((r, i))
        if len(finished) == 3:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_design(req, base, out, workers=1, progress=stop_after_three)
    done = {p: p.stat().st_mtime_ns for p in out.glob("round_*/point_*/summary.json")}
    assert len(done) >= 3
    again = []
    res = run_design(req, base, out, workers=1, resume=True, progress=lambda r, i, row: again.append((r, i)))
    rec = res["recommendation"]
    assert not set(again) & set(finished[:3])
    assert rec["ran_now"] == len(again) == rec["runs"] - 3
    assert all(p.stat().st_mtime_ns == t for p, t in done.items())  # finished runs untouched
    # a resumed finished map runs nothing; another request in the same folder is refused
    assert run_design(req, base, out, workers=1, resume=True)["recommendation"]["ran_now"] == 0
    from wrinkletk.errors import InputError

    with pytest.raises(InputError, match="another request"):
        run_design(Request(mu_ratios=(10.0,), protocols=("monotonic",), x_grid=(0.9, 1.05, 1.3), seeds=3,
                           wavelengths=4, tol=0.1), base, out, workers=1, resume=True)
