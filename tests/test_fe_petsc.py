"""PETSc backend: PETScSolver against the direct solver, and the MPI prototype (1 and 2 ranks).

The model-level runs of both backends (1 and 2 ranks) are in tests/test_fe_backends.py.

Skipped, with the reason printed, when petsc4py/mpi4py do not import (the default venv:
see docs/petsc.md for the apt + venv route) or when mpirun is absent (2-rank tests).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import DirectSolver
from wrinkletk.fe.newton import newton
from wrinkletk.fe.petsc_solver import petsc_available
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_linsolve import bilayer as linsolve_bilayer

OK, WHY = petsc_available()
WHY = f"{WHY}; install: docs/petsc.md"
if not OK:
    print(f"\ntests/test_fe_petsc.py skipped: {WHY}", file=sys.stderr)
pytestmark = pytest.mark.skipif(not OK, reason=WHY)

MPIRUN = shutil.which("mpirun")
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "NUMBA_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "OMPI_MCA_rmaps_base_oversubscribe": "1",
           "OMPI_MCA_mpi_yield_when_idle": "1"}
needs_mpirun = pytest.mark.skipif(MPIRUN is None, reason="mpirun not found (Debian: openmpi-bin)")


def bilayer(name="hex8fbar", mu_f=100.0, eps_p=0.01, n=6):
    """The bilayer box of test_fe_linsolve, here compressed by default (eps_p 0.01)."""
    return linsolve_bilayer(name, mu_f=mu_f, eps_p=eps_p, n=n)


def constrained_tangent(name="hex8fbar", n=6, shift=0.0):
    from test_fe_homogeneous import homogeneous_state

    m, asm = bilayer(name, n=n)
    rng = np.random.default_rng(3)
    asm.assemble(homogeneous_displacement(m, homogeneous_state(0.01, 100.0)[0]))  # below onset: SPD
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    A = asm.matrix()
    if shift:
        import scipy.sparse as sp

        A = sp.bsr_matrix(A - shift * sp.identity(asm.n_dof), blocksize=(3, 3))
    b = rng.standard_normal(asm.n_dof)
    b[fixed] = 0.0
    return m, asm, A, b


@pytest.mark.parametrize("mat_type", ["aij", "baij"])
@pytest.mark.parametrize("krylov", ["cg", "gmres"])
def test_petsc_gamg_matches_direct(mat_type, krylov):
    from wrinkletk.fe.petsc_solver import PETScSolver

    m, asm, A, b = constrained_tangent()
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PETScSolver(m.X, rtol=1e-10, krylov=krylov, mat_type=mat_type)
    s.setup(A)
    x = s.solve(b)
    assert s.info["converged"] and s.info["residual"] <= 1e-10
    assert 0 < s.info["iterations"] < 500
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)
    h = s.hierarchy_info()
    assert h["levels"] >= 2
    # values refilled in place, same pattern, same matrix object; hierarchy reused
    mat = s.mat
    s.setup(2.0 * A)
    x2 = s.solve(b)
    assert s.mat is mat and s.info["setups"] == 1
    assert np.linalg.norm(2.0 * x2 - x_ref) <= 1e-8 * np.linalg.norm(x_ref)


def test_petsc_auto_switches_to_gmres_on_an_indefinite_matrix():
    """K - sigma I with sigma inside the spectrum: PETSc's CG reports an indefinite matrix,
    'auto' continues with GMRES and flags the negative curvature; answer as the direct solve."""
    from wrinkletk.fe.petsc_solver import PETScSolver

    m, asm, A0, _ = constrained_tangent()
    free = ~bcs.fixed_mask(asm.n_dof, bcs.roller_dofs(m))
    Af = A0.tocsr()[free][:, free].toarray()
    sigma = float(np.sort(np.linalg.eigvalsh(Af))[2]) * 1.5  # two eigenvalues below: indefinite
    m, asm, A, b = constrained_tangent(shift=sigma)
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PETScSolver(m.X, rtol=1e-10, krylov="auto")
    s.setup(A)
    x = s.solve(b)
    assert s.info["negative_curvature"] and s.info["method"] == "cg->gmres"
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


def test_petsc_solve_descent_is_the_exact_solve_on_an_spd_matrix():
    from wrinkletk.fe.petsc_solver import PETScSolver

    m, asm, A, b = constrained_tangent()
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    s = PETScSolver(m.X, rtol=1e-10)
    s.setup(A)
    x = s.solve_descent(b)
    assert s.info["method"] == "cg" and s.info["sigma"] == 0.0 and not s.info["negative_curvature"]
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)


def test_petsc_solve_descent_on_an_indefinite_matrix_is_a_shifted_spd_solve():
    """K - c I with two eigenvalues below zero: CG proves A indefinite, the direction solves
    (A + sigma I_f) x = b with A + sigma I_f SPD (I_f: the identity on the free DOFs, the default
    metric) and is a descent direction (b.x > 0); a second call reuses the shift."""
    from wrinkletk.fe.petsc_solver import PETScSolver

    m, asm, A0, _ = constrained_tangent()
    free = ~bcs.fixed_mask(asm.n_dof, bcs.roller_dofs(m))
    Af = A0.tocsr()[free][:, free].toarray()
    c = float(np.sort(np.linalg.eigvalsh(Af))[2]) * 1.5
    m, asm, A, b = constrained_tangent(shift=c)
    s = PETScSolver(m.X, rtol=1e-10, descent_rtol=1e-8)
    s.setup(A)
    x = s.solve_descent(b)
    sigma = s.info["sigma"]
    assert s.info["negative_curvature"] and s.info["method"] == "cg+cg-shifted" and sigma > 0
    Bf = Af - c * np.eye(Af.shape[0]) + sigma * np.eye(Af.shape[0])
    assert np.linalg.eigvalsh(Bf)[0] > 0  # the shifted operator is SPD
    assert np.linalg.norm(Bf @ x[free] - b[free]) <= 1.01e-8 * np.linalg.norm(b)
    assert np.abs(x[~free]).max() <= 1e-8 * np.abs(x).max()  # b = 0 there (round-off of the iteration)
    assert float(b @ x) > 0  # descent for b = -R
    setups = s.info["setups"]
    s.setup(A)
    x2 = s.solve_descent(b)
    assert s.info["sigma"] >= 0.5 * sigma and float(b @ x2) > 0
    assert s.info["setups"] - setups <= 3  # starts from half the last shift, not from the floor


def test_relax_with_petsc_reaches_the_minimum_of_the_direct_solver():
    """Psi-tc relaxation (solve_descent path) from the unstable flat strip at 1.15 eps_c: the
    same stable wrinkled minimum as with the direct solver."""
    from test_fe_relax import unstable_flat_state

    from wrinkletk.fe.petsc_solver import PETScSolver
    from wrinkletk.fe.relax import relax

    th, m, nm, asm, fixed, u0 = unstable_flat_state()
    M = asm.mass_data()
    r = relax(asm, u0, fixed, DirectSolver(), M, rtol=1e-9, atol=1e-12)
    X = asm.X[np.unique(nm, return_index=True)[1]]
    s = PETScSolver(X, rtol=1e-10, maxiter=3000)
    r2 = relax(asm, u0, fixed, s, M, rtol=1e-9, atol=1e-12)
    assert r.converged and r2.converged
    assert abs(r2.energy - r.energy) <= 1e-10 * abs(r.energy)
    assert np.abs(r2.u - r.u).max() <= 1e-5 * np.abs(r.u).max()
    assert s.shift_metric is not None  # relax handed the mass matrix to the solver
    assert any(h["sigma"] > 0 for h in r2.history)  # the saddle made some steps take the shifted path


def test_petsc_sets_its_global_defaults_unless_the_user_did():
    """GAMG's Galerkin products free their intermediate data (petsc_solver.GLOBAL_DEFAULTS), a
    value already in PETSc's options database is kept."""
    from petsc4py import PETSc

    from wrinkletk.fe.petsc_solver import GLOBAL_DEFAULTS, PETScSolver

    glob = PETSc.Options()
    m, asm, A, b = constrained_tangent()
    for k in GLOBAL_DEFAULTS:
        glob.delValue(k)
    s = PETScSolver(m.X, rtol=1e-10)
    s.setup(A)
    s.solve(b)
    assert all(glob.hasName(k) for k in GLOBAL_DEFAULTS)
    glob["mat_product_clear"] = 0
    s2 = PETScSolver(m.X, rtol=1e-10)
    s2.setup(A)
    assert glob.getInt("mat_product_clear") == 0
    glob.delValue("mat_product_clear")


