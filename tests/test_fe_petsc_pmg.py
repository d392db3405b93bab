"""PETSc backend with the library's p-multigrid as a shell preconditioner (PETScSolver pc="pmg").

Skipped, with the reason printed, when petsc4py/mpi4py do not import (docs/petsc.md); the checks
of the option that need no PETSc (the MPI refusal, the scene key) run everywhere.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest

from wrinkletk.errors import InputError
from wrinkletk.fe.linsolve import DirectSolver, PMGSolver
from wrinkletk.fe.petsc_pmg import PCS, check_pc
from wrinkletk.fe.petsc_solver import petsc_available

from test_fe_smoothers import bilayer_tangent

OK, WHY = petsc_available()
WHY = f"{WHY}; install: docs/petsc.md"
if not OK:
    print(f"\ntests/test_fe_petsc_pmg.py: PETSc tests skipped: {WHY}", file=sys.stderr)
needs_petsc = pytest.mark.skipif(not OK, reason=WHY)

LU = {"coarse_direct_below": 10**7}  # exact Hex8 level
SA = {"coarse_direct_below": 0}  # SA on the Hex8 level (fixed V-cycle in PETSc's CG; K-cycle in the library)


def unknown_X(m, nmap):
    return m.X if nmap is None else m.X[np.unique(nmap, return_index=True)[1]]


def petsc_pmg(m, nmap, pmg_options, **kw):
    from wrinkletk.fe.petsc_solver import PETScSolver

    return PETScSolver.for_mesh(m, nmap, unknown_X(m, nmap), pc="pmg", pmg_options=pmg_options,
                                **({"rtol": 1e-10} | kw))


def rhs(A, fixed, seed=1):
    b = np.random.default_rng(seed).standard_normal(A.shape[0])
    b[fixed] = 0.0
    return b


def direct(A, b):
    d = DirectSolver()
    d.setup(A)
    return d.solve(b)


def test_pmg_is_refused_under_mpi_and_unknown_preconditioners_are_named():
    check_pc("gamg", 4)
    check_pc("pmg", 1)
    with pytest.raises(InputError, match=r"pc = 'pmg' on 2 MPI ranks: .*one process.*allowed under MPI: pc = 'gamg'"):
        check_pc("pmg", 2)
    with pytest.raises(InputError, match=r"pc = 'ilu': must be one of gamg, pmg"):
        check_pc("ilu", 1)


def test_scene_key_offers_the_preconditioners_of_the_petsc_backend():
    from wrinkletk.scene import SCHEMA

    key = SCHEMA["fe"][1]["petsc_pc"]
    assert set(key.choices) == set(PCS) and key.default == "gamg"


@needs_petsc
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("coarse", ["lu", "sa"])
def test_petsc_pmg_matches_direct_with_the_iterations_of_the_library_pmg(periodic, coarse):
    """Below the onset: the PETSc CG with the shell cycle gives the direct solution to 1e-7 in at most
    3 iterations more than PMGSolver on the same matrix with the same hierarchy options."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, n=5, periodic=periodic)
    b = rhs(A, fixed)
    x_ref = direct(A, b)
    opts = LU if coarse == "lu" else SA
    s = petsc_pmg(m, nmap, opts)
    s.setup(A)
    x = s.solve(b)
    assert s.info["converged"] and s.info["method"] == "cg" and s.info["coarse"] == ("lu" if coarse == "lu" else "sa-cg")
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)
    lib = PMGSolver(m, nmap, rtol=1e-10, **opts)
    lib.setup(A)
    lib.solve(b)
    assert s.info["iterations"] <= lib.info["iterations"] + 3
    assert s.shell.applications >= s.info["iterations"]


@needs_petsc
def test_petsc_pmg_flexible_cg_runs_fcg_with_the_krylov_coarse_solve():
    m, nmap, fixed, A = bilayer_tangent(mu_f=1000.0, n=5)
    b = rhs(A, fixed)
    x_ref = direct(A, b)
    s = petsc_pmg(m, nmap, SA, krylov="cg", flexible=True)
    s.setup(A)
    inner = s.pmg.coarse_iterations
    x = s.solve(b)
    assert s.ksp.getType() == "fcg" and s.pmg.coarse_iterations > inner  # the variable cycle ran
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


@needs_petsc
def test_petsc_pmg_keeps_the_coarse_level_for_a_new_matrix_of_the_same_pattern():
    """Reuse as PMGSolver: the next setup refreshes the fine smoother, the coarse level stays."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, n=4, factor=0.9)
    A2 = bilayer_tangent(mu_f=100.0, n=4, factor=0.7)[3]
    s = petsc_pmg(m, nmap, LU)
    s.setup(A)
    s.solve(rhs(A, fixed))
    b = rhs(A2, fixed, seed=2)
    s.setup(A2)
    x = s.solve(b)
    assert s.info["setups"] == 1 and not s.info["rebuilt"]
    x_ref = direct(A2, b)
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


@needs_petsc
@pytest.mark.parametrize("coarse", ["lu", "sa"])
def test_petsc_pmg_past_the_onset_descent_direction_and_exact_step(coarse):
    """1.1 eps_c (indefinite): solve_descent gives R.x < 0 through the shifted operator; solve
    (krylov auto: CG meets the indefinite matrix, GMRES with the fixed cycle) reaches the direct
    solution."""
    m, nmap, fixed, A = bilayer_tangent(mu_f=100.0, factor=1.1, n=5)
    R = rhs(A, fixed, seed=5)
    s = petsc_pmg(m, nmap, LU if coarse == "lu" else SA, maxiter=3000)
    s.setup(A)
    x = s.solve_descent(-R)
    assert s.info["negative_curvature"] and s.info["sigma"] > 0.0 and s.info["method"] == "cg+cg-shifted"
    assert float(R @ x) < 0.0
    s.setup(A)
    x = s.solve(R)
    assert s.info["negative_curvature"] and s.info["method"] == "cg->gmres"
    x_ref = direct(A, R)
    assert np.linalg.norm(x - x_ref) <= 1e-6 * np.linalg.norm(x_ref)


@needs_petsc
def test_scene_selects_the_pmg_preconditioner_and_refuses_it_for_hex8():
    from wrinkletk.fe.linsolve import solver_for_mesh

    fe = SimpleNamespace(modified_newton=False, petsc_pc="pmg", smoother="node")
    m, nmap, fixed, A = bilayer_tangent(n=3, periodic=True)
    s = solver_for_mesh("petsc", m, nmap, unknown_X(m, nmap), fe=fe)
    assert s.pc_type == "pmg" and s.pmg.relaxation.name == "node"
    s.setup(A)
    b = rhs(A, fixed)
    x = s.solve(b)
    assert np.linalg.norm(A @ x - b) <= 1e-9 * np.linalg.norm(b)
    assert s.hierarchy_info()["levels"] >= 2
    g = solver_for_mesh("petsc", m, nmap, unknown_X(m, nmap), fe=SimpleNamespace(modified_newton=False,
                                                                                petsc_pc="gamg", smoother="line"))
    assert g.pc_type == "gamg" and g.pmg is None
    m8, nmap8, _, _ = bilayer_tangent(n=2, element="hex8")
    with pytest.raises(InputError, match=r"pc = 'pmg' \(fe.petsc_pc\) with a hex8 mesh"):
        solver_for_mesh("petsc", m8, nmap8, m8.X, fe=fe)
