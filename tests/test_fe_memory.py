"""The pre-run memory estimate (wrinkletk.fe.memory.memory_estimate) counts the arrays a run holds.

Not an RSS test (RSS depends on the allocator and the machine; the measured peaks are in
validation/report/fe/fe_memory.md): a solver is built on a small Fig. 4-like box (mu_ratio 5,
noise 0.01 h, rollers, validation/fe_memory.py's ``onset_scene``), the static tangent at the
flat state at 1.1 eps_c (indefinite) is solved with M* as the shift metric, as fe.newton does,
so the iterative solvers go through the shifted path (CG -> negative curvature -> hierarchy of
A + sigma M* -> MINRES).  Then the .nbytes of every distinct array the solver holds
(validation/fe_memory.py ``held_bytes``) is compared with the estimate's part that counts it.
"""

import importlib.util
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from wrinkletk.errors import SolverError
from wrinkletk.fe import memory as fm
from wrinkletk.fe.model import FEModel
from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
from wrinkletk.fe.bsr import shift_parts

_spec = importlib.util.spec_from_file_location(
    "fe_memory", Path(__file__).resolve().parents[1] / "validation" / "fe_memory.py")
fe_memory = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fe_memory)


def indefinite_solve(kind: str, L: float, epw: float = 6.0, coarse_direct_below=None, colamd: bool = False):
    """(model, estimate, mass values) after one set-up + solve of the tangent at 1.1 eps_c
    (``colamd``: the direct solver with COLAMD instead of its symmetric-mode default)."""
    model = FEModel(fe_memory.onset_scene(kind, L, epw), progress=lambda s: None)
    model.build()
    asm, s = model.asm, model.solver
    if colamd:
        s.symmetric = False
    if coarse_direct_below is not None:
        s.pmg.coarse_direct_below = coarse_direct_below
    lp = model.load(1.1 * model.onset.eps_c)
    asm.set_layers(**lp.layer)
    asm.assemble(np.asarray(lp.u_hom), tangent=True)
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed_mask(asm.n_dof, model.fixed))
    M = asm.mass_data()
    if hasattr(s, "shift_metric"):
        s.shift_metric = asm.bsr(M)
        s.maxiter = s.shift_maxiter = 150  # the arrays are built by the first MINRES; its convergence is not the point
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    s.setup(asm.matrix())
    try:
        s.solve(b)
    except SolverError:
        pass
    est = fe_memory.estimate_for(model, "sa" if coarse_direct_below == 0 else "auto")  # with the box shape
    return model, est, M


def check_common(model, est, M):
    asm = model.asm
    sz = model.size
    from wrinkletk.fe.elements import by_nodes

    assert asm.indices.size == by_nodes(sz["npe"]).block_count(sz["nx"], sz["ny"], sz["nz"])  # exact count
    pattern, _ = fe_memory.held_bytes((asm.data, asm.indices, asm.indptr))
    assert pattern <= est["tangent"]
    assert asm.scat.nbytes <= est["scatter"]
    assert M.nbytes <= est["mass"]
    mesh, _ = fe_memory.held_bytes((asm, model.mesh, model.fixed), skip=(asm.data, asm.indices, asm.indptr, asm.scat))
    assert mesh <= est["mesh_fields"]


