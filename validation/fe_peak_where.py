"""Where an FE run reaches its peak resident set size: a bench_fe_fig4.py run with a sampler thread.

A thread reads VmRSS (/proc/self/status) every ``--every`` seconds; whenever the resident set is
larger than any sample before, it keeps the main thread's Python stack at that moment.  At the end
it prints the peak, the stack at the peak (innermost frames of wrinkletk) and writes the timeline
(``fe_peak_where_<tag>.csv``: seconds, RSS MiB) and a PNG of it to ``--report``, with the
estimate of :func:`wrinkletk.fe.memory.memory_estimate` as a line.  Every argument after ``--`` is
a bench_fe_fig4.py argument (the scene; ``--out`` is a temporary folder unless given).

    NUMBA_NUM_THREADS=2 python validation/fe_peak_where.py --tag L60e6_default -- --L 60 --epw 6 \\
        --max-increment 0.2 --eps 0.13 --grading 1.5 --max-aspect 3
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "validation"))


def rss_bytes() -> int:
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


class Sampler(threading.Thread):
    """The RSS timeline and the main thread's stack at the largest sample."""

    def __init__(self, every: float):
        super().__init__(daemon=True)
        self.every, self.main = every, threading.main_thread().ident
        self.t0, self.timeline, self.peak, self.stack = time.perf_counter(), [], 0, []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            r = rss_bytes()
            self.timeline.append((time.perf_counter() - self.t0, r))
            if r > self.peak:
                frame = sys._current_frames().get(self.main)
                self.peak = r
                self.stack = traceback.format_stack(frame) if frame is not None else []
            self.stop.wait(self.every)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tag", required=True)
    ap.add_argument("--every", type=float, default=0.05, help="sampling interval in seconds")
    ap.add_argument("--report", default=str(ROOT / "validation" / "report" / "fe"))
    ap.add_argument("bench_args", nargs=argparse.REMAINDER)
    a = ap.parse_args(argv)
    bench = [x for x in a.bench_args if x != "--"]
    import bench_fe_fig4

    tmp = None
    if "--out" not in bench:
        tmp = tempfile.TemporaryDirectory(prefix="peak_where_")
        bench += ["--out", tmp.name, "--overwrite"]
    bench += ["--report", tmp.name if tmp else a.report, "--tag", a.tag]
    s = Sampler(a.every)
    s.start()
    rc = bench_fe_fig4.main(bench)
    s.stop.set()
    s.join()
    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    with open(rep / f"fe_peak_where_{a.tag}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["seconds", "rss_MiB"])
        w.writerows((f"{t:.2f}", f"{r / 2**20:.1f}") for t, r in s.timeline)
    inner = [f for f in s.stack if "wrinkletk" in f or "bench_fe_fig4" in f][-8:]
    print(f"peak RSS {s.peak / 2**30:.3f} GiB at {max(s.timeline, key=lambda x: x[1])[0]:.1f} s; stack there:")
    print("".join(inner))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot([t for t, _ in s.timeline], [r / 2**30 for _, r in s.timeline], lw=0.8)
    ax.set_xlabel("s")
    ax.set_ylabel("RSS (GiB)")
    ax.set_title(f"fe_peak_where {a.tag}: peak {s.peak / 2**30:.3f} GiB")
    fig.tight_layout()
    fig.savefig(rep / f"fe_peak_where_{a.tag}.png", dpi=110)
    (rep / f"fe_peak_where_{a.tag}.txt").write_text(f"peak {s.peak} B\n" + "".join(inner))
    if tmp:
        tmp.cleanup()
    return rc


if __name__ == "__main__":
    sys.exit(main())
