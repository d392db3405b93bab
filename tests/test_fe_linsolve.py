"""Linear solvers: rigid-body modes, AMG-CG against the direct solver, Newton with AMG."""

import numpy as np
import pytest

from wrinkletk.errors import InputError
from wrinkletk.fe import assembly as fa
from wrinkletk.fe import bcs
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver, make_solver, rigid_body_modes
from wrinkletk.fe.newton import newton
from wrinkletk.fe.states import homogeneous_displacement

from test_fe_homogeneous import homogeneous_state


def bilayer(name="hex8fbar", mu_f=100.0, eps_p=0.0, n=6):
    rule = el.element_rule(name)
    m = fm.box_mesh(float(n), float(n), 6.0, n, n, element=rule.mesh_element, film_layers=3, grading=1.3,
                    max_aspect=1.0)
    asm = fa.Assembler(m, rule)
    asm.set_layers(mu_f=mu_f, eps_p=eps_p)
    return m, asm


@pytest.mark.parametrize("name", ["hex8", "hex20"])
def test_rigid_body_modes_span_the_kernel_of_the_free_stiffness(name):
    """At the stress-free reference state the unconstrained tangent annihilates the 6 modes."""
    m, asm = bilayer(name, n=3)
    asm.assemble(np.zeros((m.n_nodes, 3)))
    A = asm.matrix()
    B = rigid_body_modes(m.X)
    assert np.linalg.matrix_rank(B) == 6
    scale = np.abs(A @ np.random.default_rng(0).standard_normal(asm.n_dof)).max()
    assert np.abs(A @ B).max() < 1e-11 * scale * np.abs(B).max()


