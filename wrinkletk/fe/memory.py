"""Memory model of an FE run: an upper bound of the peak resident set size from the counts of the
mesh, before anything is built (:func:`memory_estimate`, :func:`lu_fill`), and the memory the
machine has (:func:`available_memory`).  The constants are measured and derived in
validation/report/fe/fe_memory.md (validation/fe_memory.py); docs/architecture.md, "FE model".
"""

from __future__ import annotations

from pathlib import Path

from .elements import by_nodes

# pmg: sparse LU (symmetric mode) of the Hex8 coarse operator below this many coarse DOF, else SA-CG.  The
# break-even of LU set-up against the cheaper LU solves (validation/fe_coarse_threshold.py, ~5 solves per
# hierarchy in the FE runs): on rollers the LU still wins at 49k coarse DOF (set-up 14.8 s, solve 10.7 s
# against 3.3 s and 32.3 s, mu 10); on a periodic box the torus fills more and SA-CG wins by 47k (LU set-up
# 48 s, solve 24 s against 1.7 s and 14 s), while at 26k the two tie.  At 54.8k on rollers (the L = 60 h Fig. 4
# box on the default mesh, aspect 3) SA-CG is faster over a whole run (379 s against the LU's 432 s, each against
# the same issue-mesh run of its invocation: 0.76 vs 1.02) and holds 1.05 GiB against 1.67 (fe_at_scale.md,
# section 15): the rollers threshold sits between the measured 49k (LU) and 54.8k (SA)
PMG_COARSE_DIRECT_BELOW = 50_000
PMG_COARSE_DIRECT_BELOW_PERIODIC = 30_000


def coarse_lu_threshold(periodic: bool) -> int:
    """The p-multigrid's coarse LU threshold (coarse DOF) on a periodic box or on rollers."""
    return PMG_COARSE_DIRECT_BELOW_PERIODIC if periodic else PMG_COARSE_DIRECT_BELOW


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
#                     validation/fe_memory.py on the same mesh.  Only arrays below MMAP_MAX_BYTES stay there:
MMAP_MAX_BYTES = 32 * 2**20  # glibc malloc serves larger requests by mmap and returns them to the system when
#                              they are freed (M_MMAP_THRESHOLD rises with freed chunks up to 32 MiB on 64-bit,
#                              mallopt(3)); at 3.7M DOF the tangent-sized parts stay out of the heap and the
#                              peak of the 240 h run is the sum of the other parts (fe_at_scale.md, section 15)
FIELD_BYTES_PER_NODE = 1024  # mesh, pattern pointers, per-element data, u / Newton / march copies (measured
#                              0.7 - 1.1 kB per node in the build stage)
VECTOR_BYTES_PER_DOF = 40 * 8  # ~40 float64 vectors of n: Newton, MINRES / CG, Chebyshev, the line search
SHIFTED_BYTES_PER_DOF = 8  # iterative kinds: the shifted operator A + sigma M_f is a view (bsr.ShiftedView): it holds
#                            the free mask of M_f (float64 per DOF); M_f shares the scalars of M*
AMG_SHIFTED_BYTES_PER_BLOCK = 72  # amg: pyamg builds its hierarchy from the values of A + sigma M_f (a copy)
DIRICHLET_MASK_BYTES_PER_BLOCK = 1  # krylov.dirichlet_mask: two float64 vectors (read from the BSR blocks)
GALERKIN_BYTES_PER_NODE = 2 * 1.75 * (3 * 8 + 8)  # pmg's fused Galerkin product (fe/galerkin.py): the weights (3
#                                                    float64) and int64 index of every entry of P_s and of its
#                                                    transpose (1.75 corner entries per node); it forms no A P or
#                                                    R A P, only the new coarse operator (counted as Kc)
METRIC_TRANSIENT_BYTES_PER_BLOCK = 16  # _metric of the identity metric: its scalars and the block rows (int64)
MASS_BYTES_PER_BLOCK = 8  # M* = m_ab I3: one float64 a block (Assembler.mass_data)
LINE_FACTOR_BYTES_PER_NODE = 3 * 9 * 8  # line relaxation (fe/lines.py): band Cholesky factors, 3 DOF x (half
#                                         bandwidth 8 + 1) doubles on the Hex20 corner lines (6 on the mid-edge lines)
LINE_INDEX_BYTES_PER_NODE = 3 * 8 + 2 * 2 * 8  # the lines' DOF ids (int64) and the line / position of every node
#                                                 for each of the two line lengths (LineStructure)
PMG_FINE_BYTES_PER_NODE = (2 * 12 * 3 * 1.75 + GALERKIN_BYTES_PER_NODE + 2 * LINE_FACTOR_BYTES_PER_NODE
                           + LINE_INDEX_BYTES_PER_NODE)
