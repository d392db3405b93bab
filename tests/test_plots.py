"""Pictures: the analysis figure (FE snapshots, ``analyze --plot``), the snapshot titles and the
phase diagram's axis labels.  Correctness of content only (no pixel comparisons)."""

import numpy as np

from wrinkletk.analysis import analyze
from wrinkletk.analysis.plot import analysis_figure, plot_analysis
from wrinkletk.analysis.synthetic import hexagons
from wrinkletk.plotting import axis_label, phase_diagram, snapshot_title


def _hex():
    w, x, y = hexagons(n1=8, n2=4, wavelength=10.0, px=10.0, noise=0.05, seed=1,
                       windings=[(30.0, 30.0, (1, -1, 0))])
    return analyze(0.1 * w, x, y, periodic=True)


def test_analysis_figure_has_colorbar_title_legend_and_integer_ticks(tmp_path):
    a = _hex()
    fig = analysis_figure(a, title="fe: \u03b5_p = 0.15, stretch_y = 0")
    title = fig._suptitle.get_text()
    assert "fe" in title and a.pattern in title and "rms" in title and "\u03bb" in title
    axes = fig.get_axes()
    assert any(ax.get_label() == "<colorbar>" for ax in axes)
    cbar = [ax for ax in axes if ax.get_label() == "<colorbar>"][0]
    assert "h" in cbar.get_ylabel()
    vor, hist = [ax for ax in axes if ax.get_label() != "<colorbar>"][1:3]
    legend = [t.get_text() for t in vor.get_legend().get_texts()]
    present = sorted({int(s) for s in a.sides[a.counted]})
    assert [int(t.split()[0]) for t in legend] == present  # only the side counts present
    assert all(float(t).is_integer() for t in hist.get_yticks())
    assert list(hist.get_xticks()) == [4, 5, 6, 7, 8]
    path = plot_analysis(a, tmp_path / "a.png", title="x")
    assert path.is_file() and path.stat().st_size > 0


def test_flat_field_gets_the_height_map_only(tmp_path):
    x = np.linspace(0, 12, 24, endpoint=False)
    y = np.linspace(0, 3, 6, endpoint=False)
    a = analyze(1e-4 * np.cos(x)[None, :] * np.ones((6, 1)), x, y, periodic=False)
    fig = analysis_figure(a, title="fe")
    assert a.pattern in fig._suptitle.get_text()
    assert any(ax.get_label() == "<colorbar>" for ax in fig.get_axes())


def test_snapshot_title_names_the_load_and_the_descriptors():
    t = snapshot_title("reduced", 0.08, 0.0, {"pattern": "hexagons", "amplitude_rms": 0.22, "wavelength": 11.2},
                       eps_c=0.04)
    assert "reduced" in t and "0.08" in t and "stretch_y" in t and "hexagons" in t
    assert "rms 0.22 h" in t and "11.2 h" in t and "\u03b5_p/\u03b5_c = 2" in t


def test_phase_diagram_axes_use_physical_symbols(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    rows = [{"mu_ratio": m, "eps_p": e, "pattern": "flat" if e < 0.12 else "hexagons"}
            for m in (5.0, 10.0) for e in (0.1, 0.14)]
    captured = {}
    orig = plt.Figure.savefig

    def grab(self, *a, **k):
        captured["fig"] = self
        return orig(self, *a, **k)

    monkeypatch.setattr(plt.Figure, "savefig", grab)
    path = phase_diagram(rows, tmp_path / "p.png", title="reduced model sweep")
    assert path.is_file()
    ax = captured["fig"].get_axes()[0]
    assert ax.get_xlabel() == axis_label("mu_ratio") and "\\mu" in ax.get_xlabel()
    assert "\\varepsilon_p" in ax.get_ylabel()
    assert axis_label("loading.eps_p") == axis_label("eps_p")
    assert "h" in axis_label("geometry.Lx")


def test_analyze_plot_through_the_cli_draws_the_same_figure(tmp_path, monkeypatch):
    """``wrinkletk analyze FIELD.npz --plot PNG`` draws the analysis figure: the three panels (height
    map with colorbar, Voronoi cells, counts) side by side, titled with the pattern and rms."""
    import matplotlib.image as mpimg

    import wrinkletk.analysis.plot as plot_module
    from wrinkletk.fieldfile import write_field
    from wrinkletk_cli.main import main

    w, x, y = hexagons(n1=8, n2=4, wavelength=10.0, px=10.0, noise=0.05, seed=1,
                       windings=[(30.0, 30.0, (1, -1, 0))])
    a = analyze(0.1 * w, x, y, periodic=True)
    field = write_field(tmp_path / "f.npz", x, y, 0.1 * w, True, 0.1)
    seen = []
    real = plot_module.analysis_figure

    def spy(an, title=""):
        fig = real(an, title)
        seen.append(fig)
        return fig

    monkeypatch.setattr(plot_module, "analysis_figure", spy)
    png = tmp_path / "a.png"
    assert main(["analyze", str(field), "--plot", str(png)]) == 0
    img = mpimg.imread(png)
    assert img.shape[1] > 2 * img.shape[0]  # three panels in a row for this square box
    assert len(seen) == 1 and "rms" in seen[0]._suptitle.get_text()
    assert a.pattern in seen[0]._suptitle.get_text()
