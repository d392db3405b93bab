"""`wrinkletk validate`: runs a suite, writes the index, reports failures, protects foreign folders."""

import json

from wrinkletk_cli.main import main


def make_suite(folder, fail=False):
    folder.mkdir()
    (folder / "ok.py").write_text(
        "import sys, pathlib\nout = pathlib.Path(sys.argv[sys.argv.index('--out') + 1])\n"
        "out.mkdir(parents=True, exist_ok=True)\n(out / 'r.md').write_text('fine')\nprint('hello')\n")
    (folder / "bad.py").write_text("import sys\nprint('boom')\nsys.exit(3)\n")
    checks = ['[[check]]\nname = "ok"\ntitle = "a passing check"\nscript = "ok.py"\n'
              'quick = ["--out", "{out}/ok"]\n']
    if fail:
        checks.append('[[check]]\nname = "bad"\ntitle = "a failing check"\nscript = "bad.py"\nquick = []\n')
    checks.append('[[check]]\nname = "fullonly"\ntitle = "only in full"\nscript = "bad.py"\nfull = []\n')
    (folder / "suite.toml").write_text("\n".join(checks))


def test_validate_runs_checks_and_writes_index(tmp_path):
    make_suite(tmp_path / "suite")
    out = tmp_path / "report"
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [c["name"] for c in summary["checks"]] == ["ok"]  # full-only check skipped
    assert (out / "ok" / "r.md").read_text() == "fine"
    assert "hello" in (out / "logs" / "ok.log").read_text()
    assert "| ok |" in (out / "README.md").read_text()
    # a second run refreshes its own report
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(out)]) == 0


def test_validate_reports_failures(tmp_path, capsys):
    make_suite(tmp_path / "suite", fail=True)
    out = tmp_path / "report"
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(out)]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert {c["name"]: c["status"] for c in summary["checks"]}["bad"] == "FAILED (exit 3)"
    assert "1/2 checks passed" in capsys.readouterr().err


def test_validate_refuses_foreign_folder_and_bad_suite(tmp_path, capsys):
    make_suite(tmp_path / "suite")
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "precious.txt").write_text("keep")
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(foreign)]) == 2
    assert (foreign / "precious.txt").read_text() == "keep"
    assert "was not written by 'wrinkletk validate'" in capsys.readouterr().err
    assert main(["validate", "--quick", "--suite", str(tmp_path / "nowhere")]) == 2
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--only", "nope"]) == 2


def test_validate_only_keeps_other_results_in_index(tmp_path):
    make_suite(tmp_path / "suite", fail=True)
    out = tmp_path / "report"
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(out)]) == 1
    assert main(["validate", "--quick", "--suite", str(tmp_path / "suite"), "--out", str(out), "--only", "ok"]) == 0
    names = [c["name"] for c in json.loads((out / "summary.json").read_text())["checks"]]
    assert names == ["ok", "bad"]