#   P and R (1.75 corner entries per node and DOF) + the Galerkin product's weights + the line factors of this
#   matrix and of the previous one (alive while the new smoother is built) + the line indices; the nodal-block
#   smoother ("node": 2 x 72 B) needs less
AMG_HIERARCHY = 1.5  # pyamg SA hierarchy (P, R, coarse levels, B, smoother data) / values of its finest
#                      operator, without the coarsest level's dense solve (measured 1.0 on a Hex8 tangent,
#                      1.3 on the p-MG Hex8 coarse operator)
PYAMG_MAX_COARSE = 500  # max_coarse of AMGSolver / PMultigrid: pyamg stops at <= 500 aggregates of 6 rigid-body
#                         modes, i.e. a coarsest level of up to 3000 DOF, solved by a dense pseudo-inverse
PYAMG_COARSEST_FRACTION = 0.14  # coarse DOF / fine DOF of one aggregation, at most (6 modes per ~27-node
#                                 aggregate, more on small boxes (boundary aggregates): measured 0.086 on a 28k-DOF
#                                 Hex8 tangent, 0.092 on an 8.2k-DOF p-MG coarse operator, 0.103 - 0.105 at 2.7k -
#                                 4.6k, 0.136 at 1.8k (1,764 -> 240 DOF))
PYAMG_FRACTION_LOW = 0.07  # the smallest measured: 0.072 - 0.089 on the p-MG coarse operators of L = 20 - 60 h,
#                            both aggregation steps (54,756 -> 4,236 -> 378 DOF at L = 60 h), rollers and periodic


def sa_coarsest_dof(n: int, block: int = 3) -> float:
    """An upper bound of the DOF of the coarsest level of pyamg's SA hierarchy of an n-DOF operator
    (``block`` DOF a node; 6, the rigid-body modes, on the levels below).  pyamg coarsens while a
    level has more than PYAMG_MAX_COARSE block rows, so the coarsest has at most 6 PYAMG_MAX_COARSE
    DOF.  Each aggregation keeps a fraction in [PYAMG_FRACTION_LOW, PYAMG_COARSEST_FRACTION] of the
    DOF; the coarsest is one of the levels that can hold at most PYAMG_MAX_COARSE blocks (on the
    low chain) before the first that surely does (on the high chain): the largest of those, on the
    high chain."""
    hi = lo = float(n)
    bs, worst = block, 0.0
    while True:
        if lo / bs <= PYAMG_MAX_COARSE:  # pyamg may stop here
            worst = max(worst, min(hi, bs * PYAMG_MAX_COARSE))
        if hi / bs <= PYAMG_MAX_COARSE:  # it stops here at the latest
            return worst
        hi, lo, bs = PYAMG_COARSEST_FRACTION * hi, PYAMG_FRACTION_LOW * lo, 6