def test_petsc_rejects_bad_options():
    from wrinkletk.errors import InputError
    from wrinkletk.fe.petsc_solver import PETScSolver

    with pytest.raises(InputError, match="krylov = 'bicg'"):
        PETScSolver(krylov="bicg")
    with pytest.raises(InputError, match="mat_type = 'dense'"):
        PETScSolver(mat_type="dense")


def test_newton_with_petsc_equals_direct():
    """A Newton solve of the rollered bilayer at eps_p = 0.02 (mu_f/mu_s = 100) from a perturbed
    homogeneous state: the same converged state with either linear solver."""
    from test_fe_homogeneous import homogeneous_state
    from wrinkletk.fe.petsc_solver import make_petsc_solver

    m, asm = bilayer(eps_p=0.02, n=6)
    fixed = bcs.roller_dofs(m)
    u0 = homogeneous_displacement(m, homogeneous_state(0.02, 100.0)[0])
    u0 += 1e-3 * np.random.default_rng(0).standard_normal(u0.shape) * (m.X[:, 2:3] > 0)
    u0.reshape(-1)[fixed] = 0.0
    r_ref = newton(asm, u0, fixed, DirectSolver(), rtol=1e-10)
    r = newton(asm, u0, fixed, make_petsc_solver(X=m.X, rtol=1e-12), rtol=1e-10)
    assert r_ref.converged and r.converged
    assert np.abs(r.u - r_ref.u).max() <= 1e-8 * np.abs(r_ref.u).max()


