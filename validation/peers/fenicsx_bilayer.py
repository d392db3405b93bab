"""Peer solver: the wrinkletk bilayer box in FEniCSx (dolfinx 0.5.2, Debian bookworm, PETSc 3.18).

Runs under Debian's /usr/bin/python3 (its numpy 1.x), NOT in the wrinkletk venv; driven by
validation/peers/compare.py through npz files:

    /usr/bin/python3 validation/peers/fenicsx_bilayer.py IN.npz OUT.npz

IN.npz (written by compare.py): Lx, Ly, nx, ny, z_levels (element interfaces, -depth..h),
h, top_dz (ny+1, nx+1) noise on the top-surface corner heights, steps (n, 4) rows
(mu_f, K_f, g_f, l_f) per load step (substrate mu = 1, K = K_over_mu, g = 1), K_over_mu,
rtol, atol, ksp_rtol, points (m, 3) reference points where u is returned.

Same model as wrinkletk (PHYSICS.md Sec. 1): total Lagrangian, W = mu/2 (J^-2/3 I1 - 3)
+ K/2 (J/g - 1)^2 per layer (film moduli/g from wrinkletk.material.layer_constants), rollers
on the sides and bottom, traction-free top.  Discretisation: Q2 Lagrange on hexahedra
(27 nodes: triquadratic, not the 20-node serendipity of wrinkletk/C3D20), quadrature degree
4 (3 x 3 x 3 Gauss points, as C3D20), same graded mesh (uniform box mapped to the same z
levels; top corner heights perturbed by the same noise; the coordinate element is
trilinear, so mid-edge nodes sit at edge midpoints as in wrinkletk).  Newton: u_0 of a step
= previous solution + increment of the exact homogeneous state; full steps (no line
search); converged when ||R_free||_inf <= max(atol, rtol ||R_free(u_0)||_inf).  Linear
solver: CG + GAMG (smoothed aggregation) with the rigid-body near-nullspace
(MatNullSpaceCreateRigidBody), options of FEniCS/performance-test for elasticity
(Chebyshev/Jacobi level smoothers, coarse_eq_limit 1000).

Timings per Newton iteration: assembly (matrix + vector), preconditioner set-up
(KSPSetUp: GAMG hierarchy), solve (KSPSolve).
"""

import sys
import time

import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

import dolfinx
import dolfinx.fem.petsc  # noqa: F401
from dolfinx import fem, geometry, mesh