@pytest.mark.parametrize("coarse", ["lu", "sa"])
def test_pmg_estimate_counts_the_shifted_path_and_the_coarse_level(coarse):
    model, est, M = indefinite_solve("pmg", 10.0, coarse_direct_below=(10**9 if coarse == "lu" else 0))
    s, asm = model.solver, model.asm
    assert s.sigma > 0 and s.info["negative_curvature"]  # the shifted path was taken
    check_common(model, est, M)
    K = asm.data.nbytes
    shifted, _ = fe_memory.held_bytes((s._metric_free, s.P_op), skip=(asm, M, s.A))
    assert shifted <= est["shifted"]  # the shifted operator's own arrays (the free mask of M_f) ...
    assert shifted < 0.05 * K  # ... and no copy of the tangent's blocks (a view of A and M*)
    p = s.pmg
    Kc = p.Ac.data.nbytes
    assert p.Ac.indices.size <= 27 * p.Ac.shape[0] // 3
    fine, _ = fe_memory.held_bytes((p.P, p.R, p.galerkin, p.smoother), skip=(p.A, s._metric_free))
    assert fine <= fm.PMG_FINE_BYTES_PER_NODE * model.size["nodes"]
    held, extra = fe_memory.held_bytes(s, skip=(asm, M, s._metric_free, s.P_op))
    if coarse == "sa":
        assert p.ml is not None
        ml, _ = fe_memory.held_bytes(p.ml, skip=(p.Ac,))
        n_cs = fm.sa_coarsest_dof(p.Ac.shape[0])
        assert p.ml.levels[-1].A.shape[0] <= n_cs  # the coarsest level (dense pseudo-inverse)
        assert ml <= fm.AMG_HIERARCHY * Kc + 8 * n_cs**2
        # the coarse level once (build_coarse releases the old one first), the fine smoother twice (the
        # new one is built while the old one is alive)
        assert held + p.smoother.nbytes <= est["solver"] + est["coarse"]
    else:
        assert p.ml is None and extra["superlu_nnz"] > 0
        nc = p.Ac.shape[0]
        assert extra["superlu_nnz"] <= fm.coarse_lu_fill(nc, periodic=False)  # the symmetric-mode law bounds it
        lu = fm.LU_BYTES_PER_NNZ_COARSE * extra["superlu_nnz"]
        assert lu <= est["coarse"]  # one coarse factor at a time
        assert held + p.smoother.nbytes + lu <= est["solver"] + est["coarse"]
    # the fused Galerkin product allocates the new coarse operator and nothing else (no A P, R A P)
    base, sigma, Mf = shift_parts(p.A)
    tracemalloc.start()
    Ac = p.galerkin(base.data, sigma, Mf)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    own = Ac.data.nbytes + Ac.indices.nbytes + Ac.indptr.nbytes
    assert own <= peak <= own + 64 * 1024
    assert Ac.data.nbytes <= Kc  # counted as Kc in the solver part


def test_amg_estimate_counts_the_shifted_path_and_the_hierarchy():
    model, est, M = indefinite_solve("amg8", 16.0)
    s, asm = model.solver, model.asm
    assert s.sigma > 0 and s.info["negative_curvature"]
    check_common(model, est, M)
    K = asm.data.nbytes
    B = s.ml.levels[0].A  # pyamg's copy of the values of A + sigma M_f
    shifted, _ = fe_memory.held_bytes((s._metric_free, s.P_op, B), skip=(asm, M, s.A))
    assert K <= shifted <= est["shifted"]
    ml, _ = fe_memory.held_bytes(s.ml, skip=(s.P_op, s.A, asm, B))
    n_cs = fm.sa_coarsest_dof(asm.n_dof)
    assert s.ml.levels[-1].A.shape[0] <= n_cs  # the coarsest level (dense pseudo-inverse)
    assert ml <= fm.AMG_HIERARCHY * K + 8 * n_cs**2
    held, _ = fe_memory.held_bytes(s, skip=(asm, M, s._metric_free, s.P_op, B))
    assert 2 * held <= est["solver"]


@pytest.mark.parametrize("kind,L", [("direct", 6.0), ("direct8", 12.0)])
def test_direct_estimate_counts_the_lu_factors(kind, L):
    """nnz(L + U) of the tangent within the fill law (its envelope), both factors of a
    refactorisation counted.  COLAMD pinned: the law here is the COLAMD one (the p-MG coarse LU,
    DirectSolver(symmetric=False)); the symmetric-mode law of the FE model's default direct solver
    is checked in tests/test_fe_direct_symmetric.py."""
    model, est, M = indefinite_solve(kind, L, colamd=True)
    check_common(model, est, M)
    nnz = model.solver.info["nnz_LU"]
    n, sz = model.asm.n_dof, model.size
    for shape in (None, (sz["nx"], sz["ny"], sz["nz"])):  # the envelope and the shape-aware law
        fill = fm.lu_fill(n, npe=sz["npe"], shape=shape)
        assert 0.6 * fill <= nnz <= fill  # an upper bound, not a blind over-count
    assert (fm.LU_BYTES_PER_NNZ + fm.LU_KEPT_BYTES_PER_NNZ) * nnz <= est["solver"]


