"""validation/bench_fe_fig4.py refusals (no FE solve: quick): a scene that does not fit, a non-empty --out."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import bench_fe_fig4 as bench  # noqa: E402


def test_refuses_a_scene_that_does_not_fit_before_touching_out(tmp_path, capsys):
    out = tmp_path / "big"
    assert bench.cli(["--L", "400", "--epw", "10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "GiB" in err and "available" in err and "Traceback" not in err
    assert not out.exists()


def test_refuses_a_non_empty_out_without_resume_or_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "checkpoint.npz").write_bytes(b"an hours-long run")
    assert bench.cli(["--L", "10", "--epw", "4", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "checkpoint.npz").read_bytes() == b"an hours-long run"