PINV_TRANSIENT = 6.0  # scipy.linalg.pinv of the dense coarsest level: SVD copies and work, in n_cs^2 float64
#                       (measured 5.5: +260 MB for 2430 DOF; its result, n_cs^2 float64, is kept)
LU_BYTES_PER_NNZ = 26.0  # SuperLU (scipy splu) of the Hex20 tangent during its factorisation, per nonzero of
#                          L + U (24.2 - 26.1, incl. the CSC copy and the work space)
LU_KEPT_BYTES_PER_NNZ = 17.0  # the previous factor, alive while the next Newton iteration refactorises
#                               (measured 15.5 - 16.6: the peak of the 2nd set-up is 41 - 43 B per nonzero)
LU_BYTES_PER_NNZ_SYM = 28.0  # the symmetric-mode LU (DirectSolver's default) per nonzero of L + U: the factor and
#                              the scipy copies of L and U that the nnz count builds, one factor alive
#                              (DirectSolver.setup drops the previous one before the next factorisation); measured
#                              (peak RSS of two set-ups - 0.2 GB) / nnz = 24.2 - 27.1 B at 20k - 55k DOF
LU_BYTES_PER_NNZ_COARSE = 10.0  # the symmetric-mode factor of the p-MG's Hex8 coarse operator, per nonzero (SuperLU's
#   count): measured 10.0 kept and at the peak of the factorisation (15.6k periodic, 30.6k rollers coarse DOF;
#   validation/fe_coarse_lu_fill.py); one factor at a time (PMultigrid.build_coarse releases the old level first)
LU_FILL_SYM_COARSE = {False: (3.71, 1.590), True: (2.96, 1.663)}  # nnz(L + U) = c n^p of the p-MG's Hex8 coarse operator
#   in symmetric mode (n coarse DOF; rollers, periodic): the envelope of the fills measured on the default meshes,
#   mu 10 and 1000, L 15 - 40 h (validation/fe_coarse_lu_fill.py, validation/report/fe/fe_coarse_lu_fill.md):
#   the measured fills are 0.76 - 1.00 of the law on rollers (1.3k - 53k coarse DOF), 0.64 - 1.00 periodic (0.8k - 51k)
LU_FILL = {20: (0.102, 2.0), 8: (1.9, 5.0 / 3.0)}  # nnz(L + U) = c n^p, n = DOF, COLAMD on a box mesh on
#   rollers, the upper envelope of the measured fills over the box shapes (validation/report/fe/fe_memory.md):
#   Hex20 tangents 1.14e6 at 3.7k DOF ... 16.0e6 at 12.6k (0.81 - 0.99 of the law), 39.8e6 at 24.8k, 120.8e6
#   at 42.4k (tall boxes: 0.64 - 0.66); Hex8 (F-bar tangents, p-MG coarse operators; ~ n^(5/3) = n x the
#   slice n^(2/3) of a cube) 0.71e6 at 2.7k, 1.42e6 at 3.4k (0.97), 5.3e6 - 5.5e6 at 8.2k, 10.7e6 at 12.9k,
#   23.1e6 at 20.4k (0.72 - 0.86)
LU_FILL_SLICE = {20: (0.52, 1.137)}  # Hex20 with the box shape: nnz(L + U) = c n F^a, F = n / max(nx, ny, nz)
#   the DOF of a slice across the longest axis (the front of the elimination): the same measurements within
#   1.00 - 1.06.  Not for Hex8: small tall boxes (7 x 7 x 13, 8 x 8 x 13) fill 1.3 - 1.6 x n F there, cubes 1.0
LU_FILL_SYM = {20: (1.3, 1.75)}  # nnz(L + U) = c n^p, n = mesh DOF (3 x nodes), SuperLU's symmetric mode (MMD
#   on A^T + A, DirectSolver's default) on the default meshes (fe.depth_wavelengths 1.5, grading 1.5, max_aspect 8;
#   mu 10, L x L boxes, 11 element layers), rollers and periodic alike (validation/fe_mesh_direct.py,
#   validation/report/fe/fe_memory.md): 2.27e6 - 2.64e6 at n = 4.6k, 10.5e6 - 13.3e6 at 10.8k, 39.1e6 - 40.6e6
#   at 22.9k, 89.8e6 - 92.6e6 at 39.5k, 208.7e6 at 55.0k (periodic): 0.62 - 0.90 of the law, the last the
#   steepest step: MMD's fill does not grow smoothly, hence the envelope's exponent 1.75)
LU_FILL_SYM_PERIODIC = LU_FILL_SYM  # periodic / rollers fill at the same n measured 0.92 - 1.16 in this mode
LU_FILL_SYM_HEX8 = 1.2  # Hex8 in symmetric mode (not measured): 1.2 x the COLAMD law (the symmetric mode filled
#                         up to 1.19 x COLAMD on the smallest Hex20 boxes, 0.70 x at 23k DOF)
FILL_SYM_SLACK = 2.0  # the law is at most this factor above a measured symmetric-mode fill in 4.6k - 55k DOF
LU_FILL_PERIODIC = 2.0  # periodic identification closes the graph into a torus: larger separators
#                         (Hex8, 19.4k DOF periodic: 1.40 GB peak RSS, ~ 1.9 x the old roller law)


def coarse_lu_fill(n_coarse: float, periodic: bool) -> float:
    """nnz(L + U) of the p-multigrid's coarse LU (symmetric mode) with ``n_coarse`` DOF (LU_FILL_SYM_COARSE)."""
    c, p = LU_FILL_SYM_COARSE[bool(periodic)]
    return c * float(n_coarse) ** p


