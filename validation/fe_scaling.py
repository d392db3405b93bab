"""FE on PETSc under MPI: strong / weak scaling, memory per DOF, estimate of the paper's 12 M DOF run.

Benchmark, not a test.  One case = one Newton-iteration's worth of work on the tangent of
the homogeneous confined state at 0.9 x the theory eps_c (prestressed, still positive
definite; as validation/fe_linear_solvers.py) of a graded bilayer box (3 film layers,
substrate layers x1.3 downwards up to the in-plane spacing dx = 2 h, depth 12 h, rollers,
mu_ratio 100), n x n columns, run under ``mpirun -n P`` with the MPI prototype
(wrinkletk.fe.distributed: slab partition, each rank assembles its own elements with the
Numba kernels on 1 thread, ghosted residual, distributed PETSc AIJ bs 3):

    assembly (energy + residual + tangent of the rank's elements) -> Dirichlet ->
    PETSc fill (MatSetValuesBlockedLocal ADD + assembly) -> GAMG set-up -> CG solve
    (rtol 1e-8, rigid-body near-nullspace)

Per case: phase times (max over ranks), CG iterations, the resident set size after each
phase (VmRSS, summed over ranks; the increments give bytes per DOF of the mesh/assembler,
the matrix, the GAMG hierarchy and the Krylov vectors) and PETSc's own count of the
matrix memory (MatGetInfo).  The worked estimate of the paper's 12 M DOF run
(validation/report-full/fe/scaling.md) is computed from these per-DOF figures.

    .venv-petsc/bin/python validation/fe_scaling.py [--strong 48] [--weak 16 23] [--element hex8]
        [--hex20 6] [--extra FILE.jsonl] [--out validation/report-full/fe]

(the driver launches ``mpirun -n P python validation/fe_scaling.py --worker ...`` for every
case, at normal priority; timings are wall-clock on 2 cores shared with other jobs: upper
bounds; the load average and the process CPU time of every rank are recorded per case).

GAMG study (one process, no mpirun): ``--study 12 24 --fractions 0.9 0.5`` runs the GAMG
variants of GAMG_VARIANTS and pyamg SA on the same matrices -> scaling_gamg.{csv,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "NUMBA_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMPI_MCA_mpi_yield_when_idle": "1"}


def rss() -> int:
    """Resident set size of this process in bytes (/proc/self/status VmRSS)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


