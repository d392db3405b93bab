"""The one writer of both models (wrinkletk.results): snapshots one at a time, then the summary."""

import json

import numpy as np
from wrinkletk.fieldfile import load_field, read_field
from wrinkletk.fileio import dumps
from wrinkletk.results import (Layout, Result, Snapshot, plot_height, snapshot_stem, write_result, write_snapshot,
                               write_summary)


def _snap(eps, sy=0.0):
    x = np.arange(16) * 0.5
    X, Y = np.meshgrid(x, x)
    return Snapshot(eps_p=eps, stretch_y=sy, x=x, y=x, w=0.1 * np.cos(2 * np.pi * X / 4.0), energy=-1.0,
                    info={"steps": 3})


def test_incremental_writes_equal_the_one_shot_writer(tmp_path):
    scene = {"loading": {"eps_p": [0.05, 0.06]}}
    a = Result(model="reduced", scene=scene, snapshots=[_snap(0.05), _snap(0.06, 0.1)], info={"C3": 1.0})
    write_result(a, tmp_path / "a", plots=False)
    b = Result(model="reduced", scene=scene, info={"C3": 1.0})
    meta = {"model": "reduced", "scene": scene, "C3": 1.0}
    for i, s in enumerate([_snap(0.05), _snap(0.06, 0.1)]):  # as the FE run does, one snapshot at a time
        b.snapshots.append(write_snapshot(tmp_path / "b", i, s, "reduced", meta, plots=False))
    write_summary(b, tmp_path / "b")
    sa = json.loads((tmp_path / "a" / "summary.json").read_text())
    sb = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert [p.replace("/a/", "/b/") for p in sa["files"]] == sb["files"]
    assert sa["files"][-1].endswith("summary.json") and len(sa["files"]) == 3
    assert sa["snapshots"][1]["field"].endswith(snapshot_stem(1, a.snapshots[1]) + ".npz")
    fa, fb = read_field(sa["snapshots"][1]["field"]), read_field(sb["snapshots"][1]["field"])
    assert fa["meta"] == fb["meta"] and fa["meta"]["stretch_y"] == 0.1 and fa["meta"]["C3"] == 1.0
    assert np.array_equal(fa["w"], fb["w"])


def test_layout_names_files_relative_and_records_round_trip(tmp_path):
    lay = Layout(stem=lambda i, s: f"snapshot_{i:03d}", plot=plot_height, relative=True)
    r = Result(model="fe", scene={}, files=["history.csv"])
    s = write_snapshot(tmp_path, 0, _snap(0.05), "fe", {"model": "fe"}, lay, plots=True)
    s.t = 0.05
    r.snapshots.append(s)
    write_summary(r, tmp_path, lay)
    assert r.files == ["snapshot_000.npz", "snapshot_000.png", "history.csv", "summary.json"]
    assert load_field(tmp_path / s.field_path).meta["model"] == "fe"
    rec = json.loads(dumps(s.record()))  # as stored in a checkpoint
    back = Snapshot.from_record(rec)
    assert json.loads(dumps(back.to_dict())) == {k: v for k, v in rec.items() if k not in ("t", "files")}
    assert back.t == 0.05 and back.files == s.files and back.w is None