def lu_fill(n_dof: float, periodic: bool = False, npe: int = 20, shape: tuple | None = None,
            symmetric: bool = False) -> float:
    """Nonzeros of L + U of a sparse LU of a box-mesh tangent with n_dof unknowns (npe 8 also for
    the p-MG Hex8 coarse operator).

    ``symmetric``: SuperLU's symmetric mode (MMD on A^T + A, the FE model's direct solver):
    Hex20 c n^p (LU_FILL_SYM[20], LU_FILL_SYM_PERIODIC on a periodic box), the upper envelope of
    the fills measured on the default meshes (validation/report/fe/fe_memory.md; ``shape``
    unused); Hex8 LU_FILL_SYM_HEX8 x the COLAMD law.

    Otherwise COLAMD (scipy's default ordering; the p-MG coarse LU), x LU_FILL_PERIODIC on a
    periodic box:

    c n^p (LU_FILL[npe]): the upper envelope over the measured box shapes.  Hex20 with ``shape`` =
    (nx, ny, nz) elements: the smaller of that and c n F^a (LU_FILL_SLICE[20]), F = n /
    max(nx, ny, nz) the DOF of a slice across the longest axis: an elimination that sweeps a
    grid along one axis with a front of one slice fills ~ n F (band/envelope orderings of grid
    problems, George & Liu, *Computer Solution of Large Sparse Positive Definite Systems*, 1981);
    a = 1.137 is fitted to the measured fills (validation/report/fe/fe_memory.md).  Both laws bound
    every measured fill, so does the smaller one."""
    k = 20 if npe == 20 else 8
    n = float(n_dof)
    if symmetric:
        if k != 20:
            return LU_FILL_SYM_HEX8 * lu_fill(n, periodic, npe, shape)
        c, p = (LU_FILL_SYM_PERIODIC if periodic else LU_FILL_SYM)[k]
        return c * n**p
    c, p = LU_FILL[k]
    fill = c * n ** p
    if shape is not None and k in LU_FILL_SLICE:
        c, a = LU_FILL_SLICE[k]
        fill = min(fill, c * n * (n / max(1, *shape)) ** a)
    return fill * (LU_FILL_PERIODIC if periodic else 1.0)


