"""Demo / benchmark of ``wrinkletk sweep`` on the local process pool and on a Dask LocalCluster (issue 7 item 3).

The same reduced-model sweep (default 2 modulus ratios x 3 loads = 6 points, a 160 x 160 h box at
8 points per wavelength) is run

1. on the default spawn process pool (``--workers`` processes),
2. on a ``dask.distributed`` LocalCluster of as many single-threaded worker processes
   (:func:`wrinkletk.sweep.dask_executor`; cluster start-up timed separately),
3. (``--inject-death``, default on) on the LocalCluster again with the worker running one point
   killed once mid-point (this script's point runner :class:`KillOnce` calls ``os._exit`` in the
   worker): the point is retried and every point is present.

Acceptance: runs 1, 2 (and 3) give identical rows (every column but runtime_s and, for run 3, the
dead point's attempts), every point ``ok``.  Writes sweep_pool.csv, sweep_dask.csv,
sweep_dask_killed.csv, phase_diagram.png and sweep_dask.md (wall times, load averages, command) in
--out.  Timings are upper bounds: the 2 cores are shared by other sessions (load averages quoted).
Without dask.distributed the Dask runs are skipped (reported, exit 0).

    nice -n 10 .venv/bin/python validation/sweep_dask.py --out validation/report-full/sweep
"""

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from wrinkletk import sweep
from wrinkletk.scene import Scene

NOT_COMPARED = ("runtime_s",)


class KillOnce:
    """Point runner (``run_sweep(point_runner=...)``): the worker of the point whose folder ends with
    ``suffix`` dies (``os._exit``) on its first run; every point then runs as usual.  Defined in the
    script, so Dask (cloudpickle) ships it by value."""

    def __init__(self, suffix):
        self.suffix = suffix

    def __call__(self, scene, folder, model):
        flag = Path(folder) / ".killed-once"
        if str(folder).replace(os.sep, "/").endswith(self.suffix) and not flag.exists():
            flag.touch()
            os._exit(17)
        return sweep.run_model(scene, folder, model)


def comparable(rows, skip=NOT_COMPARED):
    return [{k: v for k, v in r.items() if k not in skip} for r in rows]


def timed(fn):
    la0 = os.getloadavg()[0]
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t, (la0, os.getloadavg()[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="validation/report-full/sweep")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--mu-ratios", default="10,30")
    ap.add_argument("--eps", default="0.085,0.1,0.12", help="final eps_p of each point (one load each)")
    ap.add_argument("--box", type=float, default=160.0, help="Lx = Ly in h")
    ap.add_argument("--no-inject-death", dest="inject", action="store_false")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = Scene.default().with_overrides([f"geometry.Lx={args.box}", f"geometry.Ly={args.box}",
                                           "reduced.points_per_wavelength=8", "output.fields=false",
                                           "output.plots=false"])
    vary = [("material.mu_ratio", [float(x) for x in args.mu_ratios.split(",")]),
            ("loading.eps_p", [[float(x)] for x in args.eps.split(",")])]
    points = sweep.expand(base, vary)
    work = Path(tempfile.mkdtemp(prefix="sweep_dask_"))
    lines = [f"# Sweep on the process pool vs a Dask LocalCluster ({len(points)} reduced points)", "",
             f"Command: `nice -n 10 .venv/bin/python validation/sweep_dask.py --out {args.out} --workers "
             f"{args.workers}`; box {args.box:g} x {args.box:g} h, 8 points per wavelength, vary "
             f"mu_ratio = {args.mu_ratios}, eps_p = {args.eps}; {args.workers} workers on a 2-core machine "
             "shared with other sessions (timings are upper bounds; 1-min load averages before/after each run).", "",
             "| run | wall time (s) | sum of point run times (s) | load before/after | rows equal to pool run | failed |",
             "|---|---|---|---|---|---|"]
    ok = True

    def report(name, rows, wall, load, equal):
        failed = sum(r["status"] != "ok" for r in rows)
        cpu = sum(r["runtime_s"] or 0.0 for r in rows)
        lines.append(f"| {name} | {wall:.1f} | {cpu:.1f} | {load[0]:.1f} / {load[1]:.1f} | {equal} | {failed} |")
        print(f"{name}: {wall:.1f} s wall, {cpu:.1f} s in points, load {load[0]:.1f}/{load[1]:.1f}, "
              f"equal {equal}, failed {failed}")
        return failed == 0 and equal in ("yes", "reference")

    try:
        pool_rows, wall, load = timed(lambda: sweep.run_sweep(points, work / "pool", workers=args.workers))
        sweep.write_csv(pool_rows, out / "sweep_pool.csv")
        sweep.phase_diagram(points, pool_rows, out / "phase_diagram.png")
        ok &= report("spawn process pool", pool_rows, wall, load, "reference")
        try:
            import distributed  # noqa: F401
        except ImportError:
            lines += ["", "dask.distributed is not installed: the Dask runs were skipped."]
            print("dask.distributed not installed: Dask runs skipped")
            distributed = None
        if distributed is not None:
            t = time.perf_counter()
            with sweep.dask_executor("local", workers=args.workers) as ex:
                start = time.perf_counter() - t
                rows, wall, load = timed(lambda: sweep.run_sweep(points, work / "dask", executor=ex))
            total = time.perf_counter() - t
            sweep.write_csv(rows, out / "sweep_dask.csv")
            same = comparable(rows) == comparable(pool_rows)
            ok &= report("Dask LocalCluster", rows, wall, load, "yes" if same else "NO")
            lines.append(f"| (LocalCluster start-up; start + sweep + close) | {start:.1f}; {total:.1f} | | | | |")
            if args.inject:
                victim = f"dask_killed/point_{len(points) // 2:03d}"
                notes = []
                with sweep.dask_executor("local", workers=args.workers) as ex:
                    rows, wall, load = timed(lambda: sweep.run_sweep(points, work / "dask_killed", executor=ex,
                                                                     retries=1, notify=notes.append,
                                                                     point_runner=KillOnce(victim)))
                sweep.write_csv(rows, out / "sweep_dask_killed.csv")
                same = comparable(rows, NOT_COMPARED + ("attempts",)) == comparable(pool_rows, NOT_COMPARED + ("attempts",))
                attempts = [r["attempts"] for r in rows]
                ok &= report(f"Dask LocalCluster, worker of {victim.split('/')[1]} killed once", rows, wall, load,
                             "yes" if same else "NO")
                ok &= attempts[len(points) // 2] == 2
                lines += ["", f"Killed run: attempts per point {attempts}; retry notes: "
                          + "; ".join(notes or ["none"])]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    lines += ["", f"Acceptance (identical rows but runtime_s, every point ok, the killed point retried): "
              f"{'PASS' if ok else 'FAIL'}", ""]
    (out / "sweep_dask.md").write_text("\n".join(lines))
    print(f"wrote {out / 'sweep_dask.md'}: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
