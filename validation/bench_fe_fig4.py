"""Fig. 4-like FE benchmark (issue 5, item 9): mu_ratio 5, rollers, 1 % noise, flat -> hexagons.

Scene (paper Fig. 4 at reduced size): mu_f/mu_s = 5, K/mu = 20, energy per expanded volume
(the scene default that reproduces the paper), box L x L h (default 60 x 60), rollers on the
sides and bottom, Gaussian noise 0.01 h on the top surface, monotonic expansion with
snapshots at eps_p = 0.13, 0.15, 0.17 (paper: hexagons at 0.13, segmented labyrinth by 0.17).

Mesh from the physics (wrinkletk.theory.onset(5)): eps_c = 0.1205, lambda_c = 9.73 h.
- in-plane: ``--epw`` elements per theory wavelength (paper: > 10 per wrinkle; default 10,
  dx = 0.97 h);
- through the film: 3 Hex20 layers (paper: >= 3);
- depth: ``--depth-wavelengths`` x lambda_c (default 1.5 = 14.6 h).  The exact onset with a
  substrate of depth H (theory.onset(5, depth=H)) differs from the half-space value by
  1.5e-6 relative at H = 10 h and by < 1e-10 at 15 h: the wrinkle field decays as
  exp(-k z), k = 2 pi / lambda, i.e. by exp(-2 pi 1.5) = 8e-5 at 1.5 lambda;
- substrate layers x ``--grading`` (default 1.3) downwards up to ``--max-aspect`` x dx (default 2).

Reports (stdout, CSV + markdown under --report): wall time, DOF, elements, increments, Newton
and Krylov iterations, linear-solver set-ups, peak RSS (resource.getrusage), memory estimate,
CPU time of this process (user + system, all threads; a resumed run counts only its own part),
and per snapshot the pattern from wrinkletk.analysis (counts, psi6); the PNG of the last
snapshot is copied to the report folder.  ``--dry-run`` prints the mesh size and memory
estimate only (for the scaling table).  Timings: 2 shared cores, upper bounds; the load
average is recorded.

    .venv/bin/python validation/bench_fe_fig4.py [--L 60] [--epw 10] [--out DIR] [--report validation/report/fe]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sys
import time
from pathlib import Path

from wrinkletk import theory
from wrinkletk.errors import InputError
from wrinkletk.fe.checkpoint import CHECKPOINT, read_checkpoint
from wrinkletk.fe.loading import run_statistics
from wrinkletk.fe.model import FEModel
from wrinkletk.fe.output import atomic_write_text, write_csv
from wrinkletk.scene import Scene


def scene_for(a) -> Scene:
    lam = theory.onset(5.0).wavelength
    return Scene.from_dict({
        "geometry": {"Lx": a.L, "Ly": a.L, "depth": round(a.depth_wavelengths * lam, 6)},
        "material": {"mu_ratio": 5.0},
        "loading": {"protocol": "monotonic", "eps_p": a.eps},
        "imperfection": {"amplitude": 0.01, "seed": a.seed},
        "fe": {"element": "hex20", "boundary": "rollers", "elements_per_wavelength": a.epw, "film_layers": 3,
               "max_aspect": a.max_aspect, "grading": a.grading, "solver": a.solver, "max_increment": a.max_increment, "rtol": a.rtol,
               "modified_newton": not getattr(a, "exact_newton", False), "smoother": a.smoother,
               **({} if getattr(a, "well_posed", None) is None else {"well_posed": bool(a.well_posed)})},
        "output": {"fields": True, "plots": True, "von_mises": a.von_mises, "vtu": False},
    }, source="bench_fe_fig4")


def log_solves(solver) -> None:
    """Wrap solver.solve (and solve_descent, the modified-Newton entry used by fe.newton) to print
    one line per linear solve (diagnostics of the Krylov path)."""

    def wrap(inner):
        def solve(b):
            t = time.perf_counter()
            try:
                return inner(b)
            finally:
                i = solver.info
                print(f"  solve: {i.get('method')} its {i.get('iterations')} res {i.get('residual', float('nan')):.1e} "
                      f"neg {i.get('negative_curvature')} sigma {i.get('sigma', 0.0):.3g} "
                      f"lam_min~ {i.get('lambda_min_estimate', float('nan')):.3g} setups {i.get('setups')} "
                      f"{time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
        return solve

    solver.solve = wrap(solver.solve)
    if hasattr(solver, "solve_descent"):
        solver.solve_descent = wrap(solver.solve_descent)


class LoggedFE(FEModel):
    """FEModel whose linear solver prints every solve (:func:`log_solves`)."""

    def build(self) -> None:
        super().build()
        log_solves(self.solver)


def print_settle_step(row: dict) -> None:
    """One stderr line per Psi-tc pseudo-time step of a snapshot settle (the fe.relax.relax row:
    shift, static residual before/after, forcing term eta, Krylov iterations, extra shift sigma,
    step length alpha, trust-region ratio rho, the energy E before the step): FEModel's ``on_settle_step``
    callback."""
    nan = float("nan")
    print(f"  relax: s {row['shift']:.3g} res {row['residual']:.3e} -> {row.get('residual_after', nan):.3e} "
          f"eta {row['eta'] if row['eta'] is not None else nan:.2e} its {row['krylov_iterations']} "
          f"sigma {row['sigma']:.3g} alpha {row.get('alpha', nan):.3g} rho {row.get('rho', nan):.3g} "
          f"curv {row.get('curvature', nan):.3g} E {row.get('energy', nan):.12g} ok {row.get('ok')}",
          file=sys.stderr, flush=True)


def summary_from_checkpoint(out: Path) -> dict:
    """The summary fields of FEModel.run from a run's checkpoint (the history rows and snapshots
    written so far: failed attempts and relaxation rows are in it since 2026-12-16; an older
    checkpoint has only the converged increments of an unfinished step)."""
    meta, u = read_checkpoint(out / CHECKPOINT)
    dof = int(u.size)
    hist = meta["history"]
    return {"runtime_s": meta["runtime_s"], "t": meta["t"], "snapshots": meta["snapshots"],
            "mesh": {"dof": dof, "solver": meta["scene"]["fe"]["solver"]},
            **run_statistics(hist), "solver_setups": -1, "warm_start": meta.get("warm_start")}


def parser() -> argparse.ArgumentParser:
    """The arguments of this benchmark; other validation scripts build its scene from
    ``scene_for(parser().parse_args([...]))`` so that they share its defaults."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, default=60.0)
    ap.add_argument("--epw", type=float, default=10.0)
    ap.add_argument("--depth-wavelengths", type=float, default=1.5)
    ap.add_argument("--max-aspect", type=float, default=2.0)
    ap.add_argument("--grading", type=float, default=1.3, help="fe.grading (1.3: the mesh of the earlier reports; "
                    "the scene default is 1.5)")
    ap.add_argument("--eps", type=float, nargs="+", default=[0.13, 0.15, 0.17])
    ap.add_argument("--solver", default="pmg")
    ap.add_argument("--well-posed", type=int, choices=(0, 1), default=None, help="fe.well_posed 1 / 0 "
                    "(default: the scene's default)")
    ap.add_argument("--coarse-lu-below", type=int, default=None, help="p-multigrid: coarse LU below this many coarse "
                    "DOF on rollers, SA-CG above (default: wrinkletk.fe.memory.PMG_COARSE_DIRECT_BELOW)")
    ap.add_argument("--smoother", default="line", help="fe.smoother of pmg: 'line' (default) or 'node' (the "
                    "nodal-block smoother before the line smoother)")
    ap.add_argument("--max-increment", type=float, default=0.1)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--von-mises", action="store_true")
    ap.add_argument("--out", default="wrinkletk-out-bench/fig4")
    ap.add_argument("--report", default="validation/report/fe")
    ap.add_argument("--tag", default="")
    ap.add_argument("--dry-run", action="store_true")
    ap.add_argument("--from-checkpoint", action="store_true",
                    help="report a killed / unfinished run from --out/checkpoint.npz (marked partial)")
    ap.add_argument("--log-solves", action="store_true",
                    help="print every linear solve (method, iterations, sigma, time) and every settle "
                         "(Psi-tc) step (shift, residual, forcing term, rho) to stderr")
    ap.add_argument("--resume", action="store_true", help="continue from --out/checkpoint.npz (same scene)")
    ap.add_argument("--overwrite", action="store_true", help="delete a non-empty --out first (else refused)")
    ap.add_argument("--modified-newton", action="store_true",
                    help="on an indefinite tangent the modified-Newton direction (A + sigma M*)^-1 (-R) "
                         "(fe.modified_newton = true: the scene default; kept for the "
                         "commands of the reports)")
    ap.add_argument("--from-twin", action="store_true",
                    help="warm start at the first --eps from the reduced model's twin of the scene (its "
                         "mirror-doubled box, the FE's own imperfection; wrinkletk.twin.run_twin, into "
                         "--out/reduced), as `wrinkletk fe --from-twin`; a --resume of such a run needs no flag")
    ap.add_argument("--exact-newton", action="store_true",
                    help="fe.modified_newton = false: the exact Newton step by shifted MINRES")
    return ap