def memory_estimate(nodes: int, elements: int, npe: int, solver: str, stabilized: bool, jump: bool = False,
                    corner_nodes: int | None = None, periodic: bool = False,
                    coarse_direct_below: int | None = None, shape: tuple | None = None,
                    symmetric: bool = True, mesh_nodes: int | None = None) -> dict:
    """Peak memory in bytes, from the counts of the mesh (before building anything): an upper
    bound of the peak resident set size of a run, past the onset included.

    ``nodes``: the unknown nodes (the assembler's; on a periodic box the images share their node's,
    :meth:`.elements.base.Element.node_count` with ``periodic``), ``corner_nodes`` those of the
    p-multigrid's coarse level, likewise; ``mesh_nodes``: the mesh's nodes (default ``nodes``), for
    the per-node mesh arrays and the mesh-level tangent of a periodic jump.

    Counts (measured and derived in validation/report/fe/fe_memory.md, validation/fe_memory.py):
    n = 3 nodes DOF; nnzb = BSR blocks of the tangent, :meth:`.elements.base.Element.block_count` of
    ``shape`` (exact; Hex20 54.6 per node on the 38 x 38 x 13 box, 55.8 on 149 x 149 x 13, 58.5 in
    the interior), without ``shape`` ``blocks_per_node`` x nodes (Hex20 51, Hex8 27); K = 72 nnzb,
    the bytes of the tangent's values.  Parts:

    - base: BASE_BYTES (the Python process, its libraries, the compiled kernels, matplotlib);
    - tangent: K + 4 B index per block + the int64 row pointers; mass (stabilised): 8 B per block (M* = m_ab I3, scalar
      blocks); scatter: the int32 map 4 npe^2 B
      per element; mesh_fields: FIELD_BYTES_PER_NODE; jump (periodic box with a mean strain): one
      more mesh-level tangent;
    - direct: solver = the LU factor, ``symmetric`` (DirectSolver's default symmetric mode):
      LU_BYTES_PER_NNZ_SYM x :func:`lu_fill` (n, symmetric=True); COLAMD (``symmetric=False``):
      (LU_BYTES_PER_NNZ + LU_KEPT_BYTES_PER_NNZ) x :func:`lu_fill` (n) (measured with the factor
      and the scipy copies of L and U); + the vectors; ``shape`` = (nx, ny, nz) elements selects
      the shape-aware COLAMD fill law of :func:`lu_fill` (tighter), else the envelope over shapes;
    - iterative (pmg, amg), past the onset (the tangent indefinite, :class:`.linsolve._IterativeSolver`):
      shifted = the free mask of M_f, 8 B per DOF (A + sigma M_f is a view of A and the scalars of
      M*, :class:`.bsr.ShiftedView`; amg: + K, pyamg's copy of its values); transient = the
      largest temporary, max(dirichlet mask (1 B/blk), the metric's set-up (16 B/blk), pmg: the SVD of
      the SA coarsest level); solver = the hierarchies + the vectors:
        pmg: P, R, the fused Galerkin product's weights and the line smoother (PMG_FINE_BYTES_PER_NODE: the
        new smoother is built while the old one is alive), the coarse Galerkin operator Kc (27 blocks of 76 B per corner node) and
        either its LU, LU_BYTES_PER_NNZ_COARSE x :func:`coarse_lu_fill` (symmetric mode; coarse DOF
        below ``coarse_direct_below``, default :func:`coarse_lu_threshold`), or its SA hierarchy
        (AMG_HIERARCHY x Kc + the dense pseudo-inverse of the coarsest level, 8 n_cs^2 B, n_cs =
        :func:`sa_coarsest_dof` of the coarse DOF); + Kc for the pyamg set-up
        temporaries; the pseudo-inverse's SVD, PINV_TRANSIENT x 8 n_cs^2 B, is one more candidate of
        transient): the coarse level once (:meth:`.multigrid.PMultigrid.build_coarse` releases the old
        one before it builds the new one);
        amg: 2 x (the SA hierarchy of the fine operator, AMG_HIERARCHY x K, + the coarsest
        level's pseudo-inverse, n_cs from n) + the rigid-body modes (6 n float64), transient
        max(dirichlet mask, the metric's set-up, the pyamg set-up ~ K, the SVD of the coarsest level).
    "petsc" (its solver part is replaced by :func:`.distributed.petsc_solver_bytes`): the SA
    hierarchy once, 1.5 K + the CSR copy + the vectors (no shifted path: CG + GAMG).

    - heap (direct, pmg, amg): HEAP_FACTOR x the sum of the parts above but base whose largest array
      is below MMAP_MAX_BYTES (what the malloc heap keeps of the freed temporaries over a whole run;
      larger arrays are mmapped and returned when freed).

    Keys: base, tangent, mass, scatter, mesh_fields, (jump), solver, for pmg / amg also shifted
    and transient, for pmg coarse (its coarse level, LU or SA hierarchy; the rest of the solver in
    solver), for direct / pmg / amg heap; total = their sum.  Checked against peak RSS in
    validation/report/fe/fe_memory.md (estimate / measured peak 1.02 - 1.44 on the past-onset
    cases and runs there; 1.5 - 2.6 on processes that only set up and solve once before the onset)
    and by tests/test_fe_memory.py (the parts >= the arrays a built solver holds).
    """
    element = by_nodes(npe)
    mesh_nodes = nodes if mesh_nodes is None else mesh_nodes
    nnzb, mesh_nnzb = _blocks(element, nodes, mesh_nodes, shape, periodic)
    n = 3 * nodes
    K = 72 * nnzb
    parts = {"base": BASE_BYTES, "tangent": K + 4 * nnzb + 8 * (nodes + 1), "mass": MASS_BYTES_PER_BLOCK * nnzb if stabilized else 0,
             "scatter": 4 * npe * npe * elements, "mesh_fields": FIELD_BYTES_PER_NODE * mesh_nodes}
    # the largest array of each part: the parts whose arrays exceed MMAP_MAX_BYTES take no heap share
    largest = {"tangent": K, "mass": parts["mass"], "scatter": parts["scatter"], "mesh_fields": 24 * mesh_nodes,
               "shifted": 8 * n, "transient": K, "coarse": K}
    if jump:  # periodic box with a mean strain: a mesh-level tangent + residual besides the folded one
        parts["jump"] = 72 * mesh_nnzb + 4 * mesh_nnzb + 4 * npe * npe * elements
        largest["jump"] = 72 * mesh_nnzb
    vectors = VECTOR_BYTES_PER_DOF * n
    shifted = SHIFTED_BYTES_PER_DOF * n
    before_shift = max(DIRICHLET_MASK_BYTES_PER_BLOCK, METRIC_TRANSIENT_BYTES_PER_BLOCK) * nnzb
    if solver == "direct":
        per_nnz = LU_BYTES_PER_NNZ_SYM if symmetric else LU_BYTES_PER_NNZ + LU_KEPT_BYTES_PER_NNZ
        parts["solver"] = per_nnz * lu_fill(n, periodic, npe, shape, symmetric) + vectors
    elif solver == "pmg":
        pmg, pieces, Kc = _pmg_parts(nodes, corner_nodes, periodic, coarse_direct_below, before_shift)
        parts.update(pmg, shifted=shifted)
        parts["solver"] += vectors
        largest["coarse"] = Kc  # the coarse operator's values (the LU factor's pieces are at least as large)
    elif solver == "amg":
        n_cs = sa_coarsest_dof(n)
        parts["shifted"] = shifted + AMG_SHIFTED_BYTES_PER_BLOCK * nnzb
        parts["transient"] = max(K, before_shift, PINV_TRANSIENT * 8 * n_cs**2)
        parts["solver"] = 2 * (AMG_HIERARCHY * K + 8 * n_cs**2) + 6 * n * 8 + vectors
    else:  # "petsc": replaced by distributed.petsc_solver_bytes (the earlier single-hierarchy count)
        parts["solver"] = 1.5 * K + 108 * nnzb + vectors
    if solver in ("direct", "pmg", "amg"):
        # the solver part in pieces: the vectors (8 n B each) and, for pmg, the fine smoother and Kc; the
        # LU factor (direct) and the hierarchies of the fine operator (amg) are tangent-sized
        pieces = [(vectors, 8 * n)] + (pieces if solver == "pmg" else [(parts["solver"] - vectors, K)])
        parts["heap"] = _heap_share(parts, largest, pieces)
    parts = {k: int(v) for k, v in parts.items()}
    parts["total"] = int(sum(parts.values()))
    return parts