def test_partition_numbering_and_preallocation():
    """Slab partition, owners, contiguous PETSc ranges and the exact owned-row block counts
    (sum over parts of d + o = the serial pattern's row lengths), periodic node map included."""
    from wrinkletk.fe import distributed as fd

    m = fm.box_mesh(8.0, 4.0, 4.0, 8, 4, element="hex20", film_layers=2, grading=1.3, max_aspect=1.0,
                    periodic=(0, 1))
    nmap = bcs.periodic_node_map(m)
    dconn = nmap[m.conn]
    n = int(nmap.max()) + 1
    part = fd.partition_elements(m, 3)
    assert np.bincount(part).tolist() == [m.n_elements // 3 + (1 if i < m.n_elements % 3 else 0)
                                          for i in range(3)] or abs(np.ptp(np.bincount(part))) <= 1
    owner = fd.node_owners(dconn, part, n)
    p2s, s2p, counts = fd.petsc_numbering(owner, 3)
    assert np.array_equal(np.sort(p2s), np.arange(n)) and counts.sum() == n
    assert np.all(np.diff(owner[p2s]) >= 0)  # each part owns a contiguous PETSc range
    indptr, _, _, _, _ = fa.build_pattern(dconn, n)
    nptr, nel = fa._node_elements(np.ascontiguousarray(dconn, dtype=np.int32), n)
    total = np.zeros(n, np.int64)
    rs = 0
    for r in range(3):
        rows = p2s[rs:rs + counts[r]]
        d, o = fd.owned_row_counts(np.ascontiguousarray(dconn, dtype=np.int32), nptr, nel, rows, s2p, rs,
                                   rs + counts[r])
        total[rows] = d + o
        rs += counts[r]
    assert np.array_equal(total, np.diff(indptr))


def test_distributed_assembler_one_rank_equals_serial():
    """In-process (1 rank): energy, residual, tangent products and the PETSc solve equal the serial ones."""
    from wrinkletk.fe.distributed import DistributedAssembler
    from wrinkletk.fe.petsc_solver import PETScSolver

    m, asm = bilayer("hex8fbar", n=6)
    fixed = bcs.roller_dofs(m)
    dist = DistributedAssembler(m, el.element_rule("hex8fbar"), None, fixed)
    dist.set_layers(mu_f=100.0, eps_p=0.01)
    u = 0.01 * np.random.default_rng(5).standard_normal((m.n_nodes, 3))
    E, Ed = asm.assemble(u), dist.assemble(u)
    assert abs(Ed - E) <= 1e-12 * abs(E)
    assert np.allclose(dist.R, asm.R, rtol=0, atol=1e-12 * np.abs(asm.R).max())
    v = np.random.default_rng(6).standard_normal(asm.n_dof)
    assert np.allclose(dist.matrix() @ v, asm.matrix() @ v, rtol=1e-12, atol=1e-12)
    mask = bcs.fixed_mask(asm.n_dof, fixed)
    for a in (asm, dist):
        bcs.apply_dirichlet(a.indptr, a.indices, a.data, mask)
    b = v.copy(); b[fixed] = 0.0
    dsol = DirectSolver(); dsol.setup(asm.matrix()); x_ref = dsol.solve(b)
    s = PETScSolver(rtol=1e-10); s.setup(dist.matrix()); x = s.solve(b)
    assert np.linalg.norm(x - x_ref) <= 1e-8 * np.linalg.norm(x_ref)


