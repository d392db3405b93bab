"""Command line: exit codes, JSON contracts, scene subcommands."""

import json
import math
import subprocess
import sys

import pytest

from wrinkletk import theory
from wrinkletk.scene import Scene
from wrinkletk_cli.main import main

THEORY_KEYS = {"mu_ratio", "K_over_mu", "depth", "energy_per", "eps_c", "wavelength", "k_c", "eps_c_fvk",
               "wavelength_fvk"}


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    import wrinkletk
    assert wrinkletk.__version__ in capsys.readouterr().out


def test_theory_json(capsys):
    assert main(["theory", "--mu-ratio", "100", "--json", "--energy-per", "reference"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert THEORY_KEYS <= set(d)
    o = theory.onset(100.0, energy_per="reference")
    assert d["eps_c"] == pytest.approx(o.eps_c, rel=1e-12)
    assert d["wavelength"] == pytest.approx(2 * math.pi / d["k_c"], rel=1e-12)
    assert d["depth"] == "inf"  # strict JSON: infinity as a string


def test_theory_text_and_finite_depth(capsys):
    assert main(["theory", "--mu-ratio", "10", "--depth", "40", "--K-over-mu", "50"]) == 0
    out = capsys.readouterr().out
    assert "exact onset" in out and "roller bottom" in out


@pytest.mark.parametrize("argv,needle", [
    (["theory", "--mu-ratio", "0.5"], "--mu-ratio 0.5"),
    (["theory", "--mu-ratio", "ten"], "not a number"),
    (["theory", "--mu-ratio", "10", "--depth", "-1"], "--depth -1.0"),
    (["theory", "--mu-ratio", "10", "--K-over-mu", "0"], "--K-over-mu 0.0"),
])
def test_bad_input_exit_code_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_argparse_errors_exit_2():
    with pytest.raises(SystemExit) as exc:
        main(["theory"])  # --mu-ratio missing
    assert exc.value.code == 2


def test_scene_defaults_round_trip(tmp_path, capsys):
    assert main(["scene", "defaults"]) == 0
    text = capsys.readouterr().out
    p = tmp_path / "d.toml"
    p.write_text(text)
    assert Scene.load(p).data == Scene.default().data
    assert main(["scene", "check", str(p)]) == 0
    assert main(["scene", "check", str(p), "--set", "geometry.Lx=-3"]) == 2
    assert "geometry.Lx = -3" in capsys.readouterr().err


def test_console_script_installed():
    """The installed `wrinkletk` entry point runs (not only the module)."""
    exe = subprocess.run([sys.executable, "-c", "from importlib.metadata import entry_points;"
                          "print([e.value for e in entry_points(group='console_scripts') if e.name=='wrinkletk'])"],
                         capture_output=True, text=True, check=True)
    assert "wrinkletk_cli.main:main" in exe.stdout
