"""Scene files: defaults, round trip, overrides, validation of every key."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from wrinkletk.scene import SCHEMA, Scene, SceneError, check_key, parse_override


def test_defaults_are_complete_and_valid():
    s = Scene.default()
    for sec, (_, keys) in SCHEMA.items():
        for k, spec in keys.items():
            assert s.get(f"{sec}.{k}") == spec.default
    assert s.material.mu_ratio == 10.0
    assert math.isinf(s.geometry.depth)


def test_defaults_toml_loads_back_unchanged(tmp_path):
    text = Scene.default().to_toml()
    p = tmp_path / "d.toml"
    p.write_text(text)
    assert Scene.load(p).data == Scene.default().data
    # every key appears with a comment
    for sec, (_, keys) in SCHEMA.items():
        assert f"[{sec}]" in text
        for k in keys:
            assert any(line.startswith(f"{k} = ") and "#" in line for line in text.splitlines())


def test_round_trip_of_a_modified_scene(tmp_path):
    s = Scene.default().with_overrides(["geometry.Lx=800", "geometry.depth=250.5", "loading.eps_p=[0.05, 0.1]",
                                        "loading.protocol=sequential", "loading.stretch_y=0.1",
                                        "material.energy_per=reference", "output.vtu=true"])
    p = tmp_path / "s.toml"
    p.write_text(s.to_toml(comments=False))
    assert Scene.load(p).data == s.data
    assert s.geometry.Lx == 800.0 and isinstance(s.geometry.Lx, float)
    assert s.loading.eps_p == [0.05, 0.1]


@pytest.mark.parametrize("text,value", [
    ("material.mu_ratio=100", 100.0),
    ("geometry.depth=inf", math.inf),
    ("loading.eps_p=0.1", [0.1]),
    ("loading.eps_p=[0.08, 0.1]", [0.08, 0.1]),
    ("fe.element=hex8", "hex8"),
    ('fe.element="hex8"', "hex8"),
    ("output.plots=false", False),
    ("imperfection.seed=7", 7),
])
def test_override_type_conversion(text, value):
    s = Scene.default().with_overrides([text])
    assert s.get(text.split("=")[0]) == value


@pytest.mark.parametrize("override,needle", [
    ("material.mu_ratoi=3", "did you mean 'material.mu_ratio'"),
    ("materail.mu_ratio=3", "did you mean 'material.mu_ratio'"),
    ("material.mu_ratio=0.5", "material.mu_ratio = 0.5: out of range"),
    ("material.mu_ratio=abc", "must be a number"),
    ("material.mu_ratio=inf", "infinite values are not allowed"),
    ("material.mu_ratio=nan", "nan"),
    ("material.energy_per=expandd", "did you mean 'expanded'"),
    ("geometry.depth=-1", "geometry.depth = -1: out of range (allowed: > 0.0 or inf)"),
    ("geometry.h=2", "must be 1.0"),
    ("loading.eps_p=[0.1, 0.05]", "strictly increasing"),
    ("loading.eps_p=[]", "at least one value"),
    ("loading.eps_p=[0.1, -0.2]", "element -0.2"),
    ("imperfection.seed=1.5", "must be an integer"),
    ("output.plots=1", "true or false"),
    ("loading.protocol=sequential", "stretch_y"),
    ("loading.stretch_y=0.1", "only used by protocol"),
    ("nosection", "expected section.key=value"),
])
def test_bad_values_name_key_value_and_allowed(override, needle):
    with pytest.raises(SceneError) as exc:
        Scene.default().with_overrides([override])
    msg = str(exc.value)
    assert needle in msg
    assert "\n" not in msg


def test_unknown_key_in_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[geometry]\nLX = 100\n")
    with pytest.raises(SceneError, match="unknown key 'geometry.LX' \\(did you mean 'geometry.Lx'\\?\\)"):
        Scene.load(p)
    p.write_text("[geometry\nLx = 1")
    with pytest.raises(SceneError, match="not valid TOML"):
        Scene.load(p)
    with pytest.raises(SceneError, match="does not exist"):
        Scene.load(tmp_path / "missing.toml")
    p.write_text("geometry = 3\n")
    with pytest.raises(SceneError, match="must be a table"):
        Scene.load(p)


def test_scene_is_immutable():
    s = Scene.default()
    with pytest.raises(AttributeError):
        s.material.mu_ratio = 3
    with pytest.raises(AttributeError, match="did you mean 'mu_ratio'"):
        s.material.mu_ratoi


def test_parse_override_bare_word_is_string():
    assert parse_override("fe.element=hex20") == ("fe", "element", "hex20")
    assert parse_override("a.b=[1, 2]") == ("a", "b", [1, 2])


@settings(max_examples=50, deadline=None)
@given(mu=st.floats(1.0, 1e6, exclude_min=True), amp=st.floats(0.0, 1.0), seed=st.integers(0, 2**32 - 1),
       eps=st.lists(st.floats(1e-6, 1.0), min_size=1, max_size=5, unique=True))
def test_any_valid_scene_round_trips(tmp_path_factory, mu, amp, seed, eps):
    s = Scene.default().replace(material__mu_ratio=mu, imperfection__amplitude=amp, imperfection__seed=seed,
                                loading__eps_p=sorted(eps))
    p = tmp_path_factory.mktemp("rt") / "s.toml"
    p.write_text(s.to_toml())
    assert Scene.load(p).data == s.data


def test_check_key():
    assert check_key("geometry.depth", math.inf) == math.inf
    with pytest.raises(SceneError, match="did you mean"):
        check_key("geometry.dept", 1.0)


def test_example_scene_is_the_hexagon_cell_pair_it_says():
    """examples/scene_small.toml (README 'A typical session'): valid, Lx = 2 lambda_c / sqrt 3,
    Ly = 2 lambda_c at its depth, eps_p = 1.1 eps_c (to the 4 digits written in the file)."""
    from pathlib import Path

    from wrinkletk import theory

    sc = Scene.load(Path(__file__).resolve().parents[1] / "examples" / "scene_small.toml")
    on = theory.onset_for_scene(sc)
    assert sc.fe.boundary == "periodic"
    assert sc.geometry.Lx == pytest.approx(2 * on.wavelength / math.sqrt(3), rel=1e-3)
    assert sc.geometry.Ly == pytest.approx(2 * on.wavelength, rel=1e-3)
    assert sc.loading.eps_p[-1] / on.eps_c == pytest.approx(1.1, rel=1e-3)


def test_a_scene_section_back_at_todays_defaults():
    """Scene.with_section_defaults: the stored reduced section of an FE run replaced by today's
    defaults, the other sections kept; an unknown section is a SceneError naming it."""
    from wrinkletk.scene import Scene, SceneError

    d = Scene.default().to_dict()
    old = Scene.from_dict({**d, "reduced": {**d["reduced"], "rtol": 1e-7},
                           "material": {**d["material"], "mu_ratio": 7.0}})
    new = old.with_section_defaults("reduced")
    assert new.reduced.rtol == Scene.default().reduced.rtol and new.material.mu_ratio == 7.0
    with pytest.raises(SceneError, match="reducd"):
        old.with_section_defaults("reducd")