CHECK = textwrap.dedent('''
    import json, sys
    import numpy as np
    from mpi4py import MPI
    from wrinkletk.fe import assembly as fa, bcs, elements as el, mesh as fm
    from wrinkletk.fe.distributed import DistributedAssembler
    from wrinkletk.fe.linsolve import DirectSolver
    from wrinkletk.fe.petsc_solver import PETScSolver
    periodic = sys.argv[1] == "periodic"
    rule = el.element_rule("hex20")
    m = fm.box_mesh(6.0, 4.0, 4.0, 6, 4, element="hex20", film_layers=2, grading=1.3, max_aspect=1.0,
                    periodic=(0, 1) if periodic else ())
    nmap = bcs.periodic_node_map(m) if periodic else None
    fixed = bcs.periodic_dofs(m, nmap) if periodic else bcs.roller_dofs(m)
    asm = fa.Assembler(m, rule, node_map=nmap)
    dist = DistributedAssembler(m, rule, nmap, fixed)
    for a in (asm, dist):
        a.set_layers(mu_f=20.0, eps_p=0.0)  # stress-free reference: the tangent is SPD
    u = 1e-3 * np.random.default_rng(5).standard_normal((asm.n_nodes, 3))  # near the reference: SPD
    E, Ed = asm.assemble(u), dist.assemble(u)
    v = np.random.default_rng(6).standard_normal(asm.n_dof)
    Mv = asm.bsr(asm.mass_data()) @ v
    Mvd = dist.bsr(dist.mass_data()) @ v
    Av, Avd = asm.matrix() @ v, dist.matrix() @ v
    mask = bcs.fixed_mask(asm.n_dof, fixed)
    for a in (asm, dist):
        bcs.apply_dirichlet(a.indptr, a.indices, a.data, mask)
    b = v.copy(); b[fixed] = 0.0
    d = DirectSolver(); d.setup(asm.matrix()); x_ref = d.solve(b)
    s = PETScSolver(rtol=1e-10); s.setup(dist.matrix()); x = s.solve(b)
    rel = lambda p, q: float(np.linalg.norm(p - q) / np.linalg.norm(q))
    out = {"ranks": MPI.COMM_WORLD.Get_size(), "owned": int(dist.layout.n_owned), "n": int(asm.n_nodes),
           "E": abs(Ed - E) / abs(E), "R": rel(dist.R, asm.R), "Av": rel(Avd, Av), "Mv": rel(Mvd, Mv),
           "x": rel(x, x_ref), "its": s.info["iterations"]}
    allout = MPI.COMM_WORLD.gather(out, root=0)
    if MPI.COMM_WORLD.Get_rank() == 0:
        print(json.dumps(allout))
''')


