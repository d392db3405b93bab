"""Property-based fuzz of the face (a small example count; validation/fuzz_face.py runs 10,000): scenes
drawn from the scene schema through ``scene check`` and a capped ``screen`` exit 0 or 2 (1 only with a
solver reason), never with a traceback, never with a NaN in an output."""

import importlib.util
import sys
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, given, seed, settings

_spec = importlib.util.spec_from_file_location(
    "fuzz_face", Path(__file__).resolve().parent.parent / "validation" / "fuzz_face.py")
fuzz_face = importlib.util.module_from_spec(_spec)
sys.modules["fuzz_face"] = fuzz_face
_spec.loader.exec_module(fuzz_face)


@seed(17)
@settings(max_examples=18, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(fuzz_face.scene_texts())
def test_scene_check_and_a_capped_screen_exit_cleanly_without_nan(text):
    assert fuzz_face.run_example(text, Counter()) is None, text


@seed(18)
@settings(max_examples=60, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(fuzz_face.scene_texts())
def test_scene_check_alone_exits_0_or_2(text):
    counts = Counter()
    assert fuzz_face.run_example(text, counts, screen=False) is None, text
    assert counts["check_exit_0"] + counts["check_exit_2"] == 1


def test_the_known_cases_stay_clean():
    """Scenes the fuzz found breaking the property once (a denormal depth: singular layer matrices; a
    denormal side: a zero grid spacing), and a box of 1e300 h."""
    for text in ["[geometry]\ndepth = 5e-324\nLx = 11.0\nLy = 11.0\n", "[geometry]\nLx = 5e-324\n",
                 "[geometry]\nLx = 1e300\nLy = 1e300\n"]:
        assert fuzz_face.run_example(text, Counter()) is None, text
