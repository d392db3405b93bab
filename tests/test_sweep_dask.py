"""Sweeps on a dask.distributed LocalCluster (worker processes): same rows as the process pool,
a worker killed mid-point is retried / reported and nothing else is lost.  Skipped without Dask."""

import csv
import json

import pytest

distributed = pytest.importorskip("distributed", reason="dask.distributed not installed "
                                  "(pip install 'dask[distributed]'): Dask sweeps not tested")

from fault_injection import DieAt  # noqa: E402
from wrinkletk import sweep  # noqa: E402
from wrinkletk.errors import InputError  # noqa: E402
from wrinkletk.scene import Scene  # noqa: E402
from wrinkletk_cli.main import main  # noqa: E402

SMALL = ["geometry.Lx=30", "geometry.Ly=30", "reduced.points_per_wavelength=8", "loading.eps_p=[0.085]",
         "output.fields=false", "output.plots=false"]
VARY = [("material.mu_ratio", [10.0, 12.0]), ("output.vtu", [False, True])]  # 4 points, 2 of them fail
NOT_COMPARED = {"runtime_s"}


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in NOT_COMPARED} for r in rows]


@pytest.fixture(scope="module")
def cluster_executor():
    """One LocalCluster (2 single-threaded worker processes) for the module."""
    with sweep.dask_executor("local", workers=2) as ex:
        yield ex


def test_local_cluster_gives_the_same_rows_as_the_process_pool(tmp_path, cluster_executor):
    pts = sweep.expand(Scene.default().with_overrides(SMALL), VARY)
    on_dask = sweep.run_sweep(pts, tmp_path / "dask", executor=cluster_executor)
    on_pool = sweep.run_sweep(pts, tmp_path / "pool", workers=1)
    assert [r["status"] for r in on_pool] == ["ok", "error: InputError: output.vtu = true: VTU output is FE "
                                              "only; set output.vtu = false"] * 2
    assert comparable(on_dask) == comparable(on_pool)
    assert on_pool[0]["amplitude_rms"] > 0.01 and on_pool[0]["pattern"] and on_pool[0]["attempts"] == 1
    assert on_pool[1]["attempts"] == 1  # an input error is final: not retried
    for d in ("dask", "pool"):
        with open(tmp_path / d / "sweep.csv") as fh:
            got = list(csv.DictReader(fh))
        assert [r["point"] for r in got] == [f"point_{i:03d}" for i in range(4)]
        assert [r["status"][:6] for r in got] == ["ok", "error:"] * 2


@pytest.mark.parametrize("retries", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_worker_killed_mid_point_is_retried_or_reported_and_the_others_are_present(tmp_path, cluster_executor,
                                                                                   retries):
    """point_001's worker dies once (retried: ok on attempt 2, or reported with retries 0); point_002's
    worker dies every time (reported after 1 + retries attempts); the other points are untouched
    (also those the dead worker held queued or had finished: resubmitted without a charge)."""
    pts = sweep.expand(Scene.default().with_overrides(SMALL), [("material.mu_ratio", [10.0, 11.0, 12.0, 13.0])])
    notes = []
    # the test's point runner kills the worker on kill/point_001 (once) and kill/point_002 (every time)
    rows = sweep.run_sweep(pts, tmp_path / "kill", executor=cluster_executor, retries=retries, notify=notes.append,
                           point_runner=DieAt("kill/point_001:once", "kill/point_002"))
    assert [r["status"] for r in rows][::3] == ["ok", "ok"]
    if retries:
        assert rows[1]["status"] == "ok" and rows[1]["attempts"] == 2
    else:
        assert rows[1]["status"].startswith("error: worker died (KilledWorker") and rows[1]["attempts"] == 1
    assert rows[2]["status"].startswith("error: worker died (KilledWorker") and rows[2]["attempts"] == 1 + retries
    assert rows[2]["amplitude_rms"] is None and rows[0]["amplitude_rms"] > 0.01
    assert [rows[0]["attempts"], rows[3]["attempts"]] == [1, 1]
    assert sum(f"retry 1 of {retries}" in n for n in notes) == 2 * retries
    journal = [json.loads(x) for x in (tmp_path / "kill" / "journal.jsonl").read_text().splitlines()]
    assert sorted(r["point"] for r in journal) == [f"point_{i:03d}" for i in range(4)]


def test_unreachable_scheduler_is_an_input_error():
    with pytest.raises(InputError, match=r"--scheduler 'tcp://127.0.0.1:9': cannot connect .*'local'"):
        with sweep.dask_executor("tcp://127.0.0.1:9", timeout=1):
            pass


@pytest.mark.slow
def test_cli_scheduler_local(tmp_path, capsys):
    """End to end: `wrinkletk sweep --scheduler local` starts its own LocalCluster (a few seconds)."""
    out = tmp_path / "cli"
    args = ["sweep", "--vary", "material.mu_ratio=10,12", "--scheduler", "local", "--workers", "2",
            "--out", str(out), "--json"]
    for kv in SMALL:
        args += ["--set", kv]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["failed"] == 0 and [r["status"] for r in d["points"]] == ["ok", "ok"]
    assert (out / "phase_diagram.png").is_file() and (out / "journal.jsonl").is_file()
