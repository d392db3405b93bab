"""The import rules of docs/architecture.md ("Import rules"), checked on the code by docs/import_graph.py.

The two models never import each other, the analysis never imports a model, the library never
imports or names the command line, and no modules import each other in a circle.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_import_graph():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "docs" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


ig = _load_import_graph()


@pytest.fixture(scope="module")
def graph():
    return ig.build_graph(ROOT)


def _edges_between(graph, src_areas, dst_areas):
    return sorted(f"{a} -> {b}" for a, targets in graph.edges.items() for b in targets
                  if ig.area(a) in src_areas and ig.area(b) in dst_areas)


def test_graph_sees_the_packages(graph):
    # the parser finds both packages and their known imports (guards against an empty graph)
    assert "wrinkletk.fe.model" in graph.files and "wrinkletk_cli.main" in graph.files
    assert "wrinkletk.material" in graph.edges["wrinkletk.fe.elements.kernels"]
    assert ig.area("wrinkletk.theory") == "theory" and ig.area("wrinkletk_cli.cmd_fe") == "cli"


def test_fe_does_not_import_reduced(graph):
    assert _edges_between(graph, {"fe"}, {"reduced"}) == []


def test_reduced_does_not_import_fe(graph):
    assert _edges_between(graph, {"reduced"}, {"fe"}) == []


def test_analysis_does_not_import_a_model(graph):
    assert _edges_between(graph, {"analysis"}, set(ig.MODELS)) == []


def test_library_does_not_import_the_cli(graph):
    lib = {ig.area(m) for m in graph.files} - {"cli"}
    assert _edges_between(graph, lib, {"cli"}) == []


def test_library_does_not_name_the_cli(graph):
    assert sorted(m for m in graph.names_cli if ig.area(m) != "cli") == []


def test_no_import_circle(graph):
    assert ig.cycles(graph) == []


def test_cycle_detection_finds_a_circle(tmp_path):
    # the checker itself: a two-module circle and a fe -> reduced import are reported
    for pkg, files in {"wrinkletk": {"__init__.py": "", "a.py": "from . import b\n", "b.py": "from .a import x\n",
                                     "fe/__init__.py": "", "fe/m.py": "from ..reduced import k\n",
                                     "reduced/__init__.py": "", "reduced/k.py": ""},
                       "cli": {"__init__.py": ""}}.items():
        for name, text in files.items():
            p = tmp_path / pkg / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
    g = ig.build_graph(tmp_path)
    assert ig.cycles(g) == [["wrinkletk.a", "wrinkletk.b"]]
    assert any("wrinkletk.fe.m imports wrinkletk.reduced.k" in v for v in ig.violations(g))
