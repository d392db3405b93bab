"""Side-by-side FE benchmark of one scene: a baseline commit's code and this tree's, in one invocation.

The scene is the default scene with ``--set`` overrides (default: the issue's "default cell", the
2-wavelength periodic box at mu 10 to 0.95 and 1.08 eps_c, nothing else set), run as a user runs it
(``FEModel(scene).run(out)``, the library call behind ``wrinkletk fe``) from a detached git worktree
of ``--baseline`` and of ``--candidate`` (default HEAD), each imported through PYTHONPATH in its own
process, one after the other (``--parallel``: both at once).  Per run: wall and CPU seconds of the
process (Numba compilation included: both trees compile their kernels afresh, unless ``--warm``
runs each once before), peak RSS, the run's
Newton, relaxation and Krylov iterations and set-ups (summary.json) and the snapshots' pattern and
amplitudes, which must agree.  Writes bench_cell_<tag>.csv / .md / .png into ``--report``.

    python validation/bench_fe_cell_side_by_side.py --tag default_cell --baseline 19a19c9
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_fe_side_by_side import ROOT, plot, worktree

CELL = ["geometry.Lx=22.3613", "geometry.Ly=22.3613", 'fe.boundary="periodic"', "loading.eps_p=[0.07276, 0.08272]"]

DRIVER = """
import json, os, resource, sys, time
from wrinkletk.scene import Scene
from wrinkletk.fe.model import FEModel
t0 = time.perf_counter()
load0 = round(os.getloadavg()[0], 2)
s = FEModel(Scene.default().with_overrides(json.loads(sys.argv[1])), progress=lambda m: None).run(sys.argv[2])
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": round(time.perf_counter() - t0, 1), "cpu_s": round(ru.ru_utime + ru.ru_stime, 1),
                  "peak_rss_GiB": round(ru.ru_maxrss / 2**20, 2), "load_start": load0,
                  "load_end": round(os.getloadavg()[0], 2)}))
"""

KEYS = ["code", "dof", "wall_s", "cpu_s", "increments", "newton_iterations", "relax_steps", "krylov_iterations",
        "solver_setups", "peak_rss_GiB", "load_start", "load_end", "snapshots"]


def start(tree: Path, overrides: list[str], out: Path, log: Path):
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS=os.environ.get("NUMBA_NUM_THREADS", "1"),
               MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-c", DRIVER, json.dumps(overrides), str(out)], cwd=tree, env=env,
                            stdout=subprocess.PIPE, stderr=open(log, "w"), text=True)


def finish(code: str, proc, out: Path) -> dict:
    stdout, _ = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"{code}: the run failed (exit {proc.returncode}); see its log in {out.parent}")
    row = {"code": code} | json.loads(stdout.strip().splitlines()[-1])
    s = json.loads((out / "summary.json").read_text())
    row |= {k: s.get(k) for k in KEYS if k in s}
    row["dof"] = s["mesh"]["dof"]
    row["snapshots"] = "; ".join(f"{x['eps_p']:g}: {x['pattern']} rms {x['amplitude_rms']:.6g} ptp {x['amplitude_ptp']:.6g}"
                                 for x in s["snapshots"])
    return row


def write_report(rows: list[dict], report: Path, tag: str, command: str) -> None:
    with open(report / f"bench_cell_{tag}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=KEYS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    md = [f"# Side by side: one FE scene, {tag}", "", f"Command: `{command}`", "",
          "| " + " | ".join(KEYS) + " |", "|" + "---|" * len(KEYS)]
    md += ["| " + " | ".join(str(r.get(k, "")) for k in KEYS) + " |" for r in rows]
    (report / f"bench_cell_{tag}.md").write_text("\n".join(md) + "\n")
    plot([dict(r, cpu_s_this_process=r["cpu_s"]) for r in rows], report / f"bench_cell_{tag}.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="19a19c9", help="git commit of the code to compare with")
    ap.add_argument("--candidate", default="HEAD")
    ap.add_argument("--tag", required=True)
    ap.add_argument("--set", dest="overrides", action="append", default=None, metavar="KEY=VALUE",
                    help="scene overrides (default: the 2-wavelength periodic cell at mu 10, 0.95 and 1.08 eps_c)")
    ap.add_argument("--parallel", action="store_true")
    ap.add_argument("--warm", action="store_true",
                    help="run each tree once untimed first, so that the timed runs load Numba's cache (a user's "
                         "second run) instead of compiling (the first run after an install)")
    ap.add_argument("--report", default="validation/report/fe")
    a = ap.parse_args(argv)
    overrides = a.overrides if a.overrides is not None else CELL
    report = Path(a.report).resolve()
    report.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="wtk_cell_"))
    base = worktree(a.baseline, work / "base")
    new = worktree(a.candidate, work / "new")  # worktree.last: the candidate's short hash
    trees = [(f"baseline {a.baseline}", base, "base"), (f"this tree {worktree.last}", new, "new")]
    command = "python validation/bench_fe_cell_side_by_side.py " + " ".join(sys.argv[1:] if argv is None else argv)
    def launch(tree, w):
        return start(tree, overrides, work / f"out_{w}", work / f"{w}.log")

    for _, tree, w in trees if a.warm else ():
        finish(f"warm-up {w}", launch(tree, f"warm_{w}"), work / f"out_warm_{w}")
    procs = [launch(tree, w) for _, tree, w in trees] if a.parallel else [None] * len(trees)
    rows = []
    for (code, tree, w), proc in zip(trees, procs):
        rows.append(finish(code, proc or launch(tree, w), work / f"out_{w}"))
        print(rows[-1], flush=True)
        write_report(rows, report, a.tag, command)
    for _, tree, _ in trees:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
