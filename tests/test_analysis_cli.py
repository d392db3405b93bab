"""`wrinkletk analyze FIELD.npz [--json] [--plot PNG]`."""

import json
import subprocess
import sys

import numpy as np
import pytest

from wrinkletk.analysis import save_field, synthetic as S
from wrinkletk_cli.main import main

DESIGN_KEYS = {"pattern", "wavelength", "counts", "defects", "psi6", "n_cells", "polarity", "spectrum"}


@pytest.fixture(scope="module")
def hexfile(tmp_path_factory):
    lam = 10.0
    a = 2 * lam / np.sqrt(3)
    wind = [(80.0, 90.0, (1, -1, 0)), (80.0 + 3 * a, 90.0 + a, (-1, 1, 0))]
    w, x, y = S.hexagons(24, 14, lam, sign=-1, windings=wind, noise=0.1)
    p = tmp_path_factory.mktemp("f") / "hex.npz"
    save_field(p, x, y, w, True, 0.08, von_mises=np.abs(w), meta={"model": "synthetic"})
    return p


def test_json(hexfile, capsys):
    assert main(["analyze", str(hexfile), "--json"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out)  # exactly one JSON object on stdout
    assert DESIGN_KEYS <= set(d)
    assert d["pattern"] == "hexagons" and d["polarity"] == "dimples"
    assert set(d["counts"]) == {"4", "5", "6", "7", "8"}
    assert (d["counts"]["5"], d["counts"]["7"], d["defects"]) == (2, 2, 4)
    assert d["n_cells"] == sum(d["counts"].values())
    assert d["wavelength"] == pytest.approx(10.0, rel=0.01)
    assert 0.95 < d["psi6"] <= 1.0
    assert d["spectrum"][0]["wavelength"] == pytest.approx(10.0, rel=0.01)
    assert "sites" not in d


def test_json_sites_and_stress_field(hexfile, capsys):
    assert main(["analyze", str(hexfile), "--json", "--sites", "--field", "von_mises",
                 "--polarity", "bumps"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["field"] == "von_mises" and d["polarity"] == "bumps"
    assert len(d["sites"]) == d["n_sites"]
    assert sum(c["size"] for c in d["defect_clusters"]) == d["defects"]


def test_summary_and_plot(hexfile, tmp_path, capsys):
    png = tmp_path / "map.png"
    assert main(["analyze", str(hexfile), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "hexagons" in out and "5:2" in out and "7:2" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_bounded_plot(tmp_path):
    w, x, y = S.hexagons(10.0, box=(150.0, 120.0))
    p = tmp_path / "b.npz"
    save_field(p, x, y, w, False, 0.05)
    png = tmp_path / "b.png"
    assert main(["analyze", str(p), "--plot", str(png)]) == 0
    assert png.stat().st_size > 20_000


@pytest.mark.parametrize("argv,msg", [
    (["--polarity", "up"], "--polarity: 'up'"),
    (["--field", "stress"], "--field: 'stress'"),
    (["--plot", "/nonexistent/dir/x.png"], "--plot: folder"),
])
def test_bad_options_exit_2(hexfile, capsys, argv, msg):
    assert main(["analyze", str(hexfile)] + argv) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1


def test_bad_file_exit_2_no_traceback(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, x=np.arange(8.0), y=np.arange(8.0), w=np.zeros(8), periodic=True, eps_p=0.1)
    r = subprocess.run([sys.executable, "-m", "wrinkletk_cli.main", "analyze", str(p), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stdout == ""
    assert "w: shape (8,)" in r.stderr and "Traceback" not in r.stderr