@pytest.mark.parametrize("eps_p", [0.0, 0.01])
def test_amg_cg_matches_direct_on_constrained_bilayer(eps_p):
    """Stress-free tangent, and the tangent at the homogeneous state below onset (mu_f/mu_s = 100)."""
    m, asm = bilayer("hex8fbar", mu_f=100.0, eps_p=eps_p, n=8)
    u = homogeneous_displacement(m, homogeneous_state(eps_p, 100.0)[0]) if eps_p else np.zeros((m.n_nodes, 3))
    asm.assemble(u)
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    A = asm.matrix()
    b = np.random.default_rng(1).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    d = DirectSolver(); d.setup(A); x_ref = d.solve(b)
    amg = AMGSolver(m.X, rtol=1e-10)
    amg.setup(A)
    x = amg.solve(b)
    assert amg.info["levels"] >= 2 and 0 < amg.info["iterations"] < 200
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)
    # reuse: a second matrix (scaled) is solved with the old hierarchy, no new setup
    A2 = 2.0 * A
    amg.setup(A2)
    x2 = amg.solve(b)
    assert amg.info["setups"] == 1
    assert np.linalg.norm(2 * x2 - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


def test_tangent_at_flat_state_is_indefinite_and_at_homogeneous_state_definite():
    """Why the predictor matters: u = 0 with an expanded film is hydrostatically compressed."""
    m, asm = bilayer("hex8fbar", mu_f=10.0, eps_p=0.05, n=3)
    mask = bcs.fixed_mask(asm.n_dof, bcs.roller_dofs(m))
    lowest = []
    for u in (np.zeros((m.n_nodes, 3)), homogeneous_displacement(m, homogeneous_state(0.05, 10.0)[0])):
        asm.assemble(u)
        A = asm.matrix().toarray()[np.ix_(~mask, ~mask)]
        lowest.append(np.linalg.eigvalsh(A)[0])
    assert lowest[0] < 0.0 < lowest[1]


def test_newton_with_amg_reaches_the_homogeneous_state():
    """Newton + AMG-CG from a perturbed homogeneous predictor (l off by 1 %, plus nodal noise)."""
    m, asm = bilayer("hex8fbar", mu_f=10.0, eps_p=0.05, n=4)
    fixed = bcs.roller_dofs(m)
    l = homogeneous_state(0.05, 10.0)[0]
    u0 = homogeneous_displacement(m, 1.0 + 1.01 * (l - 1.0))
    u0 += 1e-3 * np.random.default_rng(2).standard_normal(u0.shape)
    u0.reshape(-1)[fixed] = 0.0
    res = newton(asm, u0, fixed, AMGSolver(m.X, rtol=1e-12), rtol=1e-12, atol=1e-13)
    assert res.converged
    Z = m.X[:, 2]
    assert np.abs(res.u[:, :2]).max() < 1e-10
    assert np.abs(res.u[Z <= 0, 2]).max() < 1e-10
    film = Z > 0
    ratio = res.u[film, 2] / Z[film]
    assert np.abs(ratio - (l - 1.0)).max() < 1e-10


def test_make_solver_rejects_unknown_kind():
    with pytest.raises(InputError, match="linear solver"):
        make_solver("mumps")


def constrained_tangent(eps_p=0.01, n=6, name="hex20"):
    m, asm = bilayer(name, mu_f=100.0, eps_p=eps_p, n=n)
    asm.assemble(homogeneous_displacement(m, homogeneous_state(eps_p, 100.0)[0]))
    fixed = bcs.roller_dofs(m)
    bcs.apply_dirichlet(asm.indptr, asm.indices, asm.data, bcs.fixed_mask(asm.n_dof, fixed))
    b = np.random.default_rng(2).standard_normal(asm.n_dof)
    b[fixed] = 0.0
    return m, asm, fixed, b


def test_every_registered_backend_implements_the_linear_solver_protocol():
    """The registry holds the four backends; each has the methods of the contract, and a built
    one its attributes and the info keys Newton and the relaxation read, before and after a solve."""
    from wrinkletk.fe.petsc_solver import petsc_available
    from wrinkletk.fe.solver_protocol import INFO_KEYS, SOLVERS, LinearSolver

    assert {"direct", "amg", "pmg", "petsc"} <= set(SOLVERS)
    for kind, cls in SOLVERS.items():
        assert cls.name == kind
        for meth in ("available", "setup", "solve", "solve_descent", "set_shift_metric"):
            assert callable(getattr(cls, meth)), (kind, meth)
    m, asm, fixed, b = constrained_tangent(n=3)
    options = {"direct": {}, "amg": {"X": m.X, "rtol": 1e-10}, "pmg": {"mesh": m, "rtol": 1e-10},
               "petsc": {"X": m.X, "rtol": 1e-10}}
    kinds = ["direct", "amg", "pmg"] + (["petsc"] if petsc_available()[0] else [])
    for kind in kinds:
        s = make_solver(kind, **options[kind])
        assert isinstance(s, LinearSolver) and s.name == kind and s.modified_newton is False
        assert (s.rtol is None) == (kind == "direct")
        assert all(k in s.info for k in INFO_KEYS)
        s.setup(asm.matrix())
        assert all(k in s.info for k in INFO_KEYS) and s.info["iterations"] == 0
        x = s.solve(b)
        assert s.info["iterations"] >= 1 and s.info["sigma"] == 0.0 and not s.info["negative_curvature"]
        assert np.linalg.norm(asm.matrix() @ x - b) <= 1e-8 * np.linalg.norm(b)
        assert make_solver(kind, **options[kind], modified_newton=True).modified_newton is True


def test_set_shift_metric_keeps_the_metric_of_the_same_key():
    s = DirectSolver()
    M1, M2 = object(), object()
    s.set_shift_metric(M1, key=1)
    s.set_shift_metric(M2, key=1)  # same values (key): kept
    assert s.shift_metric is M1
    s.set_shift_metric(M2, key=2)
    assert s.shift_metric is M2


def test_make_solver_reports_a_backend_whose_dependencies_are_missing():
    from wrinkletk.fe.petsc_solver import petsc_available

    if petsc_available()[0]:
        pytest.skip("petsc4py is installed")
    with pytest.raises(InputError, match="linear solver = 'petsc': .*install: docs/petsc.md"):
        make_solver("petsc", rtol=1e-10)


def test_symmetric_mode_direct_solver_gives_the_direct_solution():
    """DirectSolver(symmetric=True) (SuperLU SymmetricMode, MMD on A^T + A, pivot threshold 0.1)
    solves the constrained Hex20 tangent as the COLAMD LU does, and Newton with it reaches the
    same state in the same iterations."""
    m, asm, fixed, b = constrained_tangent()
    A = asm.matrix()
    ref, sym = DirectSolver(), make_solver("direct", symmetric=True)
    for s in (ref, sym):
        s.setup(A)
    x_ref, x = ref.solve(b), sym.solve(b)
    assert sym.symmetric and sym.info["iterations"] == 1 and sym.info["nnz_LU"] > 0
    assert np.linalg.norm(x - x_ref) <= 1e-10 * np.linalg.norm(x_ref)
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    m, asm = bilayer("hex20", mu_f=100.0, eps_p=0.01, n=4)
    fixed = bcs.roller_dofs(m)
    u0 = homogeneous_displacement(m, homogeneous_state(0.01, 100.0)[0])
    r_ref = newton(asm, 0.9 * u0, fixed, DirectSolver(), rtol=1e-10)
    r = newton(asm, 0.9 * u0, fixed, DirectSolver(symmetric=True), rtol=1e-10)
    assert r.converged and r_ref.converged and r.iterations == r_ref.iterations
    assert np.abs(r.u - r_ref.u).max() <= 1e-10 * np.abs(r_ref.u).max()


def test_solver_error_carries_the_work_done():
    from wrinkletk.errors import SolverError

    exc = SolverError("no convergence")
    assert (exc.iterations, exc.krylov_iterations, exc.krylov_negative) == (-1, 0, False)
    exc = SolverError("x", iterations=3, krylov_iterations=40, krylov_negative=True)
    assert (exc.iterations, exc.krylov_iterations, exc.krylov_negative, str(exc)) == (3, 40, True, "x")
