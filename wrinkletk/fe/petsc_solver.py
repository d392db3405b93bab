"""PETSc linear-solver backend: KSP (CG / GMRES / MINRES) + GAMG with the rigid-body near-nullspace.

Implements the :class:`.solver_protocol.LinearSolver` contract (``setup``, ``solve``,
``solve_descent``, ``set_shift_metric``, ``rtol``, ``modified_newton``, ``info``), registered as
"petsc", on PETSc (petsc4py; Balay et al., *PETSc/TAO Users Manual*, ANL-21/39, Rev. 3.18):

- the assembled tangent (scipy sparse, any format; BSR 3x3 from :class:`.assembly.Assembler`
  is used as is, others are converted) is copied into a PETSc ``aij`` matrix (the default;
  block size 3 set, so that GAMG aggregates nodes) or ``baij`` (block size 3; GAMG in PETSc
  3.18 cannot build its graph from BAIJ, so the preconditioner then works on an AIJ copy made
  by ``MatConvert`` at every setup: faster products, twice the matrix memory), preallocated
  exactly from the block pattern; later ``setup`` calls with the same pattern refill the
  values in place (``MatZeroEntries`` + ``MatSetValuesBlockedLocal`` from the block CSR, no
  new allocation);
- preconditioner ``pc``: "gamg", PCGAMG (smoothed aggregation; Adams, Bayraktar, Brown & Gerlach,
  SC 2004) with the six rigid-body modes as near-nullspace (``MatNullSpaceCreateRigidBody`` from
  the node coordinates), the PETSc analogue of :class:`.linsolve.AMGSolver`; or "pmg" (Hex20,
  one process): the library's two-level p-multigrid :class:`.multigrid.PMultigrid` as a
  ``PCPYTHON`` shell (:mod:`.petsc_pmg`), the PETSc analogue of :class:`.linsolve.PMGSolver`;
- Krylov method ``krylov``: "cg", "gmres" (restart 100, right preconditioning), "minres" or
  "auto" (CG; when PETSc's CG meets p^T A p <= 0 or an indefinite preconditioner,
  ``KSP_DIVERGED_INDEFINITE_MAT/PC``, the solve continues from the CG iterate with GMRES and
  ``negative_curvature`` is reported, as :func:`.krylov.krylov_solve` does); with pc "pmg" all
  of them apply the cycle as a fixed linear operator, except KSPFCG (``flexible``, krylov "cg");
- ``solve_descent``: CG on A, and at negative curvature CG on A + sigma M_f with a GAMG
  hierarchy of the shifted matrix (the counterpart of
  :meth:`.linsolve._IterativeSolver.solve_descent`);
- tolerance as our iterative solvers: the true (unpreconditioned) residual
  ||b - A x||_2 <= rtol ||b||_2 (CG and right-preconditioned GMRES monitor it directly; the
  final true residual is recomputed and reported in ``info["residual"]``);
- hierarchy reuse as :class:`.linsolve._IterativeSolver`: the GAMG hierarchy of the first
  matrix is kept (``KSPSetReusePreconditioner``) while solves converge in at most
  ``rebuild_iterations`` iterations; otherwise it is rebuilt from the current matrix and the
  solve repeated.

Distributed matrices: ``setup`` also accepts an operator with a ``layout``
(:class:`Layout`) and block values ``data`` (:class:`.distributed.DistributedOperator`):
each rank then adds its local element blocks (``ADD_VALUES``; PETSc sends the blocks of
rows owned by other ranks at assembly) and right-hand sides / solutions are exchanged as
replicated numpy vectors in the serial node numbering (``Layout.p2s``).

Extra PETSc options: ``options`` (dict, e.g. ``{"pc_gamg_threshold": 0.02}``, on top of
GAMG_DEFAULTS) are set under this solver's prefix ``wtk_<n>_``; command-line / ``PETSC_OPTIONS`` options with that prefix
also apply (``ksp_view``, ``ksp_monitor``, ...).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, SolverError
from .bsr import BSROperator, ScalarBSR, dirichlet_mask, free_metric_blocks
from .krylov import KRYLOV
from .memory import coarse_lu_threshold
from .petsc_pmg import PMGShell, check_pc, release_at_exit
from .solver_protocol import SolverBase, register_solver

# GAMG options set unless ``options`` says otherwise: no graph squaring (PETSc 3.18 squares the graph on
# the first level by default: large aggregates, a weak hierarchy for the film/substrate tangent) and a
# strength threshold 0.05 (pyamg's theta); the comparison: validation/report-full/fe/scaling_gamg.md
GAMG_DEFAULTS = {"pc_gamg_square_graph": 0, "pc_gamg_threshold": 0.05}
# Global (unprefixed: PETSc reads them without the solver's prefix) options set unless already given.
# mat_product_clear: free the intermediate data of GAMG's Galerkin products P^T A P after each product
# (on several ranks the MPIAIJ PtAP otherwise keeps them for a numeric reuse that GAMG, without
# interpolation reuse, never makes; validation/report-full/fe/scaling_mpi_memory.md)
GLOBAL_DEFAULTS = {"mat_product_clear": 1}
MAT_TYPES = ("aij", "baij")
_ids = itertools.count()


def petsc_available() -> tuple[bool, str]:
    """(True, version) if petsc4py and mpi4py import, else (False, reason)."""
    try:
        from mpi4py import MPI  # noqa: F401
        from petsc4py import PETSc
    except Exception as exc:  # ImportError, or a binary mismatch (numpy ABI) raising something else
        return False, f"petsc4py/mpi4py not importable ({type(exc).__name__}: {exc})"
    return True, ".".join(map(str, PETSc.Sys.getVersion()))


@dataclass
class Layout:
    """How the rows of a (possibly distributed) block matrix map to PETSc.

    ``indptr``, ``indices``: this rank's block-CSR pattern in *local* block numbering;
    ``l2p`` (n_local,): local block -> PETSc global block; ``n_owned``: blocks owned by this
    rank (PETSc rows rstart .. rstart + n_owned - 1); ``n_global``: all blocks;
    ``d_nnz``/``o_nnz`` (n_owned,): blocks per owned row inside / outside the owned column
    range (exact preallocation); ``coords`` (n_owned, 3): coordinates of the owned nodes
    (rigid-body modes); ``p2s`` (n_global,): PETSc block -> serial (replicated-vector) block,
    None = identity; ``zero_positions``: flat positions of ``data.ravel()`` that are sent as 0
    (identity diagonals of constrained DOFs on ranks that do not own the row, so that the
    sum over ranks is 1); ``comm``: mpi4py communicator (None = serial).
    """

    indptr: np.ndarray
    indices: np.ndarray
    l2p: np.ndarray
    n_owned: int
    n_global: int
    d_nnz: np.ndarray
    o_nnz: np.ndarray
    coords: np.ndarray
    p2s: np.ndarray | None = None
    zero_positions: np.ndarray | None = None
    comm: object = None

    @classmethod
    def serial(cls, A: sp.bsr_matrix, X: np.ndarray) -> "Layout":
        nb = A.shape[0] // 3
        indptr = np.asarray(A.indptr, dtype=np.int32)
        indices = np.asarray(A.indices, dtype=np.int32)
        counts = np.diff(indptr).astype(np.int32)
        return cls(indptr, indices, np.arange(nb, dtype=np.int32), nb, nb, counts, np.zeros(nb, np.int32),
                   np.ascontiguousarray(X, dtype=np.float64).reshape(nb, 3))


def _as_bsr3(A) -> sp.bsr_matrix:
    if isinstance(A, ScalarBSR):  # scalar blocks m I3 (the mass M*): PETSc's shifted copies take full blocks
        return A.tobsr()
    if sp.isspmatrix_bsr(A) and A.blocksize == (3, 3):
        if not A.has_sorted_indices:
            A = A.sorted_indices()
        return A
    if A.shape[0] % 3:
        raise InputError(f"PETSc solver: matrix size {A.shape[0]} is not a multiple of 3 (3 DOF per node)")
    return sp.bsr_matrix(A, blocksize=(3, 3)).sorted_indices()


@register_solver
class PETScSolver(SolverBase):
    """KSP + GAMG (rigid-body near-nullspace) or the library's p-multigrid on a PETSc AIJ/BAIJ copy of the tangent.

    ``X``: (n_nodes, 3) coordinates of the unknown nodes (serial use; a distributed operator
    brings its own in its layout).  ``mat_type``: "aij" (block size 3) or "baij" (+ AIJ copy for GAMG).
    ``rtol`` 1e-10 by default, the tolerance the model gives its pyamg solvers.

    ``pc``: "gamg" (default) or "pmg": the two-level p-multigrid Hex20 -> Hex8 of
    :class:`.multigrid.PMultigrid` on ``mesh`` / ``node_map`` as a shell preconditioner
    (:mod:`.petsc_pmg`; one process only), with ``pmg_options`` (PMultigrid keywords: smoother,
    coarse_direct_below, coarse_rtol, ...).  Its fine smoother is refreshed at every ``setup``
    (as :class:`.linsolve.PMGSolver`), the Galerkin coarse level rebuilt by the reuse rule.  The
    cycle is applied as a fixed linear operator (SA V-cycle on the Hex8 level above
    ``coarse_direct_below``); ``flexible`` = True lets ``krylov = "cg"`` run KSPFCG with the
    variable Krylov coarse solve instead (PETSc's FCG has no test of p^T A p <= 0, so the paths
    that must detect an indefinite matrix, "auto" and ``solve_descent``, keep the fixed cycle;
    measurements: validation/report/fe/fe_petsc_pmg.md).
    """

    name = "petsc"

    def __init__(self, X: np.ndarray | None = None, rtol: float = 1e-10, maxiter: int = 2000,
                 krylov: str = "auto", mat_type: str = "aij", rebuild_iterations: int = 200,
                 reuse: bool = True, options: dict | None = None, shift_floor: float = 1e-4,
                 shift_growth: float = 4.0, shift_attempts: int = 8, descent_rtol: float = 1e-6,
                 modified_newton: bool = False, pc: str = "gamg", mesh=None, node_map=None,
                 pmg_options: dict | None = None, flexible: bool = False):
        super().__init__(modified_newton)
        if krylov not in KRYLOV:
            raise InputError(f"krylov = {krylov!r}: must be one of {', '.join(KRYLOV)}")
        if mat_type not in MAT_TYPES:
            raise InputError(f"mat_type = {mat_type!r}: must be one of {', '.join(MAT_TYPES)}")
        ok, why = petsc_available()
        if not ok:
            raise InputError(f"PETSc solver: {why}; install: docs/petsc.md")
        from petsc4py import PETSc

        check_pc(pc, PETSc.COMM_WORLD.getSize())
        self.PETSc = PETSc
        self.pc_type, self.flexible = pc, bool(flexible)
        self.pmg = self.shell = None
        self._pmg_sigma = 0.0  # the shift of the operator the p-multigrid hierarchy was built from
        if pc == "pmg":
            self.pmg, self.shell = _pmg_for(mesh, node_map, pmg_options)
            release_at_exit(self)
        self.X = None if X is None else np.ascontiguousarray(X, dtype=np.float64)
        self.rtol, self.maxiter, self.krylov, self.mat_type = rtol, maxiter, krylov, mat_type
        self.rebuild_iterations, self.reuse = rebuild_iterations, reuse
        self.prefix = f"wtk_{next(_ids)}_"
        self.options = dict(options or {})
        self.mat = self.ksp = None
        self.layout: Layout | None = None
        self._key = None
        self._fresh = False
        self.direction = None
        # solve_descent (Psi-tc relaxation, .relax): the shifted copy B = A + sigma M_f (M: shift_metric, on
        # the pattern of the matrix), the last shift that gave an SPD B
        self.shift_floor, self.shift_growth, self.shift_attempts = shift_floor, shift_growth, int(shift_attempts)
        self.descent_rtol = float(descent_rtol)
        self.sigma = 0.0
        self._A = None
        self.bmat = self.bpmat = None
        self._mf_cache = None
        self.info.update(solves=0, krylov_iterations=0)

    @classmethod
    def for_mesh(cls, mesh, node_map, X_unknown, **options):
        """The rigid-body modes of the unknown nodes (GAMG's near-nullspace); for ``pc = "pmg"`` also
        the mesh and node map, the Hex8 level factorised below :func:`.memory.coarse_lu_threshold`
        coarse DOF (as :meth:`.linsolve.PMGSolver.for_mesh`)."""
        if options.get("pc") == "pmg":
            pmg = {"coarse_direct_below": coarse_lu_threshold(node_map is not None)} \
                | dict(options.pop("pmg_options", None) or {})
            return cls(X=X_unknown, mesh=mesh, node_map=node_map, pmg_options=pmg, **options)
        options.pop("pmg_options", None)
        return cls(X=X_unknown, **options)

    @classmethod
    def scene_options(cls, fe) -> dict:
        """``fe.modified_newton``, the preconditioner ``fe.petsc_pc`` and, for "pmg", its fine-level
        smoother ``fe.smoother``."""
        opts = super().scene_options(fe) | {"pc": fe.petsc_pc}
        return opts | ({"pmg_options": {"smoother": fe.smoother}} if fe.petsc_pc == "pmg" else {})

    @classmethod
    def available(cls) -> tuple[bool, str]:
        ok, why = petsc_available()
        return (True, "") if ok else (False, f"{why}; install: docs/petsc.md")

    # ------------------------------------------------------------------ matrix
    def _new_mat(self, lay: Layout):
        """An empty matrix of this layout: exact preallocation, block size 3, local-to-global map."""
        PETSc = self.PETSc
        comm = PETSc.COMM_WORLD if lay.comm is not None else PETSc.COMM_SELF
        n, N = 3 * lay.n_owned, 3 * lay.n_global
        M = PETSc.Mat().create(comm=comm)
        M.setSizes(((n, N), (n, N)), bsize=3)
        M.setType(self.mat_type)
        if self.mat_type == "baij":
            M.setPreallocationNNZ((lay.d_nnz.astype(PETSc.IntType), lay.o_nnz.astype(PETSc.IntType)))
        else:  # scalar rows: 3 per block row, 3 columns per block
            M.setPreallocationNNZ((np.repeat(3 * lay.d_nnz, 3).astype(PETSc.IntType),
                                   np.repeat(3 * lay.o_nnz, 3).astype(PETSc.IntType)))
        M.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)  # the preallocation is exact
        M.setOption(PETSc.Mat.Option.SYMMETRIC, True)
        if lay.comm is not None:
            M.setOption(PETSc.Mat.Option.SUBSET_OFF_PROC_ENTRIES, True)  # same communication every refill
        M.setLGMap(self._lgmap, self._lgmap)
        return M

    def _create(self, lay: Layout) -> None:
        PETSc = self.PETSc
        comm = PETSc.COMM_WORLD if lay.comm is not None else PETSc.COMM_SELF
        n, N = 3 * lay.n_owned, 3 * lay.n_global
        self._lgmap = PETSc.LGMap().create(lay.l2p.astype(PETSc.IntType), bsize=3, comm=comm)
        M = self._new_mat(lay)
        self.mat = M
        self.pmat = None
        self.bmat = self.bpmat = None  # the shifted copy follows the layout
        self.layout = lay
        # near-nullspace: rigid-body modes of the owned nodes
        xv = PETSc.Vec().createMPI((n, N), bsize=3, comm=comm) if lay.comm is not None else \
            PETSc.Vec().createSeq(N, bsize=3, comm=comm)
        xv.setArray(np.ascontiguousarray(lay.coords, dtype=np.float64).ravel())
        self._nullspace = PETSc.NullSpace().createRigidBody(xv)
        self._b, self._x = M.createVecs()
        self._r = self._b.duplicate()

    def _fill_into(self, M, data: np.ndarray):
        """Refill M's values from block data in the layout's order (constrained-row zeros applied); returns M."""
        PETSc = self.PETSc
        lay = self.layout
        v = np.asarray(data, dtype=np.float64).reshape(-1)
        if lay.zero_positions is not None and lay.zero_positions.size:
            v = v.copy()
            v[lay.zero_positions] = 0.0
        M.zeroEntries()
        M.setValuesBlockedLocalCSR(lay.indptr.astype(PETSc.IntType), lay.indices.astype(PETSc.IntType), v,
                                   addv=PETSc.InsertMode.ADD_VALUES)
        M.assemble()
        return M

    def _fill(self, data: np.ndarray) -> None:
        self._fill_into(self.mat, data)
        if self.shell is not None:  # the p-multigrid works on the scipy BSR tangent: no copy for the PC
            self.pmat = self.mat
        elif self.mat_type == "baij":  # GAMG (PETSc 3.18) builds its graph from AIJ only: an AIJ copy for the PC
            self.pmat = self.mat.convert("aij", out=self.pmat)
        else:
            self.pmat = self.mat
        self.pmat.setNearNullSpace(self._nullspace)

    def _make_ksp(self) -> None:
        PETSc = self.PETSc
        ksp = PETSc.KSP().create(comm=self.mat.getComm())
        ksp.setOptionsPrefix(self.prefix)
        opts = PETSc.Options(self.prefix)
        for k, val in GAMG_DEFAULTS.items():  # unless PETSC_OPTIONS / the command line set them
            if not opts.hasName(k):
                opts[k] = val
        for k, val in self.options.items():
            opts[k] = val
        glob = PETSc.Options()
        for k, val in GLOBAL_DEFAULTS.items():
            if not glob.hasName(k):
                glob[k] = val
        ksp.setOperators(self.mat, self.pmat)
        pc = ksp.getPC()
        if self.shell is not None:
            pc.setType(PETSc.PC.Type.PYTHON)
            pc.setPythonContext(self.shell)
        else:
            pc.setType("gamg")
        ksp.setInitialGuessNonzero(False)
        self.ksp = ksp
        self._set_method("gmres" if self.krylov == "gmres" else ("minres" if self.krylov == "minres" else "cg"))
        ksp.setFromOptions()

    def _set_method(self, method: str, flexible: bool = False) -> None:
        """KSP type, PC side and norm of ``method``; ``flexible`` (CG with pc "pmg"): KSPFCG with the
        variable cycle when the p-multigrid's coarse solve is a Krylov one."""
        PETSc = self.PETSc
        ksp = self.ksp
        if self.shell is not None:  # the p-multigrid cycle: variable (Krylov coarse solve) only in FCG
            self.shell.variable = flexible and method == "cg" and self.pmg.variable
            if self.shell.variable:
                method = "fcg"
        ksp.setType(method)
        if method == "gmres":
            ksp.setGMRESRestart(100)
            ksp.setPCSide(PETSc.PC.Side.RIGHT)
            ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        elif method in ("cg", "fcg"):
            ksp.setPCSide(PETSc.PC.Side.LEFT)
            ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        else:  # MINRES monitors the preconditioned residual (the only norm PETSc 3.18 offers for it)
            ksp.setPCSide(PETSc.PC.Side.LEFT)
            ksp.setNormType(PETSc.KSP.NormType.PRECONDITIONED)
        self._method = "cg" if method == "fcg" else method

    def setup(self, A) -> None:
        """Copy A's values into the PETSc matrix (created at the first call or when the pattern changes)."""
        t0 = time.perf_counter()
        if hasattr(A, "layout"):  # distributed operator (.distributed.DistributedOperator)
            if self.shell is not None:
                raise InputError("pc = 'pmg' with a distributed tangent: the p-multigrid preconditioner runs on "
                                 "the serial BSR tangent of one process; allowed: pc = 'gamg'")
            lay, data = A.layout, A.data
        else:
            A = _as_bsr3(A)
            data = A.data
            if self.X is None:
                raise InputError("PETSc solver: node coordinates X are needed for the rigid-body modes")
            key = (A.shape, A.indptr.size, A.indices.size)
            lay = self.layout if (self.layout is not None and key == self._key
                                  and np.array_equal(self.layout.indices, A.indices)) else None
            if lay is None:
                lay = Layout.serial(A, self.X)
                self._key = key
        if self.mat is None or lay is not self.layout:
            self._create(lay)
            self.ksp = None
        self._fill(data)
        self._A = A
        self._fresh = False
        self._reset_solve_info()
        if self.ksp is None or not self.reuse:
            if self.ksp is None:
                self._make_ksp()
            self._rebuild()
        else:
            self.ksp.setOperators(self.mat, self.pmat)
            self.ksp.getPC().setReusePreconditioner(True)
            if self.pmg is not None:  # the fine smoother follows the matrix, the coarse level is kept
                self.pmg.update(self._pmg_operator(self._pmg_sigma))
        self.info["setup_time"] = time.perf_counter() - t0

    def _pmg_operator(self, sigma: float) -> BSROperator:
        """The serial tangent A (sigma 0) or A + sigma M_f as the p-multigrid's BSR operator."""
        if sigma == 0.0:
            return BSROperator(self._A)
        Mf = self._metric_free()[0]
        return BSROperator(sp.bsr_matrix((np.asarray(self._A.data) + sigma * Mf, self._A.indices, self._A.indptr),
                                         shape=self._A.shape))

    def _rebuild(self, ops=None, sigma: float = 0.0) -> None:
        """New hierarchy from ``ops`` = (operator, preconditioning matrix), default (A, its AIJ): GAMG's,
        or the p-multigrid's (fine smoother and Galerkin coarse level) of A + ``sigma`` M_f."""
        t0 = time.perf_counter()
        if self.pmg is not None:
            self.pmg.update(self._pmg_operator(sigma))
            self.pmg.build_coarse()
            self._pmg_sigma = float(sigma)
            self.info.update(self.pmg.info)
        self.ksp.getPC().setReusePreconditioner(False)
        self.ksp.setOperators(*(ops or (self.mat, self.pmat)))
        self.ksp.setUp()
        self.ksp.getPC().setReusePreconditioner(True)
        self._fresh = True
        self.info["setups"] += 1
        self.info["pc_setup_time"] = time.perf_counter() - t0

    # ------------------------------------------------------------------ solve
    def _scatter_in(self, b: np.ndarray) -> None:
        lay = self.layout
        rs = self.mat.getOwnershipRange()[0] // 3
        own = np.arange(rs, rs + lay.n_owned)
        idx = own if lay.p2s is None else lay.p2s[own]
        self._b.setArray(np.ascontiguousarray(b.reshape(-1, 3)[idx]).ravel())

    def _gather_out(self) -> np.ndarray:
        lay = self.layout
        xo = self._x.getArray(readonly=True)
        if lay.comm is None:
            return np.array(xo, dtype=np.float64)
        parts = lay.comm.allgather(np.array(xo))
        xp = np.concatenate(parts).reshape(-1, 3)
        x = np.empty_like(xp)
        x[lay.p2s] = xp
        return x.ravel()

    def _ksp_run(self, bnorm: float, left: int, x0: bool, rtol: float | None = None) -> tuple[int, int]:
        """KSP solve of self._b into self._x to ||r|| <= rtol ||b|| (default self.rtol) in at most ``left``
        iterations; returns (iterations, converged reason)."""
        ksp = self.ksp
        ksp.setInitialGuessNonzero(x0)
        ksp.setTolerances(rtol=0.0, atol=(self.rtol if rtol is None else rtol) * bnorm, max_it=max(1, left))
        ksp.solve(self._b, self._x)
        return int(ksp.getIterationNumber()), int(ksp.getConvergedReason())

    def _run(self, bnorm: float) -> dict:
        KSPR = self.PETSc.KSP.ConvergedReason
        indefinite = (KSPR.DIVERGED_INDEFINITE_MAT, KSPR.DIVERGED_INDEFINITE_PC)
        total, negative, method = 0, False, self.krylov if self.krylov != "auto" else "cg"
        # FCG only for krylov "cg": it has no p^T A p <= 0 test, which "auto" needs
        self._set_method(method, flexible=self.flexible and self.krylov == "cg")
        self._x.set(0.0)
        its, reason = self._ksp_run(bnorm, self.maxiter, False)
        total += its
        if self._method == "cg" and reason in indefinite:
            negative = True
        if self.krylov == "auto" and reason in indefinite:
            self._set_method("gmres")
            its, reason = self._ksp_run(bnorm, self.maxiter - total, True)
            total += its
            method = "cg->gmres"
            self._set_method("cg")
        elif self.krylov == "minres" and reason in indefinite:  # indefinite PC: MINRES needs an SPD one
            self._set_method("gmres")
            self._x.set(0.0)
            its, reason = self._ksp_run(bnorm, self.maxiter - total, False)
            total += its
            method = "minres->gmres"
            self._set_method("minres")
        self.mat.mult(self._x, self._r)
        self._r.aypx(-1.0, self._b)  # r = b - A x
        res = self._r.norm() / (bnorm or 1.0)
        return {"method": method, "iterations": total, "residual": float(res), "converged": bool(reason > 0),
                "reason": reason, "negative_curvature": negative, "min_curvature": np.nan}

    def solve(self, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64).ravel()
        self._scatter_in(b)
        bnorm = self._b.norm()
        if bnorm == 0.0:
            self.info.update(method=self.krylov, iterations=0, residual=0.0, converged=True, rebuilt=False,
                             negative_curvature=False, min_curvature=np.nan, solve_time=0.0, sigma=0.0)
            self.info["solves"] += 1
            return np.zeros_like(b)
        ki = self._run(bnorm)
        rebuilt = False
        if self.reuse and not self._fresh and (not ki["converged"] or ki["iterations"] > self.rebuild_iterations):
            its0, neg0 = ki["iterations"], ki["negative_curvature"]
            self._rebuild()
            ki = self._run(bnorm)
            ki["iterations"] += its0
            ki["negative_curvature"] = ki["negative_curvature"] or neg0
            rebuilt = True
        self.info.update(ki, rebuilt=rebuilt, solve_time=time.perf_counter() - t0, sigma=0.0)
        self.info["solves"] += 1
        self.info["krylov_iterations"] += ki["iterations"]
        x = self._gather_out()
        if not ki["converged"] or not np.all(np.isfinite(x)):
            raise SolverError(f"petsc-{ki['method']}: no convergence to rtol {self.rtol:g} in {self.maxiter} "
                              f"iterations (reason {ki['reason']}, relative residual {ki['residual']:.2e})")
        return x

    # ------------------------------------------------------------------ modified Newton (relaxation)
    def _metric_free(self) -> tuple[np.ndarray, float]:
        """Block values of M_f (``shift_metric`` with the constrained rows and columns zeroed) in the
        order of the current matrix's blocks, and the mean over the free DOFs of diag(A) / diag(M_f)
        (the scale of the pencil's spectrum, as :meth:`.linsolve._IterativeSolver._shift_scale`).

        Constrained DOFs: identity rows of this rank's blocks (:func:`.bsr.dirichlet_mask`;
        distributed: a DOF is constrained if it is on any rank).  ``shift_metric`` None: identity."""
        A = self._A
        dist = hasattr(A, "layout")
        local = A._local() if dist else A
        c = self._mf_cache  # (metric, layout, data, scale): references, not ids (an id can be reused)
        if c is not None and c[0] is self.shift_metric and c[1] is self.layout:
            return c[2], c[3]
        M = self.shift_metric
        if M is None:
            data = None
        elif dist:
            data = np.array(M.data, dtype=np.float64)
        else:
            Mb = _as_bsr3(M)
            if not (np.array_equal(Mb.indptr, local.indptr) and np.array_equal(Mb.indices, local.indices)):
                raise ValueError("shift_metric: its block pattern differs from that of the matrix")
            data = np.array(Mb.data, dtype=np.float64)
        if data is not None and data.shape != local.data.shape:
            raise ValueError(f"shift_metric: {data.shape[0]} blocks, the matrix has {local.data.shape[0]}")
        fixed = dirichlet_mask(local)
        if dist:
            fixed = A.asm.allreduce(fixed.astype(np.float64)) > 0.0
        data = free_metric_blocks(local.indptr, local.indices, data, ~fixed)
        Mop = A.asm.bsr(data) if dist else sp.bsr_matrix((data, local.indices, local.indptr), shape=local.shape)
        dA, dM = A.diagonal(), Mop.diagonal()
        ok = ~fixed & (dM > 0)
        scale = float(np.mean(dA[ok] / dM[ok])) if ok.any() else 1.0
        self._mf_cache = (self.shift_metric, self.layout, data, scale)
        return data, scale

    def _shifted(self, sigma: float, Mf: np.ndarray) -> None:
        """B = A + sigma M_f into the shifted copy (same layout) and a new hierarchy built from B."""
        if self.bmat is None:
            self.bmat = self._new_mat(self.layout)
        self._fill_into(self.bmat, np.asarray(self._A.data) + sigma * Mf)
        if self.mat_type == "baij" and self.shell is None:
            self.bpmat = self.bmat.convert("aij", out=self.bpmat)
        else:
            self.bpmat = self.bmat
        self.bpmat.setNearNullSpace(self._nullspace)
        self._rebuild((self.bmat, self.bpmat), sigma)

    def solve_descent(self, b: np.ndarray) -> np.ndarray:
        """A descent direction for an energy with Hessian A (used by :func:`.relax.relax`):
        x = A^-1 b if A is SPD, else the modified-Newton direction x = (A + sigma M_f)^-1 b with
        A + sigma M_f SPD (Nocedal & Wright, *Numerical Optimization*, 2nd ed., Sec. 3.4): for
        b = -R, R.x = -b^T B^-1 b < 0.  The PETSc counterpart of
        :meth:`.linsolve._IterativeSolver.solve_descent`.

        Path: PETSc CG on A with the current hierarchy (a stale hierarchy that does not converge
        is rebuilt once, as in :meth:`solve`).  CG stopping with ``KSP_DIVERGED_INDEFINITE_MAT``
        or ``_PC`` proves A indefinite; then CG on B = A + sigma M_f with a GAMG hierarchy built
        from B, to ``descent_rtol`` (any CG iterate of an SPD B is a descent direction), sigma
        multiplied by ``shift_growth`` while B is still indefinite (at most ``shift_attempts``
        times).  PETSc's CG does not return the direction of negative curvature, so sigma
        cannot start from its Rayleigh quotient as the pyamg solvers do: it starts from half the
        last shift that worked (the spectrum moves slowly between relaxation steps, and the
        half lets it come down) or ``shift_floor`` x the mean of diag(A) / diag(M_f),
        whichever is larger.  The hierarchy of B is kept for the next matrices (reused while it
        converges, rebuilt from A otherwise).  ``info``: method "cg" or "cg+cg-shifted", sigma
        (0: the exact Newton step), negative_curvature (A proven indefinite).
        """
        t0 = time.perf_counter()
        b = np.asarray(b, dtype=np.float64).ravel()
        self._scatter_in(b)
        bnorm = self._b.norm()
        KSPR = self.PETSc.KSP.ConvergedReason
        indefinite = (KSPR.DIVERGED_INDEFINITE_MAT, KSPR.DIVERGED_INDEFINITE_PC)
        its, reason, rebuilt, neg, sigma_used, method = 0, 1, False, False, 0.0, "cg"
        op = self.mat
        if bnorm > 0.0:
            self._set_method("cg")
            self._x.set(0.0)
            its, reason = self._ksp_run(bnorm, self.maxiter, False)
            if reason <= 0 and reason not in indefinite and self.reuse and not self._fresh:
                self._rebuild()
                rebuilt = True
                k, reason = self._ksp_run(bnorm, max(1, self.maxiter - its), True)
                its += k
            neg = reason in indefinite
            if neg:
                method = "cg+cg-shifted"
                Mf, scale = self._metric_free()
                sigma = max(0.5 * self.sigma, self.shift_floor * scale)
                rtol = max(self.rtol, self.descent_rtol)
                for attempt in range(self.shift_attempts + 1):
                    self._shifted(sigma, Mf)
                    rebuilt = True
                    self._x.set(0.0)
                    k, reason = self._ksp_run(bnorm, self.maxiter - its, False, rtol)
                    its += k
                    if reason > 0 or reason not in indefinite or attempt == self.shift_attempts \
                            or its >= self.maxiter:
                        break
                    sigma *= self.shift_growth
                self.sigma = sigma_used = sigma
                op = self.bmat
                self.ksp.setOperators(self.mat, self.pmat)  # the hierarchy of B stays (reused)
            elif reason > 0:
                self.sigma *= 0.5  # A definite: the next shift may start lower
            op.mult(self._x, self._r)
            self._r.aypx(-1.0, self._b)
            res = float(self._r.norm() / bnorm)
        else:
            self._x.set(0.0)
            res = 0.0
        converged = reason > 0
        self.info.update(method=method, iterations=its, residual=res, converged=converged, reason=reason,
                         negative_curvature=neg, min_curvature=np.nan, rebuilt=rebuilt, sigma=sigma_used,
                         lambda_min_estimate=np.nan, solve_time=time.perf_counter() - t0)
        self.info["solves"] += 1
        self.info["krylov_iterations"] += its
        x = self._gather_out()
        if not converged or not np.all(np.isfinite(x)):
            raise SolverError(f"petsc-{method}: no convergence (reason {reason}, relative residual {res:.2e}, "
                              f"sigma {sigma_used:.3g}) in {self.maxiter} iterations")
        return x

    def hierarchy_info(self) -> dict:
        """Levels and operator complexity of the current GAMG or p-multigrid hierarchy (after a setup)."""
        if self.pmg is not None:
            return {k: self.pmg.info[k] for k in ("levels", "operator_complexity")}
        pc = self.ksp.getPC()
        levels = pc.getMGLevels()
        nnz = [pc.getMGSmoother(k).getOperators()[0].getInfo()["nz_used"] for k in range(levels)]
        return {"levels": levels, "operator_complexity": float(sum(nnz) / nnz[-1]) if nnz[-1] else np.nan}


def _pmg_for(mesh, node_map, pmg_options: dict | None):
    """(PMultigrid of the mesh, its shell-PC context); InputError without a mesh of a p-multigrid element."""
    from .multigrid import PMultigrid

    if mesh is None:
        raise InputError("pc = 'pmg' (fe.petsc_pc) without a mesh: the p-multigrid needs the Hex20 mesh of a "
                         "one-process run (PETScSolver.for_mesh); allowed otherwise (the MPI model): pc = 'gamg'")
    if not mesh.element_type.supports_pmg:
        raise InputError(f"pc = 'pmg' (fe.petsc_pc) with a {mesh.element_type.name} mesh: the p-multigrid needs "
                         "a hex20 mesh; allowed: pc = 'gamg'")
    pmg = PMultigrid(mesh, node_map, **(pmg_options or {}))
    return pmg, PMGShell(pmg)


def make_petsc_solver(X: np.ndarray | None = None, rtol: float = 1e-10, **options) -> PETScSolver:
    """``PETScSolver(X, rtol, **options)``: the factory of the distributed driver (:mod:`.distributed`)."""
    return PETScSolver(X=X, rtol=rtol, **options)
