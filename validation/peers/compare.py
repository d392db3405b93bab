"""wrinkletk FE vs FEniCSx on the same bilayer box, mesh and load steps (issue 5, item 10; benchmark).

One command runs both: our Newton (wrinkletk.fe.newton, Hex20 = C3D20, CG + p-multigrid or
another --solver) in this process, and validation/peers/fenicsx_bilayer.py (dolfinx 0.5.2,
Q2 hex, CG + GAMG with the rigid-body near-nullspace) as a subprocess under Debian's
/usr/bin/python3, exchanging data through npz files.  Problem: mu_ratio (default 5, energy
per expanded volume), L x L box with dx = lambda_c / epw, depth = ``--depth-wavelengths``
lambda_c, graded substrate (x1.3 up to ``--max-aspect`` dx), 3 film layers, rollers, 1 %
top noise (seed 0); static Newton through the load steps eps_p = fractions of eps_c
(default 0.5, 0.8, 0.95: below onset, so both solvers have one well-defined equilibrium),
each started from the previous solution plus the increment of the exact homogeneous state.

Reported per Newton iteration (CSV + markdown in --report): assembly, preconditioner set-up,
solve time and Krylov iterations for both codes, and the final difference of u at the
top-surface nodes (corners and mid-edge nodes, relative to the largest inhomogeneous
deflection).  The two discretisations differ (Hex20 serendipity vs Q2 = 27-node Lagrange),
so the difference is a discretisation difference, not round-off.  Times on 2 shared cores:
upper bounds, load averages recorded.

    .venv/bin/python validation/peers/compare.py [--L 10] [--epw 10] [--solver pmg] [--report validation/report/fe]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from wrinkletk import material, theory
from wrinkletk.threads import blas_threads
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import solver_for_mesh
from wrinkletk.fe.newton import newton
from wrinkletk.fe.output import atomic_write_text, write_csv
from wrinkletk.fe.states import homogeneous_displacement

PEER = Path(__file__).with_name("fenicsx_bilayer.py")
PEER_PYTHON = "/usr/bin/python3"


class Timed:
    """Wrap a linear solver: record set-up and solve times per call."""

    def __init__(self, solver):
        self.s, self.setup_t, self.solve_t, self.its = solver, [], [], []

    @property
    def info(self):
        return self.s.info

    @property
    def rtol(self):  # Newton's inexact steps raise the Krylov tolerance temporarily (newton.linear_tolerance)
        return self.s.rtol

    @rtol.setter
    def rtol(self, value):
        self.s.rtol = value

    def __getattr__(self, name):  # the rest of the LinearSolver contract: the wrapped solver's
        return getattr(self.s, name)

    def setup(self, A):
        t = time.perf_counter()
        self.s.setup(A)
        self.setup_t.append(time.perf_counter() - t)

    def solve(self, b):
        t = time.perf_counter()
        x = self.s.solve(b)
        self.solve_t.append(time.perf_counter() - t)
        self.its.append(int(self.s.info.get("iterations", 1)))
        return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu", type=float, default=5.0)
    ap.add_argument("--L", type=float, default=10.0)
    ap.add_argument("--epw", type=float, default=10.0)
    ap.add_argument("--depth-wavelengths", type=float, default=1.0)
    ap.add_argument("--max-aspect", type=float, default=2.0)
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.5, 0.8, 0.95])
    ap.add_argument("--solver", default="pmg")
    ap.add_argument("--rtol", type=float, default=1e-8, help="Newton tolerance (relative residual)")
    ap.add_argument("--ksp-rtol", type=float, default=1e-8)
    ap.add_argument("--report", default="validation/report/fe")
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    on = theory.onset(a.mu)
    Kr, ep = 20.0, "expanded"
    nx = fm.in_plane_divisions(a.L, on.wavelength, a.epw)
    depth = a.depth_wavelengths * on.wavelength
    m = fm.box_mesh(a.L, a.L, depth, nx, nx, element="hex20", film_layers=3, grading=1.3,
                    max_aspect=a.max_aspect, noise=0.01, seed=0)
    rule = el.element_rule("hex20")
    asm = fa.Assembler(m, rule)
    fixed = bcs.roller_dofs(m)
    steps = []
    for f in a.fractions:
        eps = f * on.eps_c
        mu_f, K_f, g_f = material.layer_constants(a.mu, Kr * a.mu, eps, ep)
        steps.append((eps, mu_f, K_f, g_f, theory.homogeneous_state(eps, a.mu, Kr, ep).l))
    # top corner noise as a (ny+1, nx+1) grid on the plain lattice
    top = m.sets["top"]
    lat = m.lattice[top]
    corner = (lat % 2 == 0).all(axis=1)
    dz = np.zeros((nx + 1, nx + 1))
    dz[lat[corner, 1] // 2, lat[corner, 0] // 2] = m.X[top[corner], 2] - 1.0
    rows = []
    # ---------------------------------------------------------------- ours
    # the FE model's configuration of the backend (for_mesh: pmg's coarse LU threshold, line smoother), CG
    solver = Timed(solver_for_mesh(a.solver, m, None, m.X, **({"rtol": a.ksp_rtol, "krylov": "cg"}
                                                             if a.solver in ("pmg", "amg") else {})))
    asm_t = []
    orig = asm.assemble

    def timed_assemble(u, tangent=True):
        t = time.perf_counter()
        E = orig(u, tangent)
        asm_t.append((time.perf_counter() - t, tangent))
        return E

    asm.assemble = timed_assemble
    orig(np.zeros((m.n_nodes, 3)), True)  # JIT warm-up, not timed
    u = np.zeros((m.n_nodes, 3))
    l_prev = 1.0
    t_ours = time.perf_counter()
    limits = blas_threads()  # as in an FE model run (wrinkletk.threads)
    limits.__enter__()
    for s, (eps, *_c, l) in enumerate(steps):
        asm.set_layers(mu_f=a.mu, K_over_mu=Kr, eps_p=eps, energy_per=ep)
        u = u + homogeneous_displacement(m, l) - homogeneous_displacement(m, l_prev)
        l_prev = l
        n0 = len(solver.setup_t)
        a0 = len(asm_t)
        r = newton(asm, u, fixed, solver, rtol=a.rtol, atol=1e-13 * a.mu, max_iter=30)
        if not r.converged:
            raise SystemExit(f"wrinkletk Newton did not converge at step {s}")
        u = r.u
        tang = [t for t, tg in asm_t[a0:] if tg]
        for it in range(len(solver.setup_t) - n0):
            rows.append({"code": "wrinkletk", "step": s, "eps_p": round(eps, 6), "newton_it": it,
                         "residual": r.history[it]["res"], "assembly_s": round(tang[it], 4),
                         "pc_setup_s": round(solver.setup_t[n0 + it], 4), "solve_s": round(solver.solve_t[n0 + it], 4),
                         "krylov_its": solver.its[n0 + it]})
    limits.__exit__(None, None, None)
    t_ours = time.perf_counter() - t_ours
    ours_dof = asm.n_dof
    # ---------------------------------------------------------------- peer
    tmp = Path(tempfile.mkdtemp(prefix="wrinkletk-peer-"))
    inp, outp = tmp / "in.npz", tmp / "out.npz"
    pts = m.X[top]
    np.savez(inp, Lx=a.L, Ly=a.L, nx=nx, ny=nx, z_levels=m.z_levels, h=1.0, top_dz=dz,
             steps=np.array([c[1:] for c in steps]), K_over_mu=Kr, rtol=a.rtol, atol=1e-13 * a.mu,
             ksp_rtol=a.ksp_rtol, points=pts)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["OMP_NUM_THREADS"] = "1"
    t_peer = time.perf_counter()
    pr = subprocess.run([PEER_PYTHON, str(PEER), str(inp), str(outp)], capture_output=True, text=True, env=env)
    t_peer = time.perf_counter() - t_peer
    if pr.returncode != 0:
        print(pr.stdout, pr.stderr, file=sys.stderr)
        raise SystemExit("peer run failed")
    z = np.load(outp)
    for s, it, res, ta, tp, ts, kits, _ in z["rows"]:
        if tp == 0.0 and ts == 0.0 and kits == 0:
            continue  # the converged residual check of a step
        rows.append({"code": "fenicsx", "step": int(s), "eps_p": round(steps[int(s)][0], 6), "newton_it": int(it),
                     "residual": res, "assembly_s": round(ta, 4), "pc_setup_s": round(tp, 4),
                     "solve_s": round(ts, 4), "krylov_its": int(kits)})
    # ---------------------------------------------------------------- comparison
    u_hom = homogeneous_displacement(m, steps[-1][4])
    ours_top = u[top]
    peer_top = z["u_points"]
    w_ours = ours_top[:, 2] - u_hom[top, 2]
    scale = float(np.abs(w_ours).max())
    diff = np.abs(ours_top - peer_top).max(axis=1)
    load = os.getloadavg()[0]

    def per_it(code, key):
        v = [r[key] for r in rows if r["code"] == code]
        return float(np.mean(v)) if v else float("nan")

    summ = []
    for code, dof, wall in (("wrinkletk", ours_dof, t_ours), ("fenicsx", int(z["dof"]), t_peer)):
        n_it = sum(1 for r in rows if r["code"] == code)
        summ.append({"code": code, "dof": dof, "newton_iterations": n_it,
                     "assembly_s_per_it": round(per_it(code, "assembly_s"), 4),
                     "pc_setup_s_per_it": round(per_it(code, "pc_setup_s"), 4),
                     "solve_s_per_it": round(per_it(code, "solve_s"), 4),
                     "krylov_its_per_it": round(per_it(code, "krylov_its"), 1),
                     "time_per_newton_it_s": round(per_it(code, "assembly_s") + per_it(code, "pc_setup_s")
                                                   + per_it(code, "solve_s"), 4),
                     "wall_s": round(wall, 2), "load_avg_1min": round(load, 2)})
    ratio = summ[0]["time_per_newton_it_s"] / summ[1]["time_per_newton_it_s"]
    print(f"mesh {nx} x {nx} x {m.shape[2]}, {m.n_elements} hex elements; wrinkletk {ours_dof} DOF (Hex20), "
          f"fenicsx {int(z['dof'])} DOF (Q2), dolfinx {z['version']}, PETSc {z['petsc']}")
    for s_ in summ:
        print(s_)
    print(f"time per Newton iteration wrinkletk / fenicsx = {ratio:.2f}")
    print(f"final top-surface displacement difference: max {diff.max():.3e}, rms {np.sqrt(np.mean(diff**2)):.3e}; "
          f"largest inhomogeneous deflection {scale:.3e} (relative max difference {diff.max() / scale:.2e})")
    rep = Path(a.report)
    rep.mkdir(parents=True, exist_ok=True)
    tag = a.tag or f"L{int(a.L)}"
    write_csv(rep / f"peer_compare_{tag}_iterations.csv", rows)
    write_csv(rep / f"peer_compare_{tag}.csv", summ)
    keys = list(summ[0])
    md = [f"# wrinkletk vs FEniCSx ({tag})", "",
          f"Command: `.venv/bin/python validation/peers/compare.py {' '.join(argv if argv is not None else sys.argv[1:])}`", "",
          f"mu_ratio {a.mu}, box {a.L} x {a.L} x {depth:.3f} h, mesh {nx} x {nx} x {m.shape[2]} ({m.n_elements} hex), "
          f"load steps eps_p = {[round(s_[0], 5) for s_ in steps]} (fractions {a.fractions} of eps_c), Newton rtol "
          f"{a.rtol}, Krylov rtol {a.ksp_rtol}; dolfinx {z['version']}, PETSc {z['petsc']}, serial.", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(s_[k]) for k in keys) + " |" for s_ in summ]
    md += ["", f"Time per Newton iteration wrinkletk / FEniCSx: **{ratio:.2f}** (targets: <= 0.05 at L >= 20 h, issue 16; <= 0.33, issue 5).",
           f"Final top-surface displacement difference (Hex20 vs Q2): max {diff.max():.3e} h, rms "
           f"{np.sqrt(np.mean(diff**2)):.3e} h; largest inhomogeneous deflection {scale:.3e} h.",
           "2 shared cores: times are upper bounds."]
    atomic_write_text(rep / f"peer_compare_{tag}.md", "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
