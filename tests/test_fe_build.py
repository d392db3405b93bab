"""The FE model's linear solver is built by the backend's ``for_mesh`` (wrinkletk.fe.build
make_model_solver -> linsolve.solver_for_mesh): each kind gets the mesh data and the settings the
model has always given it (Krylov rtol 1e-10; pmg: the Hex20 mesh, node map and an exact coarse
solve below memory.coarse_lu_threshold coarse DOF (periodic or rollers); amg: the rigid-body modes of the unknown
nodes), and the direct solver its defaults."""

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe.build import build_geometry, make_assembler, make_model_solver
from wrinkletk.fe.linsolve import AMGSolver, DirectSolver, PMGSolver, rigid_body_modes
from wrinkletk.fe.memory import coarse_lu_threshold
from wrinkletk.scene import Scene

from test_fe_cli import SMALL


@pytest.fixture(scope="module")
def geometry():
    sc = Scene.default().with_overrides(SMALL[1::2] + ['fe.boundary="periodic"'])
    geo = build_geometry(sc, theory.onset_for_scene(sc).wavelength)
    return geo, make_assembler(geo, jump=False), sc


def test_each_backend_gets_what_the_model_gave_it(geometry):
    geo, asm, sc = geometry
    d = make_model_solver("direct", asm, geo, sc.fe)
    assert type(d) is DirectSolver and d.modified_newton is sc.fe.modified_newton
    p = make_model_solver("pmg", asm, geo, sc.fe)
    assert type(p) is PMGSolver and p.rtol == 1e-10
    assert p.pmg.coarse_direct_below == coarse_lu_threshold(periodic=True)  # the geometry is periodic
    a = make_model_solver("amg", asm, geo, sc.fe)
    assert type(a) is AMGSolver and a.rtol == 1e-10
    unknown = asm.X[np.unique(geo.node_map, return_index=True)[1]]  # periodic: one node per image class
    assert a.B.shape == rigid_body_modes(unknown).shape and np.array_equal(a.B, rigid_body_modes(unknown))


def test_scene_key_modified_newton_reaches_the_solver(geometry):
    """fe.modified_newton (default true) is the solver's modified_newton option (Newton then steps
    along solve_descent's direction on an indefinite tangent: tests/test_fe_indefinite.py)."""
    from wrinkletk.fe.model import FEModel

    geo, asm, sc = geometry
    assert not make_model_solver("pmg", asm, geo, sc.with_overrides(["fe.modified_newton=false"]).fe).modified_newton
    assert make_model_solver("pmg", asm, geo, sc.with_overrides(["fe.modified_newton=true"]).fe).modified_newton
    sc = Scene.default().with_overrides(SMALL[1::2] + ["fe.modified_newton=false"])
    m = FEModel(sc, progress=lambda msg: None)
    m.build()
    assert m.solver.modified_newton is False
    assert Scene.default().fe.modified_newton is True


def test_scene_key_smoother_reaches_the_pmg_relaxation(geometry):
    """fe.smoother (default 'line') picks the relaxation of pmg's fine-level Chebyshev smoother;
    its choices are the registered relaxations."""
    from wrinkletk.fe.smoothers import RELAXATIONS
    from wrinkletk.scene import SCHEMA

    geo, asm, sc = geometry
    assert sc.fe.smoother == "line"
    assert make_model_solver("pmg", asm, geo, sc.fe).pmg.relaxation.name == "line"
    node = sc.with_overrides(['fe.smoother="node"']).fe
    assert make_model_solver("pmg", asm, geo, node).pmg.relaxation.name == "node"
    assert set(SCHEMA["fe"][1]["smoother"].choices) == set(RELAXATIONS)


def test_the_coarse_lu_threshold_follows_the_boundary():
    """pmg factorises the Hex8 level below memory.coarse_lu_threshold coarse DOF, which is higher on
    rollers than on a periodic box (whose torus fills more: validation/fe_coarse_threshold.py)."""
    sc = Scene.default().with_overrides(SMALL[1::2] + ['fe.boundary="rollers"'])
    geo = build_geometry(sc, theory.onset_for_scene(sc).wavelength)
    p = make_model_solver("pmg", make_assembler(geo, jump=False), geo, sc.fe)
    assert p.pmg.coarse_direct_below == coarse_lu_threshold(periodic=False)
    assert coarse_lu_threshold(periodic=False) > coarse_lu_threshold(periodic=True)