def main(inp, outp):
    d = np.load(inp)
    Lx, Ly, nx, ny = float(d["Lx"]), float(d["Ly"]), int(d["nx"]), int(d["ny"])
    zl = np.asarray(d["z_levels"], dtype=float)
    h = float(d["h"])
    nz = len(zl) - 1
    t0 = time.perf_counter()
    dom = mesh.create_box(MPI.COMM_WORLD, [np.array([0.0, 0.0, 0.0]), np.array([Lx, Ly, 1.0])], [nx, ny, nz],
                          cell_type=mesh.CellType.hexahedron)
    x = dom.geometry.x
    k = np.rint(x[:, 2] * nz).astype(int)
    x[:, 2] = zl[k]
    top = k == nz
    i = np.rint(x[top, 0] / (Lx / nx)).astype(int)
    j = np.rint(x[top, 1] / (Ly / ny)).astype(int)
    x[top, 2] += d["top_dz"][j, i]
    V = fem.VectorFunctionSpace(dom, ("Lagrange", 2))
    Q = fem.FunctionSpace(dom, ("DG", 0))
    tdim = dom.topology.dim
    ncell = dom.topology.index_map(tdim).size_local
    mid = mesh.compute_midpoints(dom, tdim, np.arange(ncell, dtype=np.int32))
    film = mid[:, 2] > 0.0
    mu, K, g = fem.Function(Q), fem.Function(Q), fem.Function(Q)
    u, du = fem.Function(V), fem.Function(V)
    v, w = ufl.TestFunction(V), ufl.TrialFunction(V)
    F = ufl.Identity(3) + ufl.grad(u)
    J = ufl.det(F)
    I1 = ufl.tr(F.T * F)
    psi = mu / 2 * (J ** (-2.0 / 3.0) * I1 - 3) + K / 2 * (J / g - 1) ** 2
    dx = ufl.Measure("dx", domain=dom, metadata={"quadrature_degree": 4})
    Res = ufl.derivative(psi * dx, u, v)
    a = fem.form(ufl.derivative(Res, u, w))
    L = fem.form(-Res)
    fdim = tdim - 1

    def side(ax, val):
        return mesh.locate_entities_boundary(dom, fdim, lambda p: np.isclose(p[ax], val))

    bcs = []
    for ax, vals in ((0, (0.0, Lx)), (1, (0.0, Ly)), (2, (zl[0],))):
        for val in vals:
            dofs = fem.locate_dofs_topological(V.sub(ax), fdim, side(ax, val))
            bcs.append(fem.dirichletbc(PETSc.ScalarType(0), dofs, V.sub(ax)))
    A = fem.petsc.create_matrix(a)
    b = fem.petsc.create_vector(L)
    coords = V.tabulate_dof_coordinates()[:, :3]
    cv = PETSc.Vec().createWithArray(np.ascontiguousarray(coords.ravel()))
    cv.setBlockSize(3)
    ns = PETSc.NullSpace().createRigidBody(cv)
    bc_dofs = np.unique(np.concatenate([bc.dof_indices()[0] for bc in bcs]))
    free = np.ones(b.getLocalSize(), bool)
    free[bc_dofs] = False
    opts = PETSc.Options()
    for kk, vv in {"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": float(d["ksp_rtol"]), "ksp_max_it": 5000,
                   "pc_gamg_coarse_eq_limit": 1000, "mg_levels_ksp_type": "chebyshev",
                   "mg_levels_pc_type": "jacobi", "mg_levels_esteig_ksp_type": "cg",
                   "matptap_via": "scalable", "ksp_norm_type": "unpreconditioned"}.items():
        opts[kk] = vv
    ksp = PETSc.KSP().create(dom.comm)
    ksp.setFromOptions()
    setup_time = time.perf_counter() - t0
    rows = []
    Kr = float(d["K_over_mu"])
    l_prev = 1.0
    rtol, atol = float(d["rtol"]), float(d["atol"])
    for s, (mu_f, K_f, g_f, l_f) in enumerate(d["steps"]):
        mu.x.array[:] = np.where(film, mu_f, 1.0)
        K.x.array[:] = np.where(film, K_f, Kr)
        g.x.array[:] = np.where(film, g_f, 1.0)
        dl = l_f - l_prev
        du.interpolate(lambda p: np.vstack([0 * p[0], 0 * p[0], np.where(p[2] > 0, dl * p[2], 0.0)]))
        u.x.array[:] += du.x.array
        l_prev = l_f
        r0 = None
        for it in range(30):
            ta = time.perf_counter()
            with b.localForm() as bl:
                bl.set(0.0)
            fem.petsc.assemble_vector(b, L)
            b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            fem.petsc.set_bc(b, bcs)
            res = float(np.abs(b.array[free]).max())
            tb = time.perf_counter()
            if r0 is None:
                r0 = res
            if res <= max(atol, rtol * r0):
                rows.append([s, it, res, tb - ta, 0.0, 0.0, 0, 0.0])
                break
            A.zeroEntries()
            fem.petsc.assemble_matrix(A, a, bcs=bcs)
            A.assemble()
            A.setBlockSize(3)
            A.setNearNullSpace(ns)
            tc = time.perf_counter()
            ksp.setOperators(A)
            ksp.setUp()
            td = time.perf_counter()
            ksp.solve(b, du.vector)
            du.x.scatter_forward()
            te = time.perf_counter()
            u.x.array[:] += du.x.array
            rows.append([s, it, res, tc - ta, td - tc, te - td, ksp.getIterationNumber(), 0.0])
            if ksp.getConvergedReason() < 0:
                raise RuntimeError(f"KSP diverged, reason {ksp.getConvergedReason()}")
        else:
            raise RuntimeError(f"Newton: no convergence at step {s}")
    pts = np.asarray(d["points"], dtype=float)
    tree = geometry.BoundingBoxTree(dom, tdim)
    cand = geometry.compute_collisions(tree, pts)
    cells = geometry.compute_colliding_cells(dom, cand, pts)
    cell = np.array([cells.links(q)[0] for q in range(len(pts))], dtype=np.int32)
    up = u.eval(pts, cell)
    np.savez(outp, rows=np.array(rows), u_points=up, dof=V.dofmap.index_map.size_global * 3,
             setup_time=setup_time, version=dolfinx.__version__,
             petsc=".".join(map(str, PETSc.Sys.getVersion())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1], sys.argv[2]))