def main(argv=None) -> int:
    ap = parser()
    a = ap.parse_args(argv)
    if a.from_twin and (a.resume or a.from_checkpoint):
        ap.error("--from-twin starts a run; a --resume (or --from-checkpoint) of a twin-started run needs no flag")
    if a.coarse_lu_below is not None:  # the library's rollers threshold, read when the solver is built
        from wrinkletk.fe import memory

        memory.PMG_COARSE_DIRECT_BELOW = a.coarse_lu_below
    sc = scene_for(a)
    model = (LoggedFE if a.log_solves else FEModel)(sc, on_settle_step=print_settle_step if a.log_solves else None)
    size, mem = model.size, model.memory
    print(f"scene L = {a.L} h, epw {a.epw}, depth {sc.geometry.depth} h: mesh {size['nx']} x {size['ny']} x "
          f"{size['nz']} hex20 = {size['elements']} elements, {3 * size['nodes']} DOF, memory estimate "
          f"{mem['total'] / 2**30:.2f} GiB, onset eps_c {model.onset.eps_c:.4f}, lambda {model.onset.wavelength:.3f} h",
          flush=True)
    if a.dry_run:
        return 0
    model.check_memory()  # refuse a scene that does not fit before --out is touched
    out = Path(a.out)
    load0 = os.getloadavg()
    if a.from_checkpoint:
        summary, peak, cpu, partial = summary_from_checkpoint(out), float("nan"), float("nan"), True
    else:
        if not a.resume:
            if out.exists() and any(out.iterdir()):
                if not a.overwrite:  # an earlier (possibly hours-long) run is never deleted silently
                    print(f"bench_fe_fig4: --out = '{out}' exists and is not empty: give --resume to continue "
                          "its checkpoint, another --out, or --overwrite to delete it", file=sys.stderr)
                    return 2
                shutil.rmtree(out)
            out.mkdir(parents=True, exist_ok=True)
            if a.from_twin:
                from wrinkletk.twin import run_twin

                twin = run_twin(sc, out / "reduced", lambda m: print(m, file=sys.stderr, flush=True))
                model = (LoggedFE if a.log_solves else FEModel)(
                    sc, on_settle_step=print_settle_step if a.log_solves else None, from_reduced=twin)
        summary = model.run(out, resume=a.resume)
        ru = resource.getrusage(resource.RUSAGE_SELF)
        peak, cpu = ru.ru_maxrss * 1024, ru.ru_utime + ru.ru_stime  # CPU: all threads, this process only
        partial = False
    load1 = os.getloadavg()
    wall = summary["runtime_s"]  # includes the time before a resume
    row = {"L": a.L, "epw": a.epw, "smoother": a.smoother, "depth": sc.geometry.depth, "mesh": f"{size['nx']}x{size['ny']}x{size['nz']}",
           "elements": size["elements"], "dof": summary["mesh"]["dof"], "solver": summary["mesh"]["solver"],
           "start": "reduced twin" if summary.get("warm_start") else "flat",
           "complete": not partial, "eps_p_reached": round(summary.get("t", summary["snapshots"][-1]["eps_p"]
                                                               if summary["snapshots"] else float("nan")), 5),
           "wall_s": round(wall, 1), "cpu_s_this_process": round(cpu, 1), "increments": summary["increments"],
           "failed_attempts": summary.get("failed_attempts", ""), "newton_iterations": summary["newton_iterations"],
           "relax_steps": summary.get("relax_steps", ""), "krylov_iterations": summary["krylov_iterations"],
           "solver_setups": summary["solver_setups"], "peak_rss_GiB": round(peak / 2**30, 2),
           "memory_estimate_GiB": round(mem["total"] / 2**30, 2),
           "max_ALLSD_ALLIE": f"{summary['max_dissipation_ratio']:.2e}",
           "negative_curvature": summary["negative_curvature"],
           "load_avg_start": round(load0[0], 2), "load_avg_end": round(load1[0], 2)}
    snaps = []
    for s in summary["snapshots"]:
        snaps.append({"eps_p": s["eps_p"], "pattern": s["pattern"], "counts": json.dumps(s["counts"]),
                      "defects": json.dumps(s.get("defects")), "psi6": s["psi6"], "static": s.get("static"), "wavelength": s["wavelength"], "amplitude_ptp": s["amplitude_ptp"]})
    print(json.dumps(row), flush=True)
    for s in snaps:
        print(json.dumps(s), flush=True)
    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    tag = a.tag or f"L{int(a.L)}"
    write_csv(rep / f"bench_fe_fig4_{tag}.csv", [row])
    write_csv(rep / f"bench_fe_fig4_{tag}_snapshots.csv", snaps)
    pngs = sorted(out.glob("snapshot_*.png"))
    if pngs:
        shutil.copy(pngs[-1], rep / f"bench_fe_fig4_{tag}.png")
    md = [f"# Fig. 4-like FE benchmark ({tag}{', PARTIAL: from the checkpoint' if partial else ''})", "",
          f"Command: `.venv/bin/python validation/bench_fe_fig4.py {' '.join(argv if argv is not None else sys.argv[1:])}`",
          "2 cores; the load averages at start/end say whether they were shared (times then upper bounds).", "",
          "| " + " | ".join(row) + " |", "|" + "---|" * len(row), "| " + " | ".join(str(v) for v in row.values()) + " |",
          "", "| " + " | ".join(snaps[0]) + " |" if snaps else "", "|" + "---|" * (len(snaps[0]) if snaps else 0)]
    md += ["| " + " | ".join(str(v) for v in s.values()) + " |" for s in snaps]
    atomic_write_text(rep / f"bench_fe_fig4_{tag}.md", "\n".join(md) + "\n")
    return 0


def cli(argv=None) -> int:
    """main() with bad input (a scene that does not fit the machine, a bad key) as one line and exit 2."""
    try:
        return main(argv)
    except InputError as exc:
        print(f"bench_fe_fig4: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(cli())
