"""Side-by-side FE benchmark: the same Fig. 4-like run with a baseline commit's code and with this tree's.

Runs ``validation/bench_fe_fig4.py`` twice, one after the other (or both at once with
``--parallel``, one process each), with the same arguments: from a
detached git worktree of ``--baseline`` (default 0070cb6, the solver before the line smoother:
Chebyshev of nodal blocks, fixed SA coarse cycle, multi-threaded BLAS) and from a detached worktree
of ``--candidate`` (default HEAD: this tree's last commit, so that edits made while a long run goes
on do not reach it), each imported through PYTHONPATH, in the order ``--order`` (``new-first``
gives this tree's figure first on a run that may not finish).  ``--new-args`` are passed to the
candidate only (options the baseline does not have, or this tree's recommended settings; the
table says which).  Both use the same Python environment.  Merges the two
rows into ``bench_side_by_side_<tag>.csv`` / ``.md`` / ``.png`` (wall and CPU seconds, Newton,
relaxation and Krylov iterations, peak memory, the snapshot's pattern, psi6 and amplitude, which
must agree) in ``--report``.  Timings on a shared machine are upper bounds; the load average at
start and end of each run is in the table.

    python validation/bench_fe_side_by_side.py --tag L20e6 -- --L 20 --epw 6 --max-increment 0.2 --eps 0.13
    python validation/bench_fe_side_by_side.py --tag L60e6 --order new-first --new-args=--modified-newton \
        -- --L 60 --epw 6 --max-increment 0.2 --eps 0.13
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worktree(commit: str, path: Path) -> Path:
    """A detached git worktree of ``commit`` at ``path`` (made once); ``worktree.last`` is the short hash."""
    worktree.last = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", commit], check=True,
                                   capture_output=True, text=True).stdout.strip()
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), worktree.last], check=True)
    return path


def start_bench(code_root: Path, bench_args: list[str], out: Path, report: Path, tag: str, log: Path):
    """The bench_fe_fig4.py process of one code tree (its output in ``log``)."""
    env = dict(os.environ, PYTHONPATH=str(code_root), NUMBA_NUM_THREADS=os.environ.get("NUMBA_NUM_THREADS", "1"),
               MPLBACKEND="Agg")
    cmd = [sys.executable, str(code_root / "validation" / "bench_fe_fig4.py"), *bench_args, "--out", str(out),
           "--overwrite", "--report", str(report), "--tag", tag]
    return subprocess.Popen(cmd, cwd=code_root, env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def read_bench(report: Path, tag: str) -> dict:
    """The benchmark row of one finished run, with its snapshots in one column."""
    row = next(csv.DictReader(open(report / f"bench_fe_fig4_{tag}.csv")))
    snap = list(csv.DictReader(open(report / f"bench_fe_fig4_{tag}_snapshots.csv")))
    row["snapshots"] = "; ".join(f"{s['eps_p']}: {s['pattern']} psi6 {s['psi6'] or 'n/a'} ptp {s['amplitude_ptp']}"
                                 for s in snap)
    return row


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    keys = ["wall_s", "cpu_s_this_process", "krylov_iterations", "peak_rss_GiB"]
    fig, axes = plt.subplots(1, len(keys), figsize=(11, 3))
    for ax, k in zip(axes, keys):
        ax.bar([r["code"] for r in rows], [float(r[k]) for r in rows], color=["0.6", "C0"][: len(rows)])
        ax.set_title(k, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="0070cb6", help="git commit of the code to compare with")
    ap.add_argument("--tag", required=True)
    ap.add_argument("--report", default="validation/report/fe")
    ap.add_argument("--candidate", default="HEAD", help="git commit of this tree's code (default: the last commit)")
    ap.add_argument("--new-args", default="", help="extra bench_fe_fig4.py arguments for the candidate only")
    ap.add_argument("--order", default="baseline-first", choices=["baseline-first", "new-first"])
    ap.add_argument("--parallel", action="store_true", help="run both at once (one process each; for a 2-core "
                    "machine, where one after the other would not fit in the time)")
    ap.add_argument("--work", default=None, help="folder for the run outputs (default: a temporary one)")
    ap.add_argument("bench_args", nargs=argparse.REMAINDER, help="arguments of bench_fe_fig4.py after --")
    a = ap.parse_args(argv)
    bench = [x for x in a.bench_args if x != "--"]
    report = Path(a.report).resolve()
    report.mkdir(parents=True, exist_ok=True)
    work = Path(a.work or tempfile.mkdtemp(prefix="wtk_sbs_")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    base = worktree(a.baseline, work / "baseline_tree")
    new = worktree(a.candidate, work / "candidate_tree")
    cand = worktree.last
    extra = a.new_args.split()
    runs = [("baseline " + a.baseline, base, "base", []), (f"this tree {cand} {a.new_args}".strip(), new, "new", extra)]
    if a.order == "new-first":
        runs.reverse()
    def launch(root, which, more):
        t = f"{a.tag}_{which}"
        return start_bench(root, bench + more, work / t, work, t, work / f"{t}.log")

    # --parallel: both at once, one process each (the same machine state for both); else each when its turn comes
    procs = [launch(root, which, more) for _, root, which, more in runs] if a.parallel else [None] * len(runs)
    rows = []
    for (code, root, which, more), proc in zip(runs, procs):
        t = f"{a.tag}_{which}"
        if (proc or launch(root, which, more)).wait() != 0:
            raise SystemExit(f"{code}: bench_fe_fig4.py failed (log {work / (t + '.log')})")
        rows.append({"code": code} | read_bench(work, t))
        print(rows[-1], flush=True)
        write_report(rows, report, a, bench)
    for tree in (base, new):
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
    return 0


def write_report(rows: list[dict], report: Path, a, bench: list[str]) -> None:
    """CSV / md / PNG of the rows so far (rewritten after each run: a killed benchmark keeps the first)."""
    keys = ["code", "dof", "wall_s", "cpu_s_this_process", "increments", "newton_iterations", "relax_steps",
            "krylov_iterations", "solver_setups", "peak_rss_GiB", "load_avg_start", "load_avg_end", "snapshots"]
    with open(report / f"bench_side_by_side_{a.tag}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    md = [f"# Side by side: bench_fe_fig4 {' '.join(bench)}", "",
          f"Command: `python validation/bench_fe_side_by_side.py --tag {a.tag} --order {a.order}"
          + (" --parallel" if a.parallel else "") + (f" --new-args={a.new_args}" if a.new_args else "")
          + f" -- {' '.join(bench)}` (baseline {a.baseline}; both runs in one invocation, "
          + ("at the same time" if a.parallel else "one after the other") + f", on {os.cpu_count()} cores).", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r.get(k, "")) for k in keys) + " |" for r in rows]
    (report / f"bench_side_by_side_{a.tag}.md").write_text("\n".join(md) + "\n")
    plot(rows, report / f"bench_side_by_side_{a.tag}.png")


if __name__ == "__main__":
    sys.exit(main())
