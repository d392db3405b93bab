"""The FE model of a scene: Scene -> mesh, load path, stabilised incremental solution -> snapshots.

Load path (:mod:`wrinkletk.loadpath`, ``loading.protocol``): the pseudo time t of
:func:`.loading.march` is mapped to (eps_p, stretch_y) by the scene's load path, whose analysis
steps give the snapshot targets.  The y-stretch s moves the y walls, u_y(Ly) = s Ly; on a
periodic box (``fe.boundary = "periodic"``) it is the imposed mean strain <du_y/dY> = s,
applied through the periodic jump u(X, Ly, Z) = u(X, 0, Z) + s Ly e_y
(:func:`.bcs.make_jump_assembler`), not through walls.  Side walls and bottom on rollers (or
periodic sides).

Warm start (``from_reduced``, :mod:`.warmstart`): the run starts at the
eps_p of the reduced snapshot at or below the first of ``loading.eps_p`` with the reduced
surface field mapped onto the mesh (decaying into the substrate with the exact half-space
profile of each Fourier mode) on top of the homogeneous state of that load; the march then
continues from there (a static solve at the start load if it is a snapshot target).

Every increment starts from the exact homogeneous state of the new load
(:func:`.states.homogeneous_displacement_stretched`: film F = diag(1, 1+s, l_f), substrate
diag(1, 1+s, l_s), P_33 = 0 in each layer), which also gives the prescribed wall
displacements.  Viscous stabilisation (``fe.stabilize`` = dissipated-energy fraction,
:mod:`.stabilize`), calibrated at the first increment of each step; snapshots are
relaxed to static equilibrium (:func:`.loading.march`).  A checkpoint is written after
every converged increment and every snapshot, so ``resume=True`` continues a killed run
from its last increment with the same state (u, t, c, dissipated energy, next increment).
"""

from __future__ import annotations

import json
import math
import sys
import time
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np

from .. import material, theory
from ..errors import InputError, SolverError
from ..results import Layout, Result, Snapshot, plot_pattern, write_snapshot, write_summary
from ..loadpath import load_path
from ..scene import Scene
from . import output as fo
from .assembly import Assembler
from .bcs import expand_field, make_jump_assembler, periodic_dofs, periodic_node_map, reduce_field, roller_dofs
from .elements import element_rule
from .linsolve import make_solver
from .loading import LoadPoint, march, run_statistics
from .mesh import scene_mesh, scene_mesh_size
from .stabilize import Stabilization
from .states import homogeneous_displacement_stretched, layer_thickness_stretch

DIRECT_BELOW = 60_000  # fe.solver = "auto": sparse LU below this many DOF (else pmg for hex20, amg for hex8)
PMG_COARSE_DIRECT_BELOW = 30_000  # pmg: sparse LU of the Hex8 coarse operator below this many coarse DOF
RULE_OF = {"hex20": "hex20", "hex8": "hex8fbar"}
CHECKPOINT = "checkpoint.npz"
FE_LAYOUT = Layout(stem=lambda i, snap: f"snapshot_{i:03d}", plot=plot_pattern, relative=True)  # names relative to out


