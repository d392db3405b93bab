"""``wrinkletk bench assembly`` command: figures, files, exit codes (no timing asserted)."""

import csv
import json

from wrinkletk_cli.main import main


def test_bench_assembly_json_and_files(tmp_path, capsys):
    rc = main(["bench", "assembly", "--elements", "40", "--repeats", "1", "--rules", "hex8,hex20",
               "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["results"]
    assert [r["element"] for r in rows] == ["hex8", "hex20"]
    for r in rows:
        assert r["finite"] and r["elements"] > 0 and r["dof"] > 0
        assert r["tangent_dof_per_s"] > 0 and r["tangent_us_per_element"] > 0
        assert r["quadrature_points"] == (8 if r["element"] == "hex8" else 27)
    with open(tmp_path / "bench_assembly.csv") as f:
        assert len(list(csv.DictReader(f))) == 2


def test_bench_unavailable_targets_are_input_errors(capsys):
    assert main(["bench", "fe"]) == 2
    assert "not implemented" in capsys.readouterr().err
    assert main(["bench", "assembly", "--rules", "tet4"]) == 2
    assert main(["bench", "nothing"]) == 2