def _pmg_parts(nodes, corner_nodes, periodic, coarse_direct_below, before_shift) -> tuple[dict, list, int]:
    """The pmg parts of :func:`memory_estimate` (solver without the vectors, coarse, transient), the
    solver's pieces as (bytes, largest array) for the heap share (the fine smoother and Kc), and the
    bytes of Kc's values."""
    nc = 3 * (corner_nodes if corner_nodes is not None else nodes // 4)
    Kc = 72 * 27 * nc // 3
    pinv = 0.0
    if nc < (coarse_direct_below if coarse_direct_below is not None else coarse_lu_threshold(periodic)):
        coarse = LU_BYTES_PER_NNZ_COARSE * coarse_lu_fill(nc, periodic)
    else:
        n_cs = sa_coarsest_dof(nc)
        coarse = (AMG_HIERARCHY + 1) * Kc + 8 * n_cs**2
        pinv = PINV_TRANSIENT * 8 * n_cs**2
    # the fused Galerkin product (.galerkin) holds no temporaries beyond the new Kc (build_coarse releases the
    # old coarse level first)
    parts = {"transient": max(before_shift, pinv, 0.0),
             "solver": PMG_FINE_BYTES_PER_NODE * nodes + 76 * Kc / 72, "coarse": coarse}
    return parts, [(PMG_FINE_BYTES_PER_NODE * nodes, LINE_FACTOR_BYTES_PER_NODE * nodes), (76 * Kc / 72, Kc)], Kc


def _heap_share(parts: dict, largest: dict, pieces: list) -> float:
    """HEAP_FACTOR x the parts (but base and solver) and the solver's ``pieces`` (bytes, largest array)
    whose largest array is below MMAP_MAX_BYTES: what the malloc heap keeps over a run."""
    held = [(v, largest.get(k, 0)) for k, v in parts.items() if k not in ("base", "solver")] + pieces
    return HEAP_FACTOR * sum(v for v, big in held if big < MMAP_MAX_BYTES)


def _blocks(element, nodes: int, mesh_nodes: int, shape, periodic: bool) -> tuple[int, int]:
    """(blocks of the assembled tangent, of a mesh-level one): exact for a structured ``shape``
    (:meth:`.elements.base.Element.block_count`), else ``blocks_per_node`` x nodes."""
    if shape is not None:
        return element.block_count(*shape, periodic=periodic), element.block_count(*shape)
    return nodes * element.blocks_per_node, mesh_nodes * element.blocks_per_node