def test_estimate_keys_and_total():
    e = fm.memory_estimate(10_000, 2_000, 20, "pmg", True, corner_nodes=2_600)
    assert {"base", "tangent", "mass", "scatter", "mesh_fields", "solver", "shifted", "transient", "heap"} <= set(e)
    assert e["total"] == sum(v for k, v in e.items() if k != "total")
    # the heap share: every part of a small box (all its arrays below the mmap threshold) ...
    small = fm.memory_estimate(1_000, 200, 20, "pmg", True, corner_nodes=260)
    assert small["heap"] == pytest.approx(fm.HEAP_FACTOR * sum(v for k, v in small.items()
                                                               if k not in ("base", "heap", "total")), abs=10)
    # ... and on a large one only the node-sized arrays: mesh fields, the shifted mask, the vectors (8 n B
    # each, below 32 MiB at 3M DOF); the tangent-sized parts, the line factors and Kc are mmapped
    nodes = 1_000_000
    big = fm.memory_estimate(nodes, 200_000, 20, "pmg", True, corner_nodes=260_000)
    assert 8 * 3 * nodes < fm.MMAP_MAX_BYTES < 72 * 27 * 260_000
    small_parts = big["mesh_fields"] + big["shifted"] + fm.VECTOR_BYTES_PER_DOF * 3 * nodes
    assert big["heap"] == pytest.approx(fm.HEAP_FACTOR * small_parts, abs=10)
    # petsc keeps the earlier shape (distributed.distributed_memory_estimate splits these parts)
    p = fm.memory_estimate(10_000, 2_000, 20, "petsc", True)
    assert set(p) == {"base", "tangent", "mass", "scatter", "mesh_fields", "solver", "total"}
    # the SA branch of pmg above coarse_direct_below, the LU below it
    sa = fm.memory_estimate(10_000, 2_000, 20, "pmg", True, corner_nodes=2_600, coarse_direct_below=0)
    assert sa["coarse"] != e["coarse"] and sa["solver"] == e["solver"]


@pytest.mark.slow
def test_estimate_bounds_the_measured_peak_of_a_past_onset_case():
    """RSS (so slow and only loosely bounded above): the peak of a fresh process that takes the
    shifted path twice on the 10 h Fig. 4-like box (validation/fe_memory.py onset:pmg:10:6,
    stage peaks through /proc/self/clear_refs) is below the estimate, and the estimate is not
    a blind over-count (measured 1.17)."""
    import json
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "validation" / "fe_memory.py"
    r = subprocess.run([sys.executable, str(script), "--case", "onset:pmg:10:6"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["solver_info"]["sigma"] > 0  # the shifted path was taken
    assert 1.0 <= d["estimate"] / d["peak"] <= 1.6, d


@pytest.mark.parametrize("n, coarsest", [(1764, 240), (7056, 606), (12996, 930), (24336, 1950), (54756, 378)])
def test_the_sa_coarsest_level_bound_holds_on_measured_hierarchies(n, coarsest):
    """fm.sa_coarsest_dof bounds pyamg's coarsest level, measured on p-MG coarse operators (rollers and
    periodic, L 6-60 h; validation/report/fe/fe_at_scale.md, section 13), and never exceeds pyamg's
    6 x max_coarse; a problem of at most max_coarse nodes is its own coarsest level."""
    assert coarsest <= fm.sa_coarsest_dof(n) <= max(6 * fm.PYAMG_MAX_COARSE, coarsest)
    assert fm.sa_coarsest_dof(1200) == 1200


@pytest.mark.parametrize("element", ["hex20", "hex8"])
@pytest.mark.parametrize("boundary", ["rollers", "periodic"])
def test_the_block_count_is_that_of_the_assembled_pattern(element, boundary):
    """Element.block_count (the tangent's 3x3 blocks on a structured box, without building it) equals
    the assembler's pattern, on rollers and on the unknown nodes of a periodic box."""
    from wrinkletk.fe.elements import get
    from wrinkletk.scene import Scene

    sc = Scene.default().with_overrides(["geometry.Lx=11.0", "geometry.Ly=8.0", f"fe.element={element!r}",
                                         f"fe.boundary={boundary!r}", "fe.elements_per_wavelength=4",
                                         "fe.depth_wavelengths=0.6", "fe.solver='direct'"])
    model = FEModel(sc, progress=lambda s: None)
    model.build()
    sz = model.size
    assert min(sz["nx"], sz["ny"]) >= 3
    count = get(element).block_count(sz["nx"], sz["ny"], sz["nz"], periodic=boundary == "periodic")
    assert model.asm.indices.size == count