def mpirun(n, args, timeout=300, cwd=None):
    env = dict(os.environ, **MPI_ENV)
    return subprocess.run([MPIRUN, "-n", str(n), sys.executable, *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=cwd)


@needs_mpirun
@pytest.mark.parametrize("boundary", ["rollers", "periodic"])
def test_two_ranks_assemble_and_solve_as_serial(tmp_path, boundary):
    """mpirun -n 2: each rank assembles half of the Hex20 elements; energy, ghosted residual,
    tangent and mass products and the GAMG solve equal the serial assembler / direct solve."""
    script = tmp_path / "check.py"
    script.write_text(CHECK)
    r = mpirun(2, [str(script), boundary])
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert [x["ranks"] for x in res] == [2, 2]
    assert 0 < res[0]["owned"] < res[0]["n"] and res[0]["owned"] + res[1]["owned"] == res[0]["n"]
    for x in res:
        assert x["E"] < 1e-13 and x["R"] < 1e-12 and x["Av"] < 1e-12 and x["Mv"] < 1e-12
        assert x["x"] < 1e-8


DESCENT = textwrap.dedent('''
    import json
    import numpy as np
    import scipy.linalg as sl
    from mpi4py import MPI
    from wrinkletk.fe import assembly as fa, bcs, elements as el, mesh as fm
    from wrinkletk.fe.bsr import add_scaled
    from wrinkletk.fe.distributed import DistributedAssembler
    from wrinkletk.fe.petsc_solver import PETScSolver
    rule = el.element_rule("hex20")
    m = fm.box_mesh(6.0, 4.0, 4.0, 6, 4, element="hex20", film_layers=2, grading=1.3, max_aspect=1.0)
    fixed = bcs.roller_dofs(m)
    mask = bcs.fixed_mask(3 * m.n_nodes, fixed)
    asm = fa.Assembler(m, rule)
    dist = DistributedAssembler(m, rule, None, fixed)
    for a in (asm, dist):
        a.set_layers(mu_f=20.0, eps_p=0.0)
        a.assemble(np.zeros((m.n_nodes, 3)))
    free = ~mask
    K = asm.matrix().toarray()[np.ix_(free, free)]
    M = asm.bsr(asm.mass_data()).toarray()[np.ix_(free, free)]
    c = 1.5 * sl.eigh(K, M, eigvals_only=True)[2]  # K - c M: two negative eigenvalues of the pencil
    for a in (asm, dist):
        add_scaled(a.data, -c, a.mass_data())  # K - c M* (M*: scalar blocks m I3)
        bcs.apply_dirichlet(a.indptr, a.indices, a.data, mask)
    b = np.random.default_rng(6).standard_normal(asm.n_dof); b[fixed] = 0.0
    s = PETScSolver(rtol=1e-10, descent_rtol=1e-8)
    s.shift_metric = dist.bsr(dist.mass_data())
    s.setup(dist.matrix())
    x = s.solve_descent(b)
    sigma = s.info["sigma"]
    B = K - c * M + sigma * M
    out = {"ranks": MPI.COMM_WORLD.Get_size(), "negative": s.info["negative_curvature"], "sigma": sigma,
           "lam_min_B": float(sl.eigh(B, M, eigvals_only=True)[0]),
           "res": float(np.linalg.norm(B @ x[free] - b[free]) / np.linalg.norm(b)), "bx": float(b @ x)}
    allout = MPI.COMM_WORLD.gather(out, root=0)
    if MPI.COMM_WORLD.Get_rank() == 0:
        print(json.dumps(allout))
''')


@needs_mpirun
def test_two_ranks_solve_descent_is_a_shifted_spd_solve(tmp_path):
    """mpirun -n 2: PETScSolver.solve_descent on the distributed K - c M (indefinite): CG proves it
    indefinite on both ranks, the direction solves (K - c M + sigma M_f) x = b with that operator SPD
    (checked on the serial matrices) and is a descent direction."""
    script = tmp_path / "descent.py"
    script.write_text(DESCENT)
    r = mpirun(2, [str(script)])
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert [x["ranks"] for x in res] == [2, 2]
    assert res[0]["sigma"] == res[1]["sigma"] > 0  # the same decisions on every rank
    for x in res:
        assert x["negative"] and x["lam_min_B"] > 0 and x["res"] <= 1.01e-8 and x["bx"] > 0


def test_distributed_memory_estimate_splits_the_matrix_not_the_vectors():
    from wrinkletk.fe import distributed as fd
    from wrinkletk.fe.distributed import REPLICATED_VECTOR_BYTES, distributed_memory_estimate
    from wrinkletk.fe.model import memory_estimate

    serial = memory_estimate(100_000, 20_000, 20, "petsc", True)
    one = distributed_memory_estimate(serial, 300_000, 1, 1)
    four = distributed_memory_estimate(serial, 300_000, 4, 4)
    assert one["per_rank"] == serial["tangent"] + serial["mass"] + serial["scatter"] + serial["solver"] \
        + serial["base"] + serial["mesh_fields"] + REPLICATED_VECTOR_BYTES * 300_000
    assert four["replicated_per_rank"] == one["replicated_per_rank"]
    assert four["per_rank"] - four["replicated_per_rank"] == pytest.approx(one["distributed"] / 4, abs=1)
    assert four["total"] == 4 * four["per_rank"] > one["total"]  # 4 ranks on one host need more in all
    # the PETSc part: AIJ matrix (108 B per 3x3 block) + GAMG hierarchy + vectors, split over the ranks
    nodes = 100_000
    pb = fd.petsc_solver_bytes(nodes, 8)
    assert pb == pytest.approx(108 * 27 * nodes * (1 + fd.GAMG_HIERARCHY_FACTOR) + fd.PETSC_VECTOR_BYTES_PER_DOF * 3 * nodes)
    two = distributed_memory_estimate(serial, 300_000, 2, 2, solver_bytes=pb)
    assert two["distributed"] == serial["tangent"] + serial["mass"] + serial["scatter"] + pb \
        + fd.PETSC_MPI_EXTRA_BYTES_PER_DOF * 300_000
    one_p = distributed_memory_estimate(serial, 300_000, 1, 1, solver_bytes=pb)
    assert one_p["distributed"] == serial["tangent"] + serial["mass"] + serial["scatter"] + pb


def test_distributed_model_refuses_a_scene_that_does_not_fit():
    from wrinkletk.errors import InputError
    from wrinkletk.fe.distributed import DistributedFEModel
    from wrinkletk.scene import Scene

    m = DistributedFEModel(Scene.default().with_overrides(["geometry.Lx=4000.0", "geometry.Ly=4000.0",
                                                           "fe.backend='petsc'"]),
                           progress=lambda msg: None)
    with pytest.raises(InputError, match="GiB"):
        m.check_memory()
