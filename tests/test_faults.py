"""Faults and bad input through the real CLI (a fast subset of validation/faults.py), and the harness
itself: it must see a changed file, a half-written file and a leftover temporary file."""

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("faults", Path(__file__).resolve().parent.parent / "validation" / "faults.py")
faults = importlib.util.module_from_spec(_spec)
sys.modules["faults"] = faults
_spec.loader.exec_module(faults)

FAST = ["unknown_key_set", "unknown_key_file", "wrong_type_string", "out_of_range_mu", "malformed_toml",
        "npz_truncated", "npz_wrong_shape", "npz_nan", "npz_missing_key", "fe_out_not_empty",
        "sweep_out_not_empty", "npz_empty", "screen_out_is_file"]


@pytest.mark.parametrize("name", FAST)
def test_case(name, tmp_path):
    (o,) = faults.run_cases({name}, scratch=tmp_path, progress=False)
    if name in faults.KNOWN:
        # a known bug: must still fail here; when it is fixed, move the case out of KNOWN
        assert not o.passed, f"{name} now passes: remove it from faults.KNOWN"
        return
    assert o.passed, (o.rc, o.message, o.files_note, o.extra_note, o.stderr[-800:])


def test_harness_detects_damage(tmp_path):
    faults.good_field(tmp_path / "a.npz")
    (tmp_path / "b.json").write_text('{"x": 1}')
    before = faults.snapshot(tmp_path)
    assert faults.check_files(before, tmp_path) == (True, "intact")
    (tmp_path / "b.json").write_text('{"x": 2}')
    ok, note = faults.check_files(before, tmp_path)
    assert not ok and "b.json changed" in note
    before = faults.snapshot(tmp_path)
    b = (tmp_path / "a.npz").read_bytes()
    (tmp_path / "c.npz").write_bytes(b[: len(b) // 2])
    (tmp_path / ".summary.json.tmp123").write_text("{")
    ok, note = faults.check_files(before, tmp_path)
    assert not ok and "c.npz incomplete" in note and "temp file left" in note


def test_judge_requires_one_clean_line():
    class R:
        returncode, stderr = 2, "wrinkletk screen: error: x = 1: out of range\n"
    o = faults.Outcome("x", "g", "", (2,))
    faults.judge(o, R)
    assert o.clean
    R.stderr = "Traceback (most recent call last):\n  ...\nValueError: boom\n"
    faults.judge(o, R)
    assert not o.clean and o.message.startswith("TRACEBACK")
    R.returncode, R.stderr = 1, "wrinkletk screen: error: x\n"
    faults.judge(o, R)
    assert not o.clean  # exit 1 where 2 was expected