# ---------------------------------------------------------------------------- worker (under mpirun)
def cpu() -> float:
    """Process CPU time (user + system) of this rank in s."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def worker(n: int, element: str, mu_ratio: float, rtol: float, eps_fraction: float = 0.9,
           warm: bool = True, options: dict | None = None) -> dict:
    """One case on all ranks (rank 0 returns the row).  ``warm``: first run the whole sequence on
    a 2 x 2 mesh, so that Numba's JIT/cache loading and PETSc's first-use allocations are not
    counted in the RSS increments and times of the case."""
    if warm:
        worker(2, element, mu_ratio, rtol, eps_fraction, warm=False, options=options)
    from mpi4py import MPI

    from wrinkletk import theory
    from wrinkletk.fe import bcs
    from wrinkletk.fe import elements as el
    from wrinkletk.fe import mesh as fm
    from wrinkletk.fe.distributed import DistributedAssembler
    from petsc4py import PETSc

    from wrinkletk.fe.petsc_solver import PETScSolver
    from wrinkletk.fe.states import homogeneous_displacement

    comm = MPI.COMM_WORLD
    mem = {"start": rss()}
    t = {}
    c = {}
    c_last = [cpu()]

    def mark(key, t0):
        comm.Barrier()
        t[key] = time.perf_counter() - t0
        now = cpu()
        c[key] = now - c_last[0]
        c_last[0] = now
        mem[key] = rss()
        return time.perf_counter()

    t0 = time.perf_counter()
    rule = el.scene_rule(element)
    m = fm.box_mesh(2.0 * n, 2.0 * n, 12.0, n, n, element=element, film_layers=3, grading=1.3, max_aspect=1.0,
                    noise=0.01, seed=0)
    fixed = bcs.roller_dofs(m)
    eps = eps_fraction * theory.onset(mu_ratio).eps_c
    u = homogeneous_displacement(m, theory.homogeneous_state(eps, mu_ratio).l)
    t0 = mark("mesh", t0)
    asm = DistributedAssembler(m, rule, None, fixed, comm=comm)
    asm.set_layers(mu_f=mu_ratio, eps_p=eps)
    t0 = mark("partition", t0)
    asm.assemble(u)
    t0 = mark("assembly", t0)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    A = asm.matrix()
    t0 = mark("dirichlet", t0)
    s = PETScSolver(rtol=rtol, krylov="cg", options=options)
    s.setup(A)  # fill + GAMG set-up
    fill = s.info["setup_time"] - s.info["pc_setup_time"]
    t["fill"], t["gamg_setup"] = fill, s.info["pc_setup_time"]
    info = s.mat.getInfo(PETSc.Mat.InfoType.LOCAL)  # this rank's part (the default is the global sum)
    mat_bytes = 12.0 * info["nz_allocated"] + 8.0 * 3 * asm.layout.n_owned  # values + column ids + row pointers
    t0 = mark("setup", t0)
    # a second fill with the same pattern: the per-Newton-iteration cost of the refill
    ts, cs = time.perf_counter(), cpu()
    s._fill(A.data)
    comm.Barrier()
    t["refill"] = time.perf_counter() - ts
    c["refill"] = cpu() - cs
    c_last[0] = cpu()
    b = np.random.default_rng(1).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    t0 = time.perf_counter()
    x = s.solve(b)
    t0 = mark("solve", t0)
    r = A @ x - b
    h = s.hierarchy_info()
    local = {"t": t, "c": c, "mem": mem, "mat_bytes": mat_bytes, "owned_dof": 3 * asm.layout.n_owned,
             "local_elements": int(asm.elements.size)}
    allr = comm.gather(local, root=0)
    if comm.Get_rank() != 0:
        return {}
    keys = list(t)
    out = {"element": element, "n": n, "ranks": comm.Get_size(), "dof": asm.n_dof, "elements": m.n_elements,
           "iterations": s.info["iterations"], "residual": float(np.linalg.norm(r) / np.linalg.norm(b)),
           "levels": h["levels"], "operator_complexity": round(h["operator_complexity"], 3),
           "load": round(os.getloadavg()[0], 1)}
    for k in keys:
        out[f"t_{k}"] = round(max(a["t"][k] for a in allr), 3)
    for k in ("assembly", "setup", "solve"):  # process CPU time of every rank (setup = fill + GAMG set-up)
        out[f"cpu_{k}"] = [round(a["c"][k], 2) for a in allr]
    out["options"] = options or {}
    glob = PETSc.Options()  # global options in effect (petsc_solver.GLOBAL_DEFAULTS unless PETSC_OPTIONS set them)
    out["mat_product_clear"] = "yes" if glob.hasName("mat_product_clear") and glob.getBool("mat_product_clear") else "no"
    out["t_solve_per_it"] = round(out["t_solve"] / max(1, out["iterations"]), 4)
    stages = ["start", "mesh", "partition", "assembly", "dirichlet", "setup", "solve"]
    for k in stages:
        out[f"rss_{k}"] = int(sum(a["mem"][k] for a in allr))
    out["mat_bytes"] = int(sum(a["mat_bytes"] for a in allr))
    out["mat_bytes_local"] = True  # per-rank MatGetInfo (LOCAL), summed
    out["owned_dof"] = [a["owned_dof"] for a in allr]
    out["local_elements"] = [a["local_elements"] for a in allr]
    return out


# ---------------------------------------------------------------------------- GAMG study (1 process)
GAMG_VARIANTS = {  # name -> PETSc options (under the solver's prefix); "petsc-default" undoes GAMG_DEFAULTS
    "petsc-default": {"pc_gamg_square_graph": 1, "pc_gamg_threshold": -1.0},
    "threshold 0.05": {"pc_gamg_square_graph": 1, "pc_gamg_threshold": 0.05},
    "no square, threshold 0.05 (wrinkletk default)": {},
    "no square, threshold 0.05, Chebyshev 4": {"mg_levels_ksp_max_it": 4},
    "no square, threshold 0.02": {"pc_gamg_threshold": 0.02},
    "SOR smoother": {"pc_gamg_square_graph": 1, "pc_gamg_threshold": -1.0, "mg_levels_ksp_type": "richardson",
                     "mg_levels_pc_type": "sor"},
    "no square, threshold 0.05, no near-nullspace": {"__no_nullspace": True},
}


def study_matrix(n: int, element: str, mu_ratio: float, eps_fraction: float):
    """Serial tangent (Dirichlet rows set) and a right-hand side of the scaling case."""
    from wrinkletk import theory
    from wrinkletk.fe import assembly as fa
    from wrinkletk.fe import bcs
    from wrinkletk.fe import elements as el
    from wrinkletk.fe import mesh as fm
    from wrinkletk.fe.states import homogeneous_displacement

    rule = el.scene_rule(element)
    m = fm.box_mesh(2.0 * n, 2.0 * n, 12.0, n, n, element=element, film_layers=3, grading=1.3, max_aspect=1.0,
                    noise=0.01, seed=0)
    fixed = bcs.roller_dofs(m)
    eps = eps_fraction * theory.onset(mu_ratio).eps_c
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=mu_ratio, eps_p=eps)
    asm.assemble(homogeneous_displacement(m, theory.homogeneous_state(eps, mu_ratio).l))
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    b = np.random.default_rng(1).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    return m, asm.matrix().copy(), b


def study(n: int, element: str, mu_ratio: float, rtol: float, fractions, variants, pyamg: bool = True) -> list[dict]:
    """CG iterations, set-up and solve CPU time of GAMG variants (and pyamg SA) on the same matrices."""
    from wrinkletk.fe.linsolve import AMGSolver
    from wrinkletk.fe.petsc_solver import PETScSolver

    class NoNullspace(PETScSolver):
        def _fill(self, data):
            _fill_no_ns(self, data)

    rows = []
    for frac in fractions:
        m, A, b = study_matrix(n, element, mu_ratio, frac)
        for name in variants:
            opts = dict(GAMG_VARIANTS[name])
            no_ns = opts.pop("__no_nullspace", False)
            c0 = cpu()
            s = (NoNullspace if no_ns else PETScSolver)(m.X, rtol=rtol, krylov="cg", options=opts, maxiter=5000,
                                                        reuse=False)
            s.setup(A)
            c1 = cpu()
            try:
                s.solve(b)
                ok = True
            except Exception:  # noqa: BLE001 - a failing variant is a result (reported)
                ok = False
            c2 = cpu()
            h = s.hierarchy_info()
            rows.append({"element": element, "n": n, "dof": A.shape[0], "eps_fraction": frac, "solver": "petsc-gamg",
                         "variant": name, "converged": ok, "iterations": s.info["iterations"],
                         "cpu_setup": round(c1 - c0, 2), "cpu_solve": round(c2 - c1, 2),
                         "cpu_per_it_ms": round(1e3 * (c2 - c1) / max(1, s.info["iterations"]), 2),
                         "levels": h["levels"], "operator_complexity": round(h["operator_complexity"], 3),
                         "load": round(os.getloadavg()[0], 1)})
            print(json.dumps(rows[-1]), flush=True)
        if pyamg:
            c0 = cpu()
            s = AMGSolver(m.X, rtol=rtol, krylov="cg", maxiter=5000)
            s.setup(A)
            c1 = cpu()
            s.solve(b)
            c2 = cpu()
            rows.append({"element": element, "n": n, "dof": A.shape[0], "eps_fraction": frac, "solver": "pyamg-sa",
                         "variant": "theta 0.05 (fe.solver = 'amg')", "converged": True,
                         "iterations": s.info["iterations"], "cpu_setup": round(c1 - c0, 2),
                         "cpu_solve": round(c2 - c1, 2),
                         "cpu_per_it_ms": round(1e3 * (c2 - c1) / max(1, s.info["iterations"]), 2),
                         "levels": s.info["levels"], "operator_complexity": round(s.info["operator_complexity"], 3),
                         "load": round(os.getloadavg()[0], 1)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def _fill_no_ns(s, data) -> None:
    """PETScSolver._fill without the near-nullspace (GAMG then uses the constant vectors per block)."""
    PETSc = s.PETSc
    lay = s.layout
    s.mat.zeroEntries()
    s.mat.setValuesBlockedLocalCSR(lay.indptr.astype(PETSc.IntType), lay.indices.astype(PETSc.IntType),
                                   np.asarray(data, dtype=np.float64).reshape(-1), addv=PETSc.InsertMode.ADD_VALUES)
    s.mat.assemble()
    s.pmat = s.mat


def write_study(rows: list[dict], out: Path, argv: list[str]) -> None:
    from wrinkletk.fe.output import atomic_write_text, write_csv

    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "scaling_gamg.csv", rows)
    cols = ["dof", "eps_fraction", "solver", "variant", "converged", "iterations", "cpu_setup", "cpu_solve",
            "cpu_per_it_ms", "levels", "operator_complexity", "load"]
    md = ["# GAMG on the FE tangent: options against pyamg SA", "",
          "Same matrices as scaling.md (Hex8 F-bar, mu_ratio 100, graded bilayer, rollers, tangent of the",
          "homogeneous confined state at `eps_fraction` x eps_c), one process, CG to rtol 1e-8 (true",
          "residual), rigid-body near-nullspace unless said otherwise. CPU = process CPU time in s (user +",
          "system), not wall time: the 2 cores were shared (`load` = 1-min load average after the case).",
          "Command: `/work/venv-petsc/bin/python validation/fe_scaling.py " + " ".join(argv) + "`.", "",
          "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    md += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    atomic_write_text(out / "scaling_gamg.md", "\n".join(md) + "\n")


# ---------------------------------------------------------------------------- driver
def run_case(python: str, n: int, ranks: int, element: str, mu: float, rtol: float, eps_fraction: float,
             timeout: float, options: dict | None = None, petsc_options: str | None = None) -> dict:
    mpirun = shutil.which("mpirun")
    cmd = [mpirun, "-n", str(ranks), python, str(Path(__file__).resolve()), "--worker",
           "--n", str(n), "--element", element, "--mu", str(mu), "--rtol", str(rtol), "--eps-fraction", str(eps_fraction),
           "--options", json.dumps(options or {})]
    t0 = time.perf_counter()
    env = dict(os.environ, **MPI_ENV)
    if petsc_options is not None:  # global PETSc options (PETSC_OPTIONS) of this case
        env["PETSC_OPTIONS"] = petsc_options
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"case n={n} ranks={ranks} failed:\n{r.stderr[-3000:]}")
    row = json.loads(r.stdout.strip().splitlines()[-1])
    row["t_wall"] = round(time.perf_counter() - t0, 1)
    return row


def per_dof(row: dict) -> dict:
    """Bytes per DOF of each phase from the RSS increments (summed over ranks)."""
    d = row["dof"]
    return {"mesh": (row["rss_mesh"] - row["rss_start"]) / d,
            "assembler": (row["rss_assembly"] - row["rss_mesh"]) / d,
            "matrix+gamg": (row["rss_setup"] - row["rss_dirichlet"]) / d,
            # rows without mat_bytes_local summed the global MatGetInfo of every rank: divide by the ranks
            "matrix_petsc": row["mat_bytes"] / d / (1 if row.get("mat_bytes_local") else row["ranks"]),
            "krylov": (row["rss_solve"] - row["rss_setup"]) / d,
            "total": (row["rss_solve"] - row["rss_start"]) / d}


REPLICATED_VECTOR_BYTES = 20 * 8  # Newton / load-stepping vectors of the prototype, replicated: ~20 x n_dof doubles
BASE_BYTES = 200e6  # per process: interpreter, libraries, compiled kernels (wrinkletk.fe.model.BASE_BYTES)


def _cpu_per_dof(row: dict, key: str) -> float:
    """CPU s per DOF of a phase (sum over ranks); wall time of the phase if no CPU time was recorded."""
    v = row.get(f"cpu_{key}")
    return (sum(v) if v else row[f"t_{key}"]) / row["dof"]


def estimate(rows: list[dict], target_dof: float = 12e6, node_bytes: float = 24 * 2**30,
             newton_iterations: int = 400, setups_per_newton: float = 0.25) -> list[str]:
    """Worked estimate of a run at ``target_dof`` from the measured per-DOF costs (largest 1-rank case).

    Memory per rank = distributed bytes/DOF (assembler + matrix + GAMG + Krylov) x dof / ranks
    + replicated bytes/DOF (mesh increment + REPLICATED_VECTOR_BYTES) x dof + BASE_BYTES (the
    prototype keeps the Newton vectors and the mesh on every rank); "distributed vectors" = the
    same without the replicated part (what a fully distributed version would need).  Nodes of
    ``node_bytes`` at 80 % use.  CG iterations extrapolated as its ~ dof^a (log-log fit of the
    1-rank cases).  One Newton iteration = assembly + refill + ``setups_per_newton`` GAMG set-ups
    (the hierarchy is reused while it works: ~1 rebuild per 4 Newton iterations in our runs)
    + its x CPU per CG iteration, all process CPU per DOF x dof / ranks: perfect strong scaling
    (optimistic) and 50 % parallel efficiency."""
    out = []
    for element in sorted({r["element"] for r in rows}):
        rs = [r for r in rows if r["element"] == element and r["ranks"] == 1]
        if not rs:
            continue
        big = max(rs, key=lambda r: r["dof"])
        pdof = per_dof(big)
        pts = sorted({(r["dof"], r["iterations"]) for r in rs if r["dof"] >= 10_000})
        if len(pts) < 2:
            pts = sorted({(r["dof"], r["iterations"]) for r in rs})
        a = float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]) if len(pts) >= 2 else 0.0
        its = big["iterations"] * (target_dof / big["dof"]) ** a
        dist_b = max(pdof["assembler"], 0) + max(pdof["matrix+gamg"], 0) + max(pdof["krylov"], 0)
        multi = [r for r in rows if r["element"] == element and r["ranks"] > 1]
        if multi:  # the RSS per DOF of the PETSc set-up is ~3x larger with 2 ranks: take the larger (conservative)
            p2 = per_dof(max(multi, key=lambda r: r["dof"]))
            dist_b = max(dist_b, max(p2["assembler"], 0) + max(p2["matrix+gamg"], 0) + max(p2["krylov"], 0))
        repl_b = max(pdof["mesh"], 0) + REPLICATED_VECTOR_BYTES
        c_it = _cpu_per_dof(big, "solve") / max(1, big["iterations"])
        c_setup = _cpu_per_dof(big, "setup")
        c_fix = _cpu_per_dof(big, "assembly") + big["t_refill"] / big["dof"] + setups_per_newton * c_setup
        for ranks in (16, 64, 256, 1024):
            per_rank = dist_b * target_dof / ranks + repl_b * target_dof + BASE_BYTES
            per_rank_d = dist_b * target_dof / ranks + BASE_BYTES
            nodes = int(np.ceil(per_rank * ranks / (0.8 * node_bytes)))
            nodes_d = int(np.ceil(per_rank_d * ranks / (0.8 * node_bytes)))
            rpn = max(1, int(0.8 * node_bytes // per_rank))
            newton_s = (c_fix + its * c_it) * target_dof / ranks
            out.append(f"| {element} | {ranks} | {per_rank / 2**30:.2f} | {rpn} | {max(nodes, -(-ranks // rpn))} | "
                       f"{per_rank_d / 2**30:.2f} | {nodes_d} | {its:.0f} | {newton_s:.0f} | "
                       f"{newton_s * newton_iterations / 3600:.1f} | {2 * newton_s * newton_iterations / 3600:.1f} |")
        out.append(f"| {element} | measured at {big['dof']} DOF, 1 rank: distributed {dist_b:.0f} B/DOF (the larger of the 1- and 2-rank RSS), replicated "
                   f"{repl_b:.0f} B/DOF; its ~ dof^{a:.2f}; CPU {c_it * 1e9:.1f} ns per CG iteration and DOF, "
                   f"{c_setup * 1e6:.1f} us per DOF per GAMG set-up | | | | | | | | | |")
    return out


COMMAND_TEXT = ""  # --command-text: the commands that produced the rows (report-only rebuilds)


def _cell(v) -> str:
    return "/".join(str(x) for x in v) if isinstance(v, list) else str(v)


def write_report(rows: list[dict], out: Path, argv: list[str]) -> None:
    from wrinkletk.fe.output import atomic_write_text, write_csv

    out.mkdir(parents=True, exist_ok=True)
    flat = [{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
    write_csv(out / "scaling.csv", flat)
    atomic_write_text(out / "scaling_rows.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
    cols = ["element", "n", "ranks", "dof", "iterations", "t_assembly", "t_refill", "t_gamg_setup", "t_solve",
            "t_solve_per_it", "cpu_assembly", "cpu_setup", "cpu_solve", "levels", "operator_complexity", "load"]
    md = ["# FE on PETSc under MPI: scaling and memory", "",
          "Tangent of the homogeneous confined state at 0.9 eps_c, mu_ratio 100, graded bilayer (3 film layers,",
          "dx = 2 h, depth 12 h, rollers); MPI prototype `wrinkletk.fe.distributed` (slab partition, per-rank",
          "Numba assembly on 1 thread, ghosted residual, PETSc 3.18 AIJ bs 3, CG + GAMG with rigid-body modes,",
          "rtol 1e-8). Times in s, max over ranks, wall-clock on a 2-core machine shared with other sessions",
          "(`load` = 1-min load average at the end of the case): upper bounds, and at load > 2 the 2-rank",
          "times are not a measure of parallel efficiency.",
          "Command: " + (COMMAND_TEXT or "`/work/venv-petsc/bin/python validation/fe_scaling.py " + " ".join(argv) + "`")
          + ". Raw rows: scaling_rows.jsonl (`--report-only --rows` rebuilds this file from them).", "",
          "## Cases", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    md += ["| " + " | ".join(_cell(r.get(c, "")) for c in cols) + " |" for r in rows]
    md += ["", "`t_*`: wall-clock s, max over ranks; `cpu_*`: process CPU time (user + system) of each rank in s",
           "(setup = PETSc fill + GAMG set-up). A rank's CPU time below its wall time means it waited for a core.",
           "", "## Strong scaling (same mesh, 1 -> 2 ranks)", "",
           "| element | dof | phase | 1 rank | 2 ranks | speed-up |", "|---|---|---|---|---|---|"]
    for r1 in rows:
        r2 = [r for r in rows if r["element"] == r1["element"] and r["n"] == r1["n"] and r["ranks"] == 2]
        if r1["ranks"] != 1 or not r2:
            continue
        r2 = r2[0]
        for ph in ("assembly", "refill", "gamg_setup", "solve", "solve_per_it"):
            a, b = r1[f"t_{ph}"], r2[f"t_{ph}"]
            md.append(f"| {r1['element']} | {r1['dof']} | {ph} | {a} | {b} | {a / b if b else float('nan'):.2f} |")
        md.append(f"| {r1['element']} | {r1['dof']} | CG iterations | {r1['iterations']} | {r2['iterations']} | |")
        if "cpu_solve" in r1 and "cpu_solve" in r2:
            a, b = sum(r1["cpu_solve"]), max(r2["cpu_solve"])
            md.append(f"| {r1['element']} | {r1['dof']} | solve CPU s (1 rank; max of 2 ranks) | {a:.1f} | {b:.1f} | "
                      f"{a / b if b else float('nan'):.2f} |")
        md.append(f"| {r1['element']} | {r1['dof']} | load average | {r1['load']} | {r2['load']} | |")
    md += ["", "## Weak scaling (CG iterations vs size and ranks)", "",
           "| element | dof | ranks | dof per rank | iterations |", "|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["element"], r["dof"], r["ranks"])):
        md.append(f"| {r['element']} | {r['dof']} | {r['ranks']} | {r['dof'] // r['ranks']} | {r['iterations']} |")
    md += ["", "## Memory per DOF (RSS increments, summed over ranks)", "",
           "| element | dof | ranks | mesh + replicated fields | assembler (elements, pattern, scatter) | "
           "PETSc matrix + GAMG | of which matrix (MatGetInfo nz x 12 B) | Krylov vectors + solve | total | "
           "mat_product_clear |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = per_dof(r)
        clear = r.get("mat_product_clear", "no (before 2026-12-16 22:00)")  # rows older than the default
        md.append(f"| {r['element']} | {r['dof']} | {r['ranks']} | {p['mesh']:.0f} | {p['assembler']:.0f} | "
                  f"{p['matrix+gamg']:.0f} | {p['matrix_petsc']:.0f} | {p['krylov']:.0f} | {p['total']:.0f} | "
                  f"{clear} |")
    md += ["", "2-rank set-up memory with and without `mat_product_clear` (the wrinkletk default since "
           "2026-12-16): scaling_mpi_memory.md."]
    md += ["", "## Estimate of the paper's run (12 M DOF)", "",
           "From the largest 1-rank case of each element (`estimate()` in validation/fe_scaling.py):",
           "memory per rank = distributed bytes/DOF (assembler + PETSc matrix + GAMG + Krylov) x 12 M / ranks",
           "+ the replicated part (mesh RSS increment + 20 Newton vectors of 8 B/DOF, held by every rank in",
           "this prototype) + 200 MB process base; 'distributed vectors' = without the replicated part (the",
           "next step of the prototype). CG iterations extrapolated with the measured growth its ~ dof^a.",
           "One Newton iteration = process CPU per DOF of (assembly + refill + 1/4 GAMG set-up + its x CG",
           "iteration) x 12 M / ranks: 'perfect' assumes perfect strong scaling, '50 %' half of it; run =",
           "400 Newton iterations (~60 increments x ~6, the order of our Fig. 4 runs). Node = 24 GiB, 80 %",
           "usable; 'ranks/node' = how many ranks of the prototype fit on one node by memory.", "",
           "| element | ranks | per rank (GiB), prototype | ranks/node | nodes | per rank (GiB), distributed vectors | "
           "nodes | CG its | Newton iteration (s) | run (h), perfect | run (h), 50 % |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    md += estimate(rows)
    atomic_write_text(out / "scaling.md", "\n".join(md) + "\n")


# ---------------------------------------------------------------------------- 2-rank memory study
MEMORY_VARIANTS = {  # name -> (PETSC_OPTIONS (global: GAMG's Galerkin products read them unprefixed), ranks)
    "wrinkletk default (mat_product_clear)": ("", (1, 2)),
    "PETSc default (products keep their data)": ("-mat_product_clear 0", (1, 2)),
    "allatonce PtAP + product clear": ("-matptap_via allatonce", (2,)),  # an MPIAIJ algorithm (1 rank: error 83)
}


def memory_study(python: str, ns: list[int], element: str, mu: float, rtol: float, eps_fraction: float,
                 timeout: float, out: Path, argv) -> list[dict]:
    """Why the PETSc set-up of 2 ranks takes 3x the memory of 1 rank: every ``MEMORY_VARIANTS``
    entry on 1 and 2 ranks of each mesh; writes scaling_mpi_memory.{csv,md}."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in ns:
        for name, (popts, ranks_of) in MEMORY_VARIANTS.items():
            for ranks in ranks_of:
                r = run_case(python, n, ranks, element, mu, rtol, eps_fraction, timeout, None, popts)
                d = per_dof(r)
                rows.append({"variant": name, "petsc_options": popts, "n": n, "element": element, "ranks": ranks,
                             "dof": r["dof"], "iterations": r["iterations"], "t_gamg_setup": r["t_gamg_setup"],
                             "cpu_setup_max": max(r["cpu_setup"]), "t_solve": r["t_solve"],
                             "setup_B_per_dof": round(d["matrix+gamg"]), "matrix_B_per_dof": round(d["matrix_petsc"]),
                             "total_B_per_dof": round(d["total"]), "load": r["load"]})
                print(json.dumps(rows[-1]), flush=True)
                write_memory_study(rows, out, argv, eps_fraction, mu, rtol)  # partial report after every case
    return rows


