"""Assembly throughput measurement (used by ``wrinkletk bench assembly`` and validation/bench_fe_assembly.py).

Times one pass of energy + residual + tangent (and a residual-only pass) on a structured
bilayer box with dx = 1 h, 3 film layers, substrate graded x1.3 downwards and capped at dx,
at F = diag(1, 1, l)-like states (the film expanded, u = 0).  Wall-clock minimum of
``repeats`` runs after one warm-up (the warm-up also triggers or loads the Numba cache).
Timings on a shared machine are upper bounds.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from .assembly import Assembler
from .elements import element_rule
from .mesh import box_mesh


def bench_mesh(element: str, n_elements: int):
    """Box with n x n columns and depth n/2 (dx = 1), about ``n_elements`` elements."""
    # nz ~ 3 film + ~ (depth growth layers); solve n^2 nz(n) ~ target by a few trials
    best = None
    for n in range(2, 400):
        m_nz = len(box_mesh_levels(n)) + 3
        if best is None or abs(n * n * m_nz - n_elements) < abs(best[1] - n_elements):
            best = (n, n * n * m_nz)
        if n * n * m_nz > n_elements:
            break
    n = best[0]
    return box_mesh(float(n), float(n), n / 2.0, n, n, element=element, film_layers=3, grading=1.3, max_aspect=1.0)


def box_mesh_levels(n: int):
    from .mesh import substrate_levels
    return substrate_levels(n / 2.0, 1.0 / 3.0, 1.3, 1.0)


def assembly_benchmark(rule_name: str, n_elements: int = 20000, repeats: int = 3, eps_p: float = 0.05) -> dict:
    """Figures for one element rule: elements, DOF, seconds and us per element, DOF/s, memory."""
    rule = element_rule(rule_name)
    mesh = bench_mesh(rule.mesh_element, n_elements)
    nel, ndof = mesh.n_elements, mesh.n_dof
    t0 = time.perf_counter()
    asm = Assembler(mesh, rule)
    t_setup = time.perf_counter() - t0
    asm.set_layers(mu_f=10.0, K_over_mu=20.0, eps_p=eps_p)
    u = np.zeros((mesh.n_nodes, 3))
    u[:, 2] = np.where(mesh.X[:, 2] > 0, 0.1 * mesh.X[:, 2], 0.0)
    asm.assemble(u)
    asm.assemble(u, tangent=False)
    tt, tr = [], []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter(); asm.assemble(u); tt.append(time.perf_counter() - t0)
        t0 = time.perf_counter(); asm.assemble(u, tangent=False); tr.append(time.perf_counter() - t0)
    t_tan, t_res = min(tt), min(tr)
    return {
        "element": rule_name,
        "quadrature_points": rule.nq,
        "elements": nel,
        "dof": ndof,
        "threads": 1 if nel < Assembler.serial_below else numba.get_num_threads(),
        "colours": asm.n_colours,
        "setup_s": t_setup,
        "tangent_s": t_tan,
        "tangent_us_per_element": 1e6 * t_tan / nel,
        "tangent_elements_per_s": nel / t_tan,
        "tangent_dof_per_s": ndof / t_tan,
        "residual_s": t_res,
        "residual_us_per_element": 1e6 * t_res / nel,
        "nnz_per_row": 9 * asm.indices.size / ndof,
        "matrix_MiB": asm.data.nbytes / 2 ** 20,
        "scatter_MiB": asm.scat.nbytes / 2 ** 20,
        "repeats": repeats,
        "finite": bool(math.isfinite(asm.assemble(u))),
    }
