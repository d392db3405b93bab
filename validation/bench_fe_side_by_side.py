"""Side-by-side FE benchmark: the same Fig. 4-like run with a baseline commit's code and with this tree's.

Runs ``validation/bench_fe_fig4.py`` twice, one after the other, with the same arguments: first
from a detached git worktree of ``--baseline`` (default 0070cb6, the solver before the line
smoother: Chebyshev of nodal blocks, fixed SA coarse cycle, multi-threaded BLAS), imported
through PYTHONPATH, then from this tree.  Both use the same Python environment.  Merges the two
rows into ``bench_side_by_side_<tag>.csv`` / ``.md`` / ``.png`` (wall and CPU seconds, Newton,
relaxation and Krylov iterations, peak memory, the snapshot's pattern, psi6 and amplitude, which
must agree) in ``--report``.  Timings on a shared machine are upper bounds; the load average at
start and end of each run is in the table.

    python validation/bench_fe_side_by_side.py --tag L20e6 -- --L 20 --epw 6 --max-increment 0.2 --eps 0.13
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


def run_bench(code_root: Path, bench_args: list[str], out: Path, report: Path, tag: str, log: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code_root), NUMBA_NUM_THREADS=os.environ.get("NUMBA_NUM_THREADS", "1"),
               MPLBACKEND="Agg")
    cmd = [sys.executable, str(code_root / "validation" / "bench_fe_fig4.py"), *bench_args, "--out", str(out),
           "--overwrite", "--report", str(report), "--tag", tag]
    with open(log, "w") as fh:
        subprocess.run(cmd, cwd=code_root, env=env, check=True, stdout=fh, stderr=subprocess.STDOUT)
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
    ap.add_argument("--work", default=None, help="folder for the run outputs (default: a temporary one)")
    ap.add_argument("bench_args", nargs=argparse.REMAINDER, help="arguments of bench_fe_fig4.py after --")
    a = ap.parse_args(argv)
    bench = [x for x in a.bench_args if x != "--"]
    report = Path(a.report).resolve()
    report.mkdir(parents=True, exist_ok=True)
    work = Path(a.work or tempfile.mkdtemp(prefix="wtk_sbs_")).resolve()
    work.mkdir(parents=True, exist_ok=True)
    base = work / "baseline_tree"
    if not base.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), a.baseline], check=True)
    rows = []
    for code, root in (("baseline " + a.baseline, base), ("this tree", ROOT)):
        t = f"{a.tag}_{'base' if root == base else 'new'}"
        r = run_bench(root, bench, work / t, work, t, work / f"{t}.log")
        rows.append({"code": code} | r)
        print(rows[-1], flush=True)
    keys = ["code", "dof", "wall_s", "cpu_s_this_process", "increments", "newton_iterations", "relax_steps",
            "krylov_iterations", "solver_setups", "peak_rss_GiB", "load_avg_start", "load_avg_end", "snapshots"]
    with open(report / f"bench_side_by_side_{a.tag}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    md = [f"# Side by side: bench_fe_fig4 {' '.join(bench)}", "",
          f"Command: `python validation/bench_fe_side_by_side.py --tag {a.tag} -- {' '.join(bench)}` "
          f"(baseline {a.baseline}; both runs in one invocation, one after the other, on {os.cpu_count()} cores).", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r.get(k, "")) for k in keys) + " |" for r in rows]
    (report / f"bench_side_by_side_{a.tag}.md").write_text("\n".join(md) + "\n")
    plot(rows, report / f"bench_side_by_side_{a.tag}.png")
    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