def write_memory_study(rows, out: Path, argv, eps_fraction, mu, rtol) -> None:
    from wrinkletk.fe.output import atomic_write_text, write_csv

    write_csv(out / "scaling_mpi_memory.csv", rows)
    md = ["# PETSc set-up memory on 2 ranks vs 1 (issue 7 item 4)", "",
          f"Command: `{Path(sys.executable).name} validation/fe_scaling.py {' '.join(argv)}`; Hex8 unless stated, "
          f"load {eps_fraction} eps_c, mu_ratio {mu:g}, rtol {rtol:g}; RSS increments summed over the ranks "
          "(as scaling.md); set-up = matrix fill + GAMG set-up; times wall-clock (upper bounds, the load average "
          "is in the CSV).", "",
          "| variant | PETSC_OPTIONS | DOF | ranks | CG its | GAMG set-up (s) | set-up CPU (s, max rank) | "
          "set-up B/DOF | of which matrix | total B/DOF |", "|---|---|---|---|---|---|---|---|---|---|"]
    for x in rows:
        md.append(f"| {x['variant']} | `{x['petsc_options'] or '(none)'}` | {x['dof']} | {x['ranks']} | "
                  f"{x['iterations']} | {x['t_gamg_setup']:.2f} | {x['cpu_setup_max']:.2f} | {x['setup_B_per_dof']} | "
                  f"{x['matrix_B_per_dof']} | {x['total_B_per_dof']} |")
    md += ["", MEMORY_FINDINGS]
    atomic_write_text(out / "scaling_mpi_memory.md", "\n".join(md) + "\n")


