"""The direct solver's symmetric mode (the FE model's default) and its fill law.

- DirectSolver() factorises in SuperLU's symmetric mode and gives the COLAMD solution
  (DirectSolver(symmetric=False)) to round-off on an indefinite bilayer tangent;
- memory.lu_fill(..., symmetric=True) bounds nnz(L + U) of that factorisation on the default
  meshes (periodic and rollers) from above, within the factor its fit leaves
  (validation/report/fe/fe_memory.md, "Direct solver, symmetric mode");
- the memory estimate of a small direct run bounds its measured peak RSS (slow).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wrinkletk import theory
from wrinkletk.fe import memory as fmem
from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
from wrinkletk.fe.linsolve import DirectSolver, make_solver
from wrinkletk.fe.model import FEModel
from wrinkletk.scene import Scene

SCRIPT = Path(__file__).resolve().parents[1] / "validation" / "fe_mesh_direct.py"


def tangent(bc: str, L_lam: float, mu: float = 10.0):
    """(model, A, b): the default scene's mesh on an L x L box, tangent of the flat state at 1.1 eps_c."""
    lam = theory.onset(mu).wavelength
    sc = Scene.default().with_overrides([
        f"material.mu_ratio={mu}", f"geometry.Lx={L_lam * lam}", f"geometry.Ly={L_lam * lam}",
        f"fe.boundary='{bc}'", "fe.solver='direct'", "loading.eps_p=[0.05]"])
    model = FEModel(sc, progress=lambda s: None)
    model.build()
    asm = model.asm
    lp = model.load(1.1 * model.onset.eps_c)
    asm.set_layers(**lp.layer)
    asm.assemble(np.asarray(lp.u_hom), tangent=True)
    apply_dirichlet(asm.indptr, asm.indices, asm.data, fixed_mask(asm.n_dof, model.fixed))
    b = np.random.default_rng(0).standard_normal(asm.n_dof)
    b[model.fixed] = 0.0
    return model, asm.matrix(), b


def test_symmetric_mode_is_the_default_of_the_fe_model():
    assert DirectSolver().symmetric and make_solver("direct").symmetric
    assert not DirectSolver(symmetric=False).symmetric
    model, _, _ = tangent("periodic", 0.3)
    assert isinstance(model.solver, DirectSolver) and model.solver.symmetric


@pytest.mark.parametrize("bc", ["periodic", "rollers"])
def test_symmetric_default_gives_the_colamd_solution(bc):
    _, A, b = tangent(bc, 0.4)
    xs = []
    for s in (DirectSolver(), DirectSolver(symmetric=False)):
        s.setup(A)
        xs.append(s.solve(b))
    assert np.linalg.norm(xs[0] - xs[1]) <= 1e-10 * np.linalg.norm(xs[1])
    assert np.linalg.norm(A @ xs[0] - b) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.parametrize("bc,L_lam", [("periodic", 0.5), ("rollers", 0.5), ("periodic", 0.8), ("rollers", 0.8)])
def test_symmetric_fill_law_bounds_the_factorisation(bc, L_lam):
    """An upper bound, and not more than FILL_SYM_SLACK above the measured fill (the spread of the
    measured fills below the fitted envelope, fe_memory.md)."""
    model, A, b = tangent(bc, L_lam)
    s = DirectSolver()
    s.setup(A)
    s.solve(b)
    nnz = s.info["nnz_LU"]
    sz = model.size
    law = fmem.lu_fill(3 * sz["nodes"], bc == "periodic", 20, (sz["nx"], sz["ny"], sz["nz"]), symmetric=True)
    assert nnz <= law <= fmem.FILL_SYM_SLACK * nnz, (nnz, law)


@pytest.mark.slow
def test_estimate_bounds_the_peak_of_a_small_direct_run():
    """A fresh process (validation/fe_mesh_direct.py, /usr/bin/time -v): two set-up + solve rounds
    of the symmetric-mode LU on a periodic default-mesh box; the estimate is above the peak RSS
    and within 2 of it (the fill law is up to 1.6 x a measured fill, the base and heap parts are
    sized for whole runs; measured 1.58, validation/report/fe/fe_memory.md)."""
    r = subprocess.run([sys.executable, str(SCRIPT), "--cases", "periodic:0.8", "--csv", "/dev/null"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import re

    m = re.search(r"peak ([\d.]+) GiB est ([\d.]+) GiB", r.stdout)
    peak, est = float(m.group(1)), float(m.group(2))
    assert 1.0 <= est / peak <= 2.0, r.stdout