def available_memory() -> int:
    """MemAvailable of /proc/meminfo in bytes (Linux); a large number if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 50


# Memory model (bytes), an upper bound of the peak resident set size measured by validation/fe_memory.py
# (validation/report/fe/fe_memory.md: Hex20/Hex8, mu_ratio 5, L x L x 1.5 wavelengths, rollers, before
# and past the onset).  B/blk = bytes per 3x3 block of the tangent's BSR pattern.
BASE_BYTES = 280e6  # interpreter, numpy/scipy/numba/pyamg, the compiled kernels after their first use,
#                     analysis and matplotlib for the snapshot PNGs (measured: 195 MB after the assembly
#                     kernels, 211 MB after a tiny indefinite p-MG solve, 241 MB after the plot module drew a
#                     figure, 255 MB peak of a whole 1.2k-DOF bench_fe_fig4.py run with its PNG)
HEAP_FACTOR = 0.15  # a whole run holds more than the arrays counted: freed temporaries stay in the malloc heap
#                     (fragmentation over thousands of set-ups and solves); measured: the non-base peak of the
#                     full L = 10 h / 20 h Fig. 4-like runs is 1.14 / 1.10 x that of the two-solve case of
#                     validation/fe_memory.py on the same mesh
FIELD_BYTES_PER_NODE = 1024  # mesh, pattern pointers, per-element data, u / Newton / march copies (measured
#                              0.7 - 1.1 kB per node in the build stage)
VECTOR_BYTES_PER_DOF = 40 * 8  # ~40 float64 vectors of n: Newton, MINRES / CG, Chebyshev, the line search
SHIFTED_BYTES_PER_BLOCK = 2 * 72  # iterative kinds: M_f on the pattern (_metric_data) + the values of
#                                   A + sigma M_f (_set_operator), held once an indefinite tangent was met
DIRICHLET_MASK_BYTES_PER_BLOCK = 1  # krylov.dirichlet_mask: two float64 vectors (read from the BSR blocks; until
#                                     2026-12-16 a CSR copy of A and its abs(), 216 B/blk)
GALERKIN_BYTES_PER_BLOCK = 60  # pmg build_coarse in BSR: A P (0.39 x the blocks of A, 76 B each) + R A P and its
#                                symmetrisation (measured peak 57 B/blk at 31k DOF; with the fine CSR copy it
#                                was 150 B/blk until 2026-12-16)
METRIC_TRANSIENT_BYTES_PER_BLOCK = 72 + 8 + 24  # _metric_data: the copy of M, rows, one mask (in place since
#                                                 2026-12-16; the two products were 2 x 72 B/blk more)
PMG_FINE_BYTES_PER_NODE = 2 * 12 * 3 * 1.75 + 2 * 72  # P and R (1.75 corner entries per node and DOF) +
#                                                     the Chebyshev block diagonal and its inverse
AMG_HIERARCHY = 1.5  # pyamg SA hierarchy (P, R, coarse levels, B, smoother data) / values of its finest
#                      operator, without the coarsest level's dense solve (measured 1.0 on a Hex8 tangent,
#                      1.3 on the p-MG Hex8 coarse operator)
PYAMG_MAX_COARSE = 500  # max_coarse of AMGSolver / PMultigrid: pyamg stops at <= 500 aggregates of 6 rigid-body
#                         modes, i.e. a coarsest level of up to 3000 DOF, solved by a dense pseudo-inverse
PYAMG_COARSEST_FRACTION = 0.11  # coarse DOF / fine DOF of one aggregation (6 modes per ~27-node aggregate,
#                                 more on small boxes (boundary aggregates): measured 0.086 on a 28k-DOF Hex8
#                                 tangent, 0.092 on an 8.2k-DOF p-MG coarse operator, 0.103 - 0.105 at 2.7k - 4.6k)
PINV_TRANSIENT = 6.0  # scipy.linalg.pinv of the dense coarsest level: SVD copies and work, in n_cs^2 float64
#                       (measured 5.5: +260 MB for 2430 DOF; its result, n_cs^2 float64, is kept)
LU_BYTES_PER_NNZ = 26.0  # SuperLU (scipy splu) of the Hex20 tangent during its factorisation, per nonzero of
#                          L + U (24.2 - 26.1, incl. the CSC copy and the work space)
LU_KEPT_BYTES_PER_NNZ = 17.0  # the previous factor, alive while the next Newton iteration refactorises
#                               (measured 15.5 - 16.6: the peak of the 2nd set-up is 41 - 43 B per nonzero)
LU_BYTES_PER_NNZ_COARSE = 15.0  # the same for the Hex8 coarse operator of pmg (14.9 at 20k coarse DOF)
LU_KEPT_BYTES_PER_NNZ_COARSE = 10.0  # the previous coarse factor during a rebuild (2/3 as for the fine LU)
LU_FILL = {20: (0.102, 2.0), 8: (1.9, 5.0 / 3.0)}  # nnz(L + U) = c n^p, n = DOF, COLAMD on a box mesh on
#   rollers, the upper envelope of the measured fills over the box shapes (validation/report/fe/fe_memory.md):
#   Hex20 tangents 1.14e6 at 3.7k DOF ... 16.0e6 at 12.6k (0.81 - 0.99 of the law), 39.8e6 at 24.8k, 120.8e6
#   at 42.4k (tall boxes: 0.64 - 0.66); Hex8 (F-bar tangents, p-MG coarse operators; ~ n^(5/3) = n x the
#   slice n^(2/3) of a cube) 0.71e6 at 2.7k, 1.42e6 at 3.4k (0.97), 5.3e6 - 5.5e6 at 8.2k, 10.7e6 at 12.9k,
#   23.1e6 at 20.4k (0.72 - 0.86)
LU_FILL_SLICE = {20: (0.52, 1.137)}  # Hex20 with the box shape: nnz(L + U) = c n F^a, F = n / max(nx, ny, nz)
#   the DOF of a slice across the longest axis (the front of the elimination): the same measurements within
#   1.00 - 1.06.  Not for Hex8: small tall boxes (7 x 7 x 13, 8 x 8 x 13) fill 1.3 - 1.6 x n F there, cubes 1.0
LU_FILL_PERIODIC = 2.0  # periodic identification closes the graph into a torus: larger separators
#                         (Hex8, 19.4k DOF periodic: 1.40 GB peak RSS, ~ 1.9 x the old roller law)


def lu_fill(n_dof: float, periodic: bool = False, npe: int = 20, shape: tuple | None = None) -> float:
    """Nonzeros of L + U of a sparse LU (COLAMD) of a box-mesh tangent with n_dof unknowns
    (npe 8 also for the p-MG Hex8 coarse operator), x LU_FILL_PERIODIC on a periodic box.

    c n^p (LU_FILL[npe]): the upper envelope over the measured box shapes.  Hex20 with ``shape`` =
    (nx, ny, nz) elements: the smaller of that and c n F^a (LU_FILL_SLICE[20]), F = n /
    max(nx, ny, nz) the DOF of a slice across the longest axis: an elimination that sweeps a
    grid along one axis with a front of one slice fills ~ n F (band/envelope orderings of grid
    problems, George & Liu, *Computer Solution of Large Sparse Positive Definite Systems*, 1981);
    a = 1.137 is fitted to the measured fills (validation/report/fe/fe_memory.md).  Both laws bound
    every measured fill, so does the smaller one."""
    k = 20 if npe == 20 else 8
    c, p = LU_FILL[k]
    n = float(n_dof)
    fill = c * n ** p
    if shape is not None and k in LU_FILL_SLICE:
        c, a = LU_FILL_SLICE[k]
        fill = min(fill, c * n * (n / max(1, *shape)) ** a)
    return fill * (LU_FILL_PERIODIC if periodic else 1.0)


def memory_estimate(nodes: int, elements: int, npe: int, solver: str, stabilized: bool, jump: bool = False,
                    corner_nodes: int | None = None, periodic: bool = False,
                    coarse_direct_below: int = PMG_COARSE_DIRECT_BELOW, shape: tuple | None = None) -> dict:
    """Peak memory in bytes, from the counts of the mesh (before building anything): an upper
    bound of the peak resident set size of a run, past the onset included.

    Counts (measured and derived in validation/report/fe/fe_memory.md, validation/fe_memory.py):
    n = 3 nodes DOF; nnzb = BSR blocks ~ 51 per node for Hex20 (measured 51.8 on 10.4k nodes),
    27 for Hex8; K = 72 nnzb, the bytes of the tangent's values.  Parts:

    - base: BASE_BYTES (the Python process, its libraries, the compiled kernels, matplotlib);
    - tangent: K + 4 B index per block; mass (stabilised): K; scatter: the int32 map 4 npe^2 B
      per element; mesh_fields: FIELD_BYTES_PER_NODE; jump (periodic box with a mean strain): one
      more mesh-level tangent;
    - direct: solver = LU factors during a refactorisation, (LU_BYTES_PER_NNZ +
      LU_KEPT_BYTES_PER_NNZ) x :func:`lu_fill` (n) (the factor being built and the previous one:
      every Newton iteration refactorises) + the vectors; ``shape`` = (nx, ny, nz) elements selects
      the shape-aware fill law of :func:`lu_fill` (tighter), else the envelope over shapes;
    - iterative (pmg, amg), past the onset (the tangent indefinite, :class:`.linsolve._IterativeSolver`):
      shifted = 2 K (M_f on the pattern of A and the values of A + sigma M_f); transient = the
      largest temporary, max(Galerkin product (pmg: A P and R A P in BSR, 60 B/blk), dirichlet
      mask (1 B/blk) - shifted, _metric_data (104 B/blk) - shifted) (the last two happen
      before the shifted arrays exist); solver = the hierarchies, counted twice (a rebuild
      builds the new one while the old one is alive) + the vectors:
        pmg: P, R and Chebyshev data (PMG_FINE_BYTES_PER_NODE), the coarse Galerkin operator
        Kc (27 blocks of 76 B per corner node) and either its LU, (LU_BYTES_PER_NNZ_COARSE +
        LU_KEPT_BYTES_PER_NNZ_COARSE) x :func:`lu_fill` (coarse DOF, Hex8) (the factor being
        built + the previous one; coarse DOF below ``coarse_direct_below``), or 2 x its SA
        hierarchy (AMG_HIERARCHY x Kc + the dense
        pseudo-inverse of the coarsest level, 8 n_cs^2 B, n_cs = min(6 PYAMG_MAX_COARSE,
        PYAMG_COARSEST_FRACTION x coarse DOF); + Kc for the pyamg set-up temporaries; the
        pseudo-inverse's SVD, PINV_TRANSIENT x 8 n_cs^2 B, is one more candidate of transient);
        amg: 2 x (the SA hierarchy of the fine operator, AMG_HIERARCHY x K, + the coarsest
        level's pseudo-inverse, n_cs from n) + the rigid-body modes (6 n float64), transient
        max(dirichlet mask - shifted, the pyamg set-up ~ K, the SVD of the coarsest level).
    "petsc" (its solver part is replaced by :func:`.distributed.petsc_solver_bytes`): the SA
    hierarchy once, 1.5 K + the CSR copy + the vectors (no shifted path: CG + GAMG).

    - heap (direct, pmg, amg): HEAP_FACTOR x the sum of the parts above but base (what the malloc
      heap keeps of the freed temporaries over a whole run).

    Keys: base, tangent, mass, scatter, mesh_fields, (jump), solver, for pmg / amg also shifted
    and transient, for direct / pmg / amg heap; total = their sum.  Checked against peak RSS in
    validation/report/fe/fe_memory.md (estimate / measured peak 1.02 - 1.44 on the past-onset
    cases and runs there; 1.5 - 2.6 on processes that only set up and solve once before the onset)
    and by tests/test_fe_memory.py (the parts >= the arrays a built solver holds).
    """
    bpr = 51 if npe == 20 else 27
    nnzb = nodes * bpr
    n = 3 * nodes
    K = 72 * nnzb
    parts = {"base": BASE_BYTES, "tangent": K + 4 * nnzb, "mass": K if stabilized else 0,
             "scatter": 4 * npe * npe * elements, "mesh_fields": FIELD_BYTES_PER_NODE * nodes}
    if jump:  # periodic box with a mean strain: a mesh-level tangent + residual besides the folded one
        parts["jump"] = K + 4 * nnzb + 4 * npe * npe * elements
    vectors = VECTOR_BYTES_PER_DOF * n
    shifted = SHIFTED_BYTES_PER_BLOCK * nnzb
    before_shift = max(DIRICHLET_MASK_BYTES_PER_BLOCK, METRIC_TRANSIENT_BYTES_PER_BLOCK) * nnzb - shifted
    if solver == "direct":
        parts["solver"] = (LU_BYTES_PER_NNZ + LU_KEPT_BYTES_PER_NNZ) * lu_fill(n, periodic, npe, shape) + vectors
    elif solver == "pmg":
        nc = 3 * (corner_nodes if corner_nodes is not None else nodes // 4)
        Kc = 72 * 27 * nc // 3
        pinv = 0.0
        if nc < coarse_direct_below:
            coarse = (LU_BYTES_PER_NNZ_COARSE + LU_KEPT_BYTES_PER_NNZ_COARSE) * lu_fill(nc, periodic, 8, shape)
        else:
            n_cs = min(6 * PYAMG_MAX_COARSE, PYAMG_COARSEST_FRACTION * nc)
            coarse = (2 * AMG_HIERARCHY + 1) * Kc + 2 * 8 * n_cs**2
            pinv = PINV_TRANSIENT * 8 * n_cs**2
        parts["shifted"] = shifted
        parts["transient"] = max(GALERKIN_BYTES_PER_BLOCK * nnzb, before_shift, pinv)
        parts["solver"] = PMG_FINE_BYTES_PER_NODE * nodes + 76 * Kc / 72 + coarse + vectors
    elif solver == "amg":
        n_cs = min(6 * PYAMG_MAX_COARSE, PYAMG_COARSEST_FRACTION * n)
        parts["shifted"] = shifted
        parts["transient"] = max(K, before_shift, PINV_TRANSIENT * 8 * n_cs**2)
        parts["solver"] = 2 * (AMG_HIERARCHY * K + 8 * n_cs**2) + 6 * n * 8 + vectors
    else:  # "petsc": replaced by distributed.petsc_solver_bytes (the earlier single-hierarchy count)
        parts["solver"] = 1.5 * K + 108 * nnzb + vectors
    if solver in ("direct", "pmg", "amg"):
        parts["heap"] = HEAP_FACTOR * sum(v for k, v in parts.items() if k != "base")
    parts = {k: int(v) for k, v in parts.items()}
    parts["total"] = int(sum(parts.values()))
    return parts


def _petsc_solver_kind(fe) -> str:
    """Solver kind for ``fe.backend = "petsc"``: "petsc" (CG + GAMG, :mod:`.petsc_solver`) if
    petsc4py/mpi4py import and ``fe.solver`` is "auto" or "amg"; InputError otherwise."""
    from .petsc_solver import petsc_available

    if fe.solver not in ("auto", "amg"):
        raise InputError(f"fe.solver = {fe.solver!r} with fe.backend = 'petsc': the PETSc backend solves with CG + "
                         "GAMG; allowed: fe.solver = 'auto' or 'amg' (or fe.backend = 'pyamg' for "
                         f"{fe.solver!r})")
    if fe.inertia:
        raise InputError("fe.inertia = true with fe.backend = 'petsc': the inertia count needs the direct solver "
                         "of fe.backend = 'pyamg'")
    ok, why = petsc_available()
    if not ok:
        raise InputError(f"fe.backend = 'petsc': {why}; allowed: 'pyamg' (the default, no extra install), or "
                         "'petsc' after installing PETSc: apt-get install python3-petsc4py-real python3-mpi4py "
                         "and a venv with --system-site-packages and numpy 1.26 (docs/petsc.md)")
    return "petsc"


# Absolute Newton / relaxation tolerance on ||R_f||_inf, per unit mu_f/mu_s (units mu_s h^2): the
# residual is a sum of O(mu_f) and O(K_f) element forces, so its round-off floor grows with the ratio
# (measured: 7e-10 at mu 1000 on the stress strip; at mu 1e4 the earlier 1e-13 x mu_ratio was below
# the floor of the exact homogeneous predictor and every first increment was cut to d_min).
NEWTON_ATOL_PER_MU = 1e-11


class FEModel:
    """``FEModel(scene).run(out_dir)`` -> summary dict (DESIGN.md keys); files in out_dir."""

    def __init__(self, scene, progress: Callable[[str], None] | None = None, from_reduced: str | Path | None = None):
        self.scene = scene
        self.progress = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
        fe, ld, mat = scene.fe, scene.loading, scene.material
        self.path = load_path(ld)  # pseudo time -> (eps_p, stretch_y): wrinkletk.loadpath
        # a stretching path on a periodic box: the y-stretch is the imposed mean strain (periodic jump)
        self.jump = self.path.stretches and fe.boundary == "periodic"
        self.onset = theory.onset_for_scene(scene)
        self.size = scene_mesh_size(scene, self.onset.wavelength)
        n_dof = 3 * self.size["nodes"]
        iterative = "pmg" if fe.element == "hex20" else "amg"
        self.solver_kind = fe.solver if fe.solver != "auto" else ("direct" if n_dof < DIRECT_BELOW else iterative)
        if self.solver_kind == "pmg" and fe.element != "hex20":
            raise InputError(f"fe.solver = 'pmg' with fe.element = {fe.element!r}: p-multigrid needs 'hex20' "
                             "(allowed for hex8: 'auto', 'direct', 'amg')")
        if fe.backend == "petsc":  # PETSc CG + GAMG replaces the scipy / pyamg solvers (docs/petsc.md)
            self.solver_kind = _petsc_solver_kind(fe)
        if fe.inertia and self.solver_kind != "direct":
            raise InputError("fe.inertia = true needs the direct solver (fe.solver = 'direct' or a small scene)")
        sz = self.size
        self.memory = memory_estimate(sz["nodes"], sz["elements"], sz["npe"], self.solver_kind, fe.stabilize > 0,
                                      jump=self.jump, corner_nodes=(sz["nx"] + 1) * (sz["ny"] + 1) * (sz["nz"] + 1),
                                      periodic=fe.boundary == "periodic", shape=(sz["nx"], sz["ny"], sz["nz"]))
        self.memory["available"] = available_memory()
        self.warm = None
        if from_reduced is not None:
            from .warmstart import load_reduced

            self.warm = load_reduced(from_reduced, scene, float(ld.eps_p[0]))
            s_fe = self.path.at(self.warm.eps_p).stretch_y
            if abs(self.warm.stretch_y - s_fe) > 1e-9 * max(1.0, abs(s_fe)):
                raise InputError(f"--from-reduced: the reduced snapshot at eps_p {self.warm.eps_p:g} has stretch_y "
                                 f"{self.warm.stretch_y:g} but the FE load path has stretch_y {s_fe:g} there "
                                 "(sequential FE runs ramp the stretch with eps_p); allowed: a snapshot with the "
                                 "same stretch_y (e.g. protocol 'monotonic')")

    # ------------------------------------------------------------------ checks and set-up
    def check_memory(self) -> None:
        if getattr(self, "_memory_checked", False):
            return
        self._memory_checked = True
        need, have = self.memory["total"], self.memory["available"]
        self.progress(f"fe: {self.size['elements']} {self.scene.fe.element} elements, {3 * self.size['nodes']} DOF, "
                      f"solver {self.solver_kind}; memory estimate {need / 2**30:.2f} GiB "
                      f"(available {have / 2**30:.1f} GiB)")
        if need > 0.8 * have:
            raise InputError(f"scene needs about {need / 2**30:.1f} GiB (mesh {self.size['nx']} x {self.size['ny']} x "
                             f"{self.size['nz']} {self.scene.fe.element}, {3 * self.size['nodes']} DOF), more than 80 % "
                             f"of the available {have / 2**30:.1f} GiB: reduce geometry.Lx/Ly/depth or "
                             f"fe.elements_per_wavelength")

    def _build_geometry(self) -> None:
        """Mesh, element rule, periodic node map and constrained DOFs of the scene (no assembler)."""
        sc = self.scene
        self.mesh = scene_mesh(sc, self.onset.wavelength)
        self.rule = element_rule(RULE_OF[sc.fe.element])
        self.periodic = sc.fe.boundary == "periodic"
        self.node_map = periodic_node_map(self.mesh) if self.periodic else None
        self.fixed = periodic_dofs(self.mesh, self.node_map) if self.periodic else self._roller_dofs()

    def build(self) -> None:
        self._build_geometry()
        self.asm = (make_jump_assembler(self.mesh, self.rule, self.node_map) if self.jump
                    else Assembler(self.mesh, self.rule, node_map=self.node_map))
        opts = {}
        if self.solver_kind in ("amg", "petsc"):  # fe.backend = "petsc": KSP CG + GAMG (make_solver("petsc"))
            opts = {"X": self.asm.X[np.unique(self.node_map, return_index=True)[1]] if self.periodic else self.asm.X,
                    "rtol": 1e-10}
        elif self.solver_kind == "pmg":
            opts = {"mesh": self.mesh, "node_map": self.node_map, "rtol": 1e-10,
                    "coarse_direct_below": PMG_COARSE_DIRECT_BELOW}
        self.solver = make_solver(self.solver_kind, **opts)

    def _roller_dofs(self) -> np.ndarray:
        return roller_dofs(self.mesh)

    # ------------------------------------------------------------------ load path
    def _stretch(self, t: float) -> tuple[float, float]:
        """(eps_p, stretch_y) at pseudo time t (:meth:`wrinkletk.loadpath.LoadPath.at`)."""
        ls = self.path.at(t)
        return ls.eps_p, ls.stretch_y

    def layer(self, eps: float, s: float = 0.0) -> dict:
        m = self.scene.material
        d = dict(mu_f=m.mu_ratio, K_over_mu=m.K_over_mu, eps_p=eps, energy_per=m.energy_per)
        if self.jump:
            d["stretch_y"] = s
        return d

    def full_field(self, u: np.ndarray) -> np.ndarray:
        """(nnode, 3) mesh-node displacement of the unknown field u (periodic images, jump)."""
        return self.asm.mesh_field(u) if self.jump else expand_field(self.node_map, u)

    def homogeneous(self, t: float) -> np.ndarray:
        eps, s = self._stretch(t)
        m = self.scene.material
        mu_f, K_f, g = material.layer_constants(m.mu_ratio, m.K_over_mu * m.mu_ratio, eps, m.energy_per)
        l_f = layer_thickness_stretch(mu_f, K_f, g, 1.0 + s)
        l_s = layer_thickness_stretch(1.0, m.K_over_mu, 1.0, 1.0 + s)
        return homogeneous_displacement_stretched(self.mesh, l_f, l_s, s)

    def load(self, t: float) -> LoadPoint:
        eps, s = self._stretch(t)
        uh = reduce_field(self.node_map, self.homogeneous(t))
        return LoadPoint(self.layer(eps, s), uh, uh)

    def warm_field(self) -> np.ndarray:
        """Unknown-node start field of a warm start: homogeneous state at the reduced snapshot's eps_p
        + the mapped reduced surface field (:func:`.warmstart.mapped_displacement`), constrained DOFs
        at their prescribed values."""
        from .warmstart import apply_constraints, mapped_displacement

        t = self.warm.eps_p
        uh = self.homogeneous(t)
        m = self.scene.material
        membrane = {"mu_ratio": m.mu_ratio, "K_over_mu": m.K_over_mu, "eps_p": t, "energy_per": m.energy_per}
        uw = mapped_displacement(self.mesh, self.warm.w, m.K_over_mu, self.periodic, membrane=membrane)
        return apply_constraints(reduce_field(self.node_map, uh + uw), self.fixed, reduce_field(self.node_map, uh))

    def steps(self) -> list:
        """Analysis steps of the load path (:meth:`wrinkletk.loadpath.LoadPath.steps`), the largest
        increment of the expansion ``fe.max_increment`` x eps_c."""
        return self.path.steps(self.scene.fe.max_increment * self.onset.eps_c)

    def relax_warm_start(self, u: np.ndarray, t: float, history: list, max_steps: int = 200) -> np.ndarray:
        """Bring the mapped field to a stable equilibrium at the fixed load t.

        Pseudo-transient continuation (:func:`.relax.relax`, the relaxation of the snapshots: one
        linear solve per pseudo-time step of M* du/dtau = -R(u), shift s from 1e-2 x the median of
        diag(K)/diag(M*) at the mapped state, trust-region update of the shift, energy line
        search), at most ``max_steps`` steps; a static Newton solve from the mapped field is not
        tried first (the mapped state is often outside Newton's basin: its tangent can be
        indefinite).  SolverError if no static equilibrium is reached: the returned field is an
        equilibrium at t.  History rows: kind "warm" (step 0).
        """
        from .relax import relax

        sc = self.scene
        lp = self.load(t)
        opts = {"rtol": sc.fe.rtol, "atol": NEWTON_ATOL_PER_MU * sc.material.mu_ratio}
        self.asm.set_layers(**lp.layer)
        steps = [0]

        def report(row):
            steps[0] += 1
            if steps[0] % 10 == 0 or not row.get("ok"):
                self.progress(f"fe: warm-start relaxation s = {row['shift']:.3g}: residual {row['residual']:.3g}"
                              f"{'' if row.get('ok') else ' (step rejected)'}")

        rr = relax(self.asm, u, self.fixed, self.solver, self.asm.mass_data(), target=lp.target,
                   max_steps=max_steps, on_step=report, **opts)
        history.append({"kind": "warm", "t_from": t, "t_to": t, "ok": rr.converged, "shift": rr.history[0]["shift"]
                        if rr.history else 0.0, "step": 0, "iterations": rr.steps,
                        "krylov_iterations": rr.krylov_iterations, "residual": rr.residual, "static": rr.converged,
                        "rejected_steps": sum(1 for h in rr.history if not h.get("ok"))})
        if not rr.converged:
            raise SolverError(f"warm start: no static equilibrium at eps_p = {t:.6g} after {rr.steps} relaxation "
                              f"steps (residual {rr.residual:.3g})")
        return rr.u

    # ------------------------------------------------------------------ snapshots
    def snapshot(self, out: Path, t: float, u: np.ndarray, index: int, static: bool = True) -> Snapshot:
        """The state u at pseudo time t as snapshot ``index``: top-surface fields
        (:func:`.output.surface_fields`), written by the shared writer
        (:func:`wrinkletk.results.write_snapshot`, :data:`FE_LAYOUT`) and, if asked, as VTU."""
        sc = self.scene
        eps, s = self._stretch(t)
        self.asm.set_layers(**self.layer(eps, s))
        uf = self.full_field(u)
        energy = float(self.asm.energy(u))
        moduli = (self.asm.mu, self.asm.K, self.asm.g) if sc.output.von_mises else None
        x, y, w, vm = fo.surface_fields(self.mesh, uf, self.homogeneous(t), moduli, periodic=self.periodic)
        snap = Snapshot(eps_p=eps, stretch_y=s, x=x, y=y, w=w, energy=energy, periodic=self.periodic, von_mises=vm,
                        info={"static": bool(static)}, t=t)
        meta = {"model": "fe", "scene": sc.to_dict(),
                "resolution": {"element": sc.fe.element, "shape": list(self.mesh.shape)}}
        write_snapshot(out, index, snap, "fe", meta, FE_LAYOUT, fields=sc.output.fields, plots=sc.output.plots)
        if sc.output.vtu:
            p = out / f"{FE_LAYOUT.stem(index, snap)}.vtu"
            fo.write_vtu(p, self.mesh, uf)
            snap.files.append(p.name)
        return snap

    def run_info(self, history: list) -> dict:
        """The run statistics of summary.json (after model, scene, runtime_s, snapshots, files)."""
        return {"onset": {"eps_c": self.onset.eps_c, "wavelength": self.onset.wavelength},
                "mesh": {**self.size, "dof": self.asm.n_dof, "solver": self.solver_kind},
                "memory_estimate_bytes": self.memory["total"],
                **run_statistics(history),
                "solver_setups": int(getattr(self.solver, "info", {}).get("setups", 0)),
                "warm_start": self.warm.info() if self.warm is not None else None}

    # ------------------------------------------------------------------ run
    def run(self, out: str | Path, resume: bool = False, stop_after: int | None = None) -> dict:
        """Solve the scene, write the outputs into ``out``; returns the summary dict.

        ``stop_after``: raise SolverError after that many converged increments (simulates a
        killed run, for the checkpoint tests).
        """
        t_start = time.perf_counter()
        out = Path(out)
        sc = self.scene
        self.check_memory()
        self.build()
        state = self._load_checkpoint(out) if resume else None
        history: list = state["history"] if state else []
        snaps: list = [Snapshot.from_record(r) for r in state["snapshots"]] if state else []
        stab_state = state["stab"] if state else None
        step0 = state["step"] if state else 0
        t, u, d_next = (state["t"], state["u"], state["d_next"]) if state else (0.0, None, None)
        warm_t = None
        if state is None and self.warm is not None:
            t = warm_t = self.warm.eps_p
            self.progress(f"fe: warm start from the reduced snapshot at eps_p {t:.6g} ({self.warm.pattern}, "
                          f"{Path(self.warm.field).name})")
            u = self.relax_warm_start(self.warm_field(), t, history)
        runtime0 = state.get("runtime_s", 0.0) if state else 0.0
        n_inc = [0]
        steps = self.steps()
        M_data = self.asm.mass_data() if sc.fe.stabilize > 0 else None
        for k in range(step0, len(steps)):
            st = steps[k]
            stab = None
            if M_data is not None:
                stab = Stabilization(M_data, fraction=sc.fe.stabilize, max_ratio=sc.fe.max_dissipation_ratio,
                                     period=st.period)
                if stab_state is not None:
                    stab.c, stab.dissipated = stab_state["c"], stab_state["dissipated"]
                    stab.period = stab_state["period"]
                    stab.history = ["reduced"] * stab_state.get("reductions", 0)
            if k > step0 or state is None:
                t0 = st.t0 if k > 0 else 0.0
                t0 = max(t0, t)
            else:
                t0 = t
            done_t = {s.t for s in snaps}
            targets = [x for x in st.targets if x > t0 or (x == t0 and x not in done_t)]
            if not targets:
                stab_state = None
                continue
            d0 = d_next if (d_next and k == step0 and state) else st.d_max

            def ckpt(row, uu, tt, k=k, stab=stab):
                row = dict(row, step=k)
                history.append(row)
                d_next_box[0] = row.get("d_next", st.d_max)
                n_inc[0] += 1
                self._save_checkpoint(out, k, tt, uu, stab, row.get("d_next", st.d_max), history, snaps,
                                      runtime0 + time.perf_counter() - t_start)
                it = row.get("iterations")
                eps, s = self._stretch(tt)
                msg = f"fe: step {k + 1} t {tt:.6g} eps_p {eps:.6g} stretch_y {s:.4g}: {it} Newton its"
                if "ratio" in row:
                    msg += f", ALLSD/ALLIE {row['ratio']:.2e}"
                if row.get("negative"):
                    msg += ", negative curvature"
                self.progress(msg)
                if stop_after is not None and n_inc[0] >= stop_after:
                    raise SolverError(f"stopped after {stop_after} increments (stop_after)")

            def snap(tt, uu, last_row, k=k, stab=stab):
                sn = self.snapshot(out, tt, uu, len(snaps), static=last_row.get("static", True))
                snaps.append(sn)
                self._save_checkpoint(out, k, tt, uu, stab, d_next_box[0], history, snaps,
                                      runtime0 + time.perf_counter() - t_start)
                self.progress(f"fe: snapshot {len(snaps)} at eps_p {sn.eps_p:.6g}, stretch_y {sn.stretch_y:.4g}: "
                              f"{sn.descriptors['pattern']}, amplitude_ptp {sn.descriptors['amplitude_ptp']:.3g}")

            def relaxing(uu, tt, row, k=k, stab=stab):
                # the work of the unfinished settle goes into the checkpoint's history (not into the running
                # history: the finished settle's own row replaces it), so that a resumed run counts it
                partial = {"kind": "settle", "t_from": tt, "t_to": tt, "ok": False, "partial": True, "step": k,
                           "iterations": row.get("settle_steps", row["step"]),
                           "krylov_iterations": row.get("settle_krylov", 0),
                           "reason": "unfinished settle at the checkpoint (its work so far; a resumed run "
                                     "relaxes on from its state)"}
                self._save_checkpoint(out, k, tt, uu, stab, d_next_box[0], history + [partial], snaps,
                                      runtime0 + time.perf_counter() - t_start)
                self.progress(f"fe: relaxing at eps_p {self._stretch(tt)[0]:.6g}: step {row['step']}, static residual "
                              f"{row['residual_after']:.3g} (shift {row['shift']:.3g}), checkpoint written")

            d_next_box = [d0]
            if warm_t is not None and k == 0 and targets[0] == warm_t:  # warm start at a snapshot load
                snap(warm_t, u, {"static": True})  # relax_warm_start ended with a static solve
                targets = targets[1:]
                if not targets:
                    stab_state, state = None, None
                    continue
            base = len(history)
            res = march(self.asm, self.fixed, self.solver, self.load, targets, t0=t0, u0=u, stab=stab, d0=d0,
                        d_max=st.d_max, d_min=1e-6 * st.d_max,
                        newton_options={"rtol": sc.fe.rtol, "atol": NEWTON_ATOL_PER_MU * sc.material.mu_ratio,
                                        "max_iter": 15},
                        inertia=sc.fe.inertia, on_increment=ckpt, on_snapshot=snap,
                        on_attempt=lambda row, k=k: history.append(dict(row, step=k)),
                        on_relax=relaxing)
            # the complete record of this step (failed attempts, relaxation) replaces the callback rows
            history[base:] = [dict(h, step=k) for h in res.history]
            t, u = res.snapshots[-1][0], res.snapshots[-1][1]
            stab_state = None
            state = None
        fo.write_csv(out / "history.csv", history)
        result = Result(model="fe", scene=sc.to_dict(), snapshots=snaps, runtime_s=runtime0 + time.perf_counter() - t_start,
                        files=["history.csv"], info=self.run_info(history))
        write_summary(result, out, FE_LAYOUT)
        return result.summary()

    # ------------------------------------------------------------------ checkpoints
    def _save_checkpoint(self, out, step, t, u, stab, d_next, history, snaps, runtime) -> None:
        st = None if stab is None else {"c": stab.c, "dissipated": stab.dissipated, "period": stab.period,
                                        "reductions": len(stab.history)}
        meta = {"scene": self.scene.to_dict(), "step": step, "t": t, "d_next": d_next, "stab": st,
                "history": history, "snapshots": [s.record() for s in snaps], "runtime_s": runtime}
        fo.atomic_savez(out / CHECKPOINT, u=np.asarray(u, dtype=np.float64), meta=np.str_(fo.dumps(meta)))

    def _load_checkpoint(self, out: Path) -> dict:
        p = out / CHECKPOINT
        if not p.is_file():
            raise InputError(f"--resume: no {CHECKPOINT} in {str(out)!r}")
        try:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                u = z["u"].copy()
            meta["scene"]
        except (zipfile.BadZipFile, OSError, ValueError, KeyError, EOFError, TypeError) as exc:
            raise InputError(f"--resume: checkpoint {str(p)!r} is unreadable ({type(exc).__name__}: {exc}); "
                             "start the run again in a new folder") from None
        ours = json.loads(fo.dumps(self.scene.to_dict()))
        try:  # the checkpoint's scene with today's defaults for keys added since it was written
            theirs = json.loads(fo.dumps(Scene.from_dict(meta["scene"], source=str(p)).to_dict()))
        except InputError:
            theirs = meta["scene"]
        if ours != theirs:
            keys = sorted(f"{sec}.{k}" for sec in set(ours) | set(theirs)
                          for k in set(ours.get(sec, {})) | set(theirs.get(sec, {}))
                          if ours.get(sec, {}).get(k, "<absent>") != theirs.get(sec, {}).get(k, "<absent>"))
            raise InputError(f"--resume: the scene differs from the one of the checkpoint in {str(out)!r} "
                             f"(keys: {', '.join(keys)})")
        if u.shape != (self.asm.n_nodes, 3):
            raise InputError(f"--resume: checkpoint field shape {u.shape} does not match the mesh")
        meta["u"] = u
        return meta