MEMORY_FINDINGS = """Reading: PETSc's parallel (MPIAIJ) Galerkin product P^T A P keeps its intermediate data
(the rows of P from other ranks, the local products) attached to the coarse matrix, for a numeric
reuse of the product with new values. GAMG without interpolation reuse (ours) builds a new
hierarchy at every set-up and never makes that reuse, so the data only costs memory. The serial
product keeps no such data, hence the 1-rank / 2-rank gap. `-mat_product_clear` frees it after
every product (PetscMalloc peak, measured once by adding `-memory_view -malloc_debug` to PETSC_OPTIONS:
45.7 k DOF, 2 ranks 430 -> 292 MB; 1 rank 166 MB) at no cost in set-up time or iterations: wrinkletk.fe.petsc_solver sets it
(GLOBAL_DEFAULTS) unless PETSC_OPTIONS gives it. The `allatonce` PtAP saves more memory but makes
the GAMG set-up several times slower (table): not used. The rest of the 2-rank excess (~2x of 1 rank after the
fix) is the parallel hierarchy itself (off-diagonal blocks, ghost maps and scatters of every
level) and was not broken down further."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, default=8, help=argparse.SUPPRESS)
    ap.add_argument("--element", default="hex8", choices=["hex8", "hex20"])
    ap.add_argument("--mu", type=float, default=100.0)
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--eps-fraction", type=float, default=0.9, help="load as a fraction of the theory eps_c")
    ap.add_argument("--strong", type=int, nargs="*", default=[48], help="n of the strong-scaling meshes (1 and 2 ranks)")
    ap.add_argument("--weak", type=int, nargs="*", default=[16, 23], help="n of the weak-scaling pair (1 rank, 2 ranks)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[8, 16, 32], help="1-rank sizes for the iteration growth")
    ap.add_argument("--hex20", type=int, nargs="*", default=[6, 10], help="hex20 1-rank sizes (and 2 ranks on the last)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--extra", help="JSON lines of cases run before (the --worker output, one per line) to include")
    ap.add_argument("--report-only", action="store_true", help="rebuild the report from --rows (JSON lines)")
    ap.add_argument("--rows", help="with --report-only: JSON lines of all cases")
    ap.add_argument("--out", default=str(HERE / "report-full" / "fe"))
    ap.add_argument("--options", default="{}", help="JSON dict of PETSc options for the solver (on top of its defaults)")
    ap.add_argument("--study", type=int, nargs="*", help="GAMG study (1 process) on these n; writes scaling_gamg.*")
    ap.add_argument("--fractions", type=float, nargs="*", default=[0.9, 0.5], help="study: loads / eps_c")
    ap.add_argument("--variants", nargs="*", default=list(GAMG_VARIANTS), help="study: names of GAMG_VARIANTS")
    ap.add_argument("--command-text", default="", help="report: the commands that produced the rows")
    ap.add_argument("--memory-study", type=int, nargs="*", help="2-rank memory study on these n (MEMORY_VARIANTS); "
                    "writes scaling_mpi_memory.*")
    a = ap.parse_args(argv)
    global COMMAND_TEXT
    COMMAND_TEXT = a.command_text
    options = json.loads(a.options)
    if a.worker:
        res = worker(a.n, a.element, a.mu, a.rtol, a.eps_fraction, options=options)
        if res:
            print(json.dumps(res))
        return 0
    argv = sys.argv[1:] if argv is None else argv
    if a.study:
        rows = []
        for n in a.study:
            rows += study(n, a.element, a.mu, a.rtol, a.fractions, a.variants)
            write_study(rows, Path(a.out), argv)
        return 0
    py = sys.executable
    if a.memory_study:
        memory_study(py, a.memory_study, a.element, a.mu, a.rtol, a.eps_fraction, a.timeout, Path(a.out), argv)
        return 0
    cases = [(n, 1, a.element) for n in a.sizes]
    if len(a.weak) == 2:
        cases += [(a.weak[0], 1, a.element), (a.weak[1], 2, a.element)]
    for n in a.strong:
        cases += [(n, 1, a.element), (n, 2, a.element)]
    cases += [(n, 1, "hex20") for n in a.hex20]
    if a.hex20:
        cases.append((a.hex20[-1], 2, "hex20"))
    rows, seen = [], set()
    if a.report_only:
        rows = [json.loads(x) for x in Path(a.rows).read_text().splitlines() if x.strip()]
        cases = []
    if a.extra:
        rows += [json.loads(x) for x in Path(a.extra).read_text().splitlines() if x.strip()]
    if a.report_only:
        write_report(rows, Path(a.out), argv)
    for n, p, e in cases:
        if (n, p, e) in seen:
            continue
        seen.add((n, p, e))
        row = run_case(py, n, p, e, a.mu, a.rtol, a.eps_fraction, a.timeout, options)
        rows.append(row)
        print(json.dumps(row), flush=True)
        write_report(rows, Path(a.out), argv)  # partial report after every case
    return 0


if __name__ == "__main__":
    sys.exit(main())
