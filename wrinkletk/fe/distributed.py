"""MPI prototype of the FE model: elements partitioned by rank, distributed PETSc tangent.

The library half of the FE model under MPI (the command line, ``mpirun -n N wrinkletk fe``, is in
the CLI; docs/petsc.md).  Same scene, same algorithm, same output files as the serial
:class:`.model.FEModel`; only rank 0 writes into the output folder.

Decomposition (every rank builds the structured mesh, cheap next to the tangent):

1. elements: contiguous slabs along the longer in-plane axis, equal element counts
   (:func:`partition_elements`, by element centroid);
2. nodes (unknowns): owned by the lowest rank among the elements that contain them
   (:func:`node_owners`); PETSc numbering = nodes sorted by (owner, serial id), so that each
   rank owns a contiguous range of block rows (:func:`petsc_numbering`);
3. each rank assembles only its own elements with the serial Numba kernels
   (:class:`.assembly.Assembler` on the sub-mesh of its elements: energy, residual,
   tangent blocks, mass blocks), in a local numbering of the nodes those elements touch
   (owned + ghost nodes);
4. energy: MPI sum; residual: the local element sums are added into a ghosted PETSc
   vector (``VecGhostUpdate(ADD_VALUES, SCATTER_REVERSE)`` sums the ghost entries into
   their owners); tangent: the local blocks are added into a distributed PETSc matrix,
   preallocated exactly from the node graph (:func:`owned_row_counts`), by
   :class:`.petsc_solver.PETScSolver` (``MatSetValuesBlockedLocal``, ``ADD_VALUES``);
5. Newton, line search, load stepping, stabilisation, snapshots and checkpoints are the
   serial code (:func:`.newton.newton`, :func:`.loading.march`, :class:`.model.FEModel`)
   running on every rank on *replicated* vectors in the serial node numbering: owned
   residual entries are all-gathered (``MPI_Allgatherv``) after the ghost reduction, the
   solver's owned solution likewise, and products with the tangent or the mass matrix are
   local BSR products of the rank's own element blocks summed with ``MPI_Allreduce``
   (:class:`DistributedOperator`).  Every rank therefore takes the same decisions (step
   sizes, line search, stabilisation) on the same numbers, and the results equal the
   single-process run to the solver tolerance (different summation order and a different
   GAMG hierarchy only).

Boundary conditions as in the serial code: rollers (``bcs.roller_dofs``) or periodic sides
(``bcs.periodic_node_map`` identifies the image nodes before partitioning; elements keep
their own coordinates).  Dirichlet rows/columns are set to the identity by the serial
``bcs.apply_dirichlet`` on every rank's blocks; the identity diagonal of a constrained DOF
is then sent only by the rank that owns its node (``Layout.zero_positions``).

Limits of this prototype (docs/petsc.md): vectors (~20 of n_dof doubles in Newton and the
load stepping), the mesh and the node-element incidence are replicated on every rank, so
memory per rank falls only in the matrix, the element data and the GAMG hierarchy; a
fully distributed version would keep owned + ghost slices of u and R only (the ghosted
vector and the layout are already in place for it).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from numba import njit

from ..errors import InputError
from .assembly import Assembler, _node_elements
from .mesh import Mesh


# ---------------------------------------------------------------------------- partition
def partition_elements(mesh: Mesh, n_parts: int, axis: int | None = None) -> np.ndarray:
    """(nel,) int32 part of every element: slabs of equal element count along ``axis``
    (default: the longer in-plane axis), ordered by element centroid (ties by element id)."""
    if n_parts < 1:
        raise InputError(f"n_parts = {n_parts!r}: must be >= 1")
    if axis is None:
        axis = 0 if mesh.Lx >= mesh.Ly else 1
    centroid = mesh.X[mesh.conn, axis].mean(axis=1)
    order = np.lexsort((np.arange(mesh.n_elements), centroid))
    part = np.empty(mesh.n_elements, np.int32)
    bounds = np.linspace(0, mesh.n_elements, n_parts + 1).round().astype(np.int64)
    for r in range(n_parts):
        part[order[bounds[r]:bounds[r + 1]]] = r
    return part


def node_owners(dconn: np.ndarray, element_part: np.ndarray, n_nodes: int) -> np.ndarray:
    """(n_nodes,) owner of every unknown node: the lowest part among the elements containing it."""
    owner = np.full(n_nodes, np.iinfo(np.int32).max, dtype=np.int32)
    np.minimum.at(owner, dconn.ravel(), np.repeat(element_part, dconn.shape[1]))
    if (owner == np.iinfo(np.int32).max).any():
        raise InputError("partition: some unknown nodes belong to no element")
    return owner


def petsc_numbering(owner: np.ndarray, n_parts: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p2s, s2p, counts): PETSc block k <-> serial node p2s[k], nodes sorted by (owner, serial id);
    counts[r] = nodes owned by part r (a contiguous PETSc range)."""
    p2s = np.lexsort((np.arange(owner.size), owner)).astype(np.int32)
    s2p = np.empty_like(p2s)
    s2p[p2s] = np.arange(p2s.size, dtype=np.int32)
    return p2s, s2p, np.bincount(owner, minlength=n_parts).astype(np.int64)


@njit(cache=True)
def owned_row_counts(dconn, nptr, nelems, rows, s2p, rstart, rend):
    """Blocks per owned row of the global node graph inside (d) / outside (o) the owned
    PETSc column range [rstart, rend) (exact MPIAIJ/MPIBAIJ preallocation).  ``rows``:
    serial ids of the owned nodes; (nptr, nelems): node -> element incidence of ``dconn``."""
    npe = dconn.shape[1]
    mark = np.full(s2p.shape[0], -1, np.int64)
    d = np.zeros(rows.shape[0], np.int32)
    o = np.zeros(rows.shape[0], np.int32)
    for t in range(rows.shape[0]):
        s = rows[t]
        for p in range(nptr[s], nptr[s + 1]):
            e = nelems[p]
            for a in range(npe):
                c = dconn[e, a]
                if mark[c] != t:
                    mark[c] = t
                    q = s2p[c]
                    if rstart <= q < rend:
                        d[t] += 1
                    else:
                        o[t] += 1
    return d, o


def sub_mesh(mesh: Mesh, elements: np.ndarray) -> tuple[Mesh, np.ndarray]:
    """The mesh of the given elements (nodes renumbered) and its mesh-node ids in ``mesh``."""
    nodes = np.unique(mesh.conn[elements])
    conn = np.searchsorted(nodes, mesh.conn[elements]).astype(np.int32)
    sub = Mesh(X=mesh.X[nodes], conn=conn, element=mesh.element, layer=mesh.layer[elements],
               cell=mesh.cell[elements], lattice=mesh.lattice[nodes], shape=mesh.shape, z_levels=mesh.z_levels,
               n_sub=mesh.n_sub, Lx=mesh.Lx, Ly=mesh.Ly, h=mesh.h, depth=mesh.depth, sets={})
    return sub, nodes


# ---------------------------------------------------------------------------- assembler
class DistributedAssembler:
    """The :class:`.assembly.Assembler` interface (replicated u, R in the serial numbering)
    on a rank's own elements; collective: every rank calls every method."""

    def __init__(self, mesh: Mesh, rule, node_map: np.ndarray | None, fixed_dofs: np.ndarray, comm=None,
                 part: np.ndarray | None = None):
        from mpi4py import MPI
        from petsc4py import PETSc

        from .bcs import fixed_mask
        from .petsc_solver import Layout

        self.comm = comm or MPI.COMM_WORLD
        self.rank, self.size = self.comm.Get_rank(), self.comm.Get_size()
        self.mesh, self.rule = mesh, rule
        self.X = np.ascontiguousarray(mesh.X, dtype=np.float64)
        self.node_map = None if node_map is None else np.ascontiguousarray(node_map, dtype=np.int32)
        conn = np.ascontiguousarray(mesh.conn, dtype=np.int32)
        dconn = conn if self.node_map is None else np.ascontiguousarray(self.node_map[conn])
        self.n_nodes = mesh.n_nodes if self.node_map is None else int(self.node_map.max()) + 1
        nel = mesh.n_elements
        self.mu, self.K, self.g = np.ones(nel), np.full(nel, 20.0), np.ones(nel)
        # --- partition and numbering
        self.part = partition_elements(mesh, self.size) if part is None else np.asarray(part, np.int32)
        owner = node_owners(dconn, self.part, self.n_nodes)
        self.p2s, s2p, counts = petsc_numbering(owner, self.size)
        self.counts = counts
        rstart = int(counts[:self.rank].sum())
        rend = rstart + int(counts[self.rank])
        # --- this rank's elements and local numbering (sorted serial ids: owned and ghost nodes)
        self.elements = np.flatnonzero(self.part == self.rank).astype(np.int32)
        sub, sub_nodes = sub_mesh(mesh, self.elements)
        self.l2s = np.unique(dconn[self.elements]).astype(np.int32)
        local_map = np.searchsorted(self.l2s, sub_nodes if self.node_map is None else self.node_map[sub_nodes])
        self.local = Assembler(sub, rule, node_map=local_map.astype(np.int32))
        l2p = s2p[self.l2s]
        owned = owner[self.l2s] == self.rank
        self.owned_local = np.flatnonzero(owned)
        ghost_local = np.flatnonzero(~owned)
        self.local_order = np.concatenate((self.owned_local, ghost_local))
        # --- pattern in serial row/column numbering (only this rank's rows non-empty; same data)
        lp, li = self.local.indptr, self.local.indices
        lengths = np.zeros(self.n_nodes, np.int64)
        lengths[self.l2s] = np.diff(lp)
        self.indptr = np.zeros(self.n_nodes + 1, np.int32)
        self.indptr[1:] = np.cumsum(lengths)
        self.indices = self.l2s[li]
        # --- exact preallocation of the owned rows from the global node graph
        nptr, nelems = _node_elements(dconn, self.n_nodes)
        rows = self.p2s[rstart:rend]
        d_nnz, o_nnz = owned_row_counts(dconn, nptr, nelems, rows, s2p, rstart, rend)
        # --- identity diagonals of constrained DOFs: sent by the owner only
        fixed = fixed_mask(3 * self.n_nodes, np.asarray(fixed_dofs))
        rowof = np.repeat(np.arange(self.l2s.size), np.diff(lp))
        diag = np.flatnonzero((li == rowof) & ~owned[rowof])  # diagonal blocks of ghost rows
        zpos = [9 * p + 4 * i for i in range(3) for p in diag[fixed[3 * self.l2s[rowof[diag]] + i]]]
        Xu = self.X if self.node_map is None else self.X[np.unique(self.node_map, return_index=True)[1]]
        self.layout = Layout(indptr=lp, indices=li, l2p=l2p.astype(np.int32), n_owned=rend - rstart,
                             n_global=self.n_nodes, d_nnz=d_nnz, o_nnz=o_nnz, coords=Xu[rows],
                             p2s=self.p2s, zero_positions=np.asarray(sorted(zpos), dtype=np.int64), comm=self.comm)
        # --- ghosted residual vector (owned blocks, then ghost blocks in local_order)
        self._rvec = PETSc.Vec().createGhost(l2p[ghost_local].astype(PETSc.IntType),
                                             size=(3 * (rend - rstart), 3 * self.n_nodes), bsize=3,
                                             comm=PETSc.COMM_WORLD)
        self._PETSc = PETSc
        self._MPI = MPI
        self.R = np.zeros((self.n_nodes, 3))
        self.volumes = None

    # ------------------------------------------------------------------ collective helpers
    def allgather_owned(self, owned: np.ndarray) -> np.ndarray:
        """Owned block values (n_owned, 3) of every rank -> (n_nodes, 3) in the serial numbering."""
        MPI = self._MPI
        full = np.empty((self.n_nodes, 3))
        cnt = 3 * self.counts
        disp = np.concatenate(([0], np.cumsum(cnt)[:-1]))
        self.comm.Allgatherv(np.ascontiguousarray(owned, dtype=np.float64).ravel(),
                             [full, cnt, disp, MPI.DOUBLE])
        out = np.empty_like(full)
        out[self.p2s] = full
        return out

    def allreduce(self, x):
        MPI = self._MPI
        if np.isscalar(x) or np.ndim(x) == 0:
            return self.comm.allreduce(float(x), op=MPI.SUM)
        out = np.empty_like(x)
        self.comm.Allreduce(np.ascontiguousarray(x), out, op=MPI.SUM)
        return out

    # ------------------------------------------------------------------ Assembler interface
    @property
    def n_dof(self) -> int:
        return 3 * self.n_nodes

    @property
    def energy_scale(self) -> float:
        return self.allreduce(self.local.energy_scale)

    def set_layers(self, **layer) -> None:
        self.local.set_layers(**layer)
        Assembler.set_layers(self, **layer)  # the global per-element moduli (snapshots use them)

    def _local_u(self, u: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(u, dtype=np.float64).reshape(-1, 3)[self.l2s])

    def assemble(self, u: np.ndarray, tangent: bool = True) -> float:
        """E(u) (all ranks), self.R (replicated) and this rank's tangent blocks self.data."""
        E = self.local.assemble(self._local_u(u), tangent)
        with self._rvec.localForm() as lf:
            lf.setArray(self.local.R[self.local_order].ravel())
        self._rvec.ghostUpdate(addv=self._PETSc.InsertMode.ADD_VALUES, mode=self._PETSc.ScatterMode.REVERSE)
        self.R = self.allgather_owned(self._rvec.getArray(readonly=True).reshape(-1, 3))
        return self.allreduce(E)

    def energy(self, u: np.ndarray) -> float:
        return self.allreduce(self.local.energy(self._local_u(u)))

    def mass_data(self) -> np.ndarray:
        return self.local.mass_data()

    @property
    def data(self) -> np.ndarray:
        return self.local.data

    @data.setter
    def data(self, value) -> None:  # ``asm.data += s M`` in Newton: in place on the local array
        if value is not self.local.data:
            self.local.data[...] = value

    def bsr(self, data: np.ndarray) -> "DistributedOperator":
        """The summed operator of this rank's blocks ``data``: (nnzb, 3, 3), or (nnzb,) scalar blocks
        (``mass_data``: expanded to full blocks, the layout PETSc's shifted copies read)."""
        if data.ndim == 1:
            data = self.local.bsr(data).blocks()
        return DistributedOperator(self, data)

    def matrix(self) -> "DistributedOperator":
        return DistributedOperator(self, self.local.data)


class DistributedOperator:
    """Sum over ranks of the ranks' element blocks ``data`` (in the assembler's layout):
    ``A @ x`` on a replicated vector (local BSR product + MPI_Allreduce) and the input of
    :meth:`.petsc_solver.PETScSolver.setup`."""

    def __init__(self, asm: DistributedAssembler, data: np.ndarray):
        self.asm, self.data, self.layout = asm, data, asm.layout
        n = asm.n_dof
        self.shape = (n, n)

    def _local(self) -> sp.bsr_matrix:
        a = self.asm
        return sp.bsr_matrix((self.data, a.indices, a.indptr), shape=self.shape, copy=False)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.asm.allreduce(self._local() @ np.asarray(x, dtype=np.float64))

    def diagonal(self) -> np.ndarray:
        """Diagonal of the summed operator (replicated)."""
        return self.asm.allreduce(np.ascontiguousarray(self._local().diagonal()))


# ---------------------------------------------------------------------------- memory
REPLICATED_VECTOR_BYTES = 20 * 8  # per DOF: ~20 Newton / load-stepping vectors of n_dof doubles on every rank
# PETSc part, measured by validation/fe_scaling.py (validation/report-full/fe/scaling.md, Hex8, 1 rank,
# RSS increments): AIJ matrix 915 B/DOF (MatGetInfo; 9 values + 9 column indices per 3x3 block), GAMG
# hierarchy (coarse operators, prolongators, smoother data) 2540 B/DOF = 2.8 x the matrix at 177 k DOF
# (operator complexity 2.6) and 2925 B/DOF = 3.17 x at 499 k DOF (operator complexity 2.86: it grows
# with the mesh), KSP vectors 40 B/DOF
PETSC_BYTES_PER_BLOCK = 9 * (8 + 4)
GAMG_HIERARCHY_FACTOR = 3.2
PETSC_VECTOR_BYTES_PER_DOF = 64
# with several ranks the RSS increment of fill + GAMG set-up is larger than with one (same matrix, with
# mat_product_clear, petsc_solver.GLOBAL_DEFAULTS): the largest measured excess, 3.0 kB/DOF
# (validation/report-full/fe/scaling_mpi_memory.md, scaling.md), is counted, divided over the ranks,
# whenever ranks > 1, so that the pre-run check errs safe
PETSC_MPI_EXTRA_BYTES_PER_DOF = 3000


def petsc_solver_bytes(nodes: int, npe: int) -> int:
    """Bytes of the PETSc matrix + GAMG hierarchy + KSP vectors for a mesh of ``nodes`` unknown
    nodes (blocks per row as :func:`.model.memory_estimate`: 51 for Hex20, 27 for Hex8)."""
    nnzb = nodes * (51 if npe == 20 else 27)
    return int(PETSC_BYTES_PER_BLOCK * nnzb * (1.0 + GAMG_HIERARCHY_FACTOR) + PETSC_VECTOR_BYTES_PER_DOF * 3 * nodes)


def distributed_memory_estimate(serial: dict, n_dof: int, ranks: int, ranks_here: int,
                                solver_bytes: int | None = None) -> dict:
    """Peak bytes of one rank and of the ranks sharing this host, from the serial estimate
    (:func:`.model.memory_estimate`, same parts): tangent, mass, scatter map (the element data
    of the Numba assembler) and the solver (``solver_bytes``, default the serial estimate's:
    :func:`petsc_solver_bytes` for PETSc, + PETSC_MPI_EXTRA_BYTES_PER_DOF per DOF with more than one
    rank) are divided over the ranks; the process base
    (interpreter, libraries, kernels), the mesh and fields, plus the replicated Newton vectors
    (REPLICATED_VECTOR_BYTES per DOF), are held by every rank."""
    solver = serial.get("solver", 0) if solver_bytes is None else solver_bytes
    if solver_bytes is not None and ranks > 1:
        solver += PETSC_MPI_EXTRA_BYTES_PER_DOF * n_dof
    dist = sum(serial.get(k, 0) for k in ("tangent", "mass", "scatter")) + solver
    repl = serial.get("base", 0) + serial.get("mesh_fields", 0) + REPLICATED_VECTOR_BYTES * n_dof
    per_rank = int(dist / ranks + repl)
    return {"distributed": int(dist), "replicated_per_rank": int(repl), "per_rank": per_rank,
            "ranks": ranks, "ranks_here": ranks_here, "total": per_rank * ranks_here}


# ---------------------------------------------------------------------------- model
def _fe_model_class():
    from .model import FEModel, memory_estimate

    class DistributedFEModel(FEModel):
        """:class:`.model.FEModel` on a :class:`DistributedAssembler` and the PETSc solver.

        Every rank runs the same model; rank 0 writes into the output folder, the others
        into a private temporary folder that is removed at the end."""

        def __init__(self, scene, comm=None, solver_options: dict | None = None, progress=None,
                     from_reduced=None):
            from mpi4py import MPI

            self.comm = comm or MPI.COMM_WORLD
            self.root = self.comm.Get_rank() == 0
            if scene.fe.backend != "petsc":
                raise InputError(f"fe.backend = {scene.fe.backend!r} under MPI ({self.comm.Get_size()} ranks): "
                                 "only 'petsc' runs on several processes; set fe.backend = 'petsc' in the scene, "
                                 "or run in one process")
            quiet = (lambda msg: None)
            super().__init__(scene, progress=progress if self.root else quiet, from_reduced=from_reduced)
            self.solver_kind = "petsc"
            self.solver_options = dict(solver_options or {})
            from .model import available_memory

            serial = memory_estimate(self.size["nodes"], self.size["elements"], self.size["npe"], "petsc",
                                     scene.fe.stabilize > 0)
            here = self.comm.Split_type(MPI.COMM_TYPE_SHARED)  # the ranks on this host share its memory
            self.memory = distributed_memory_estimate(serial, 3 * self.size["nodes"], self.comm.Get_size(),
                                                      here.Get_size(),
                                                      petsc_solver_bytes(self.size["nodes"], self.size["npe"]))
            here.Free()
            self.memory["available"] = available_memory()

        def build(self) -> None:
            from .petsc_solver import make_petsc_solver

            self._build_geometry()
            self.asm = DistributedAssembler(self.mesh, self.rule, self.node_map, self.fixed, comm=self.comm)
            self.solver = make_petsc_solver(**({"modified_newton": self.scene.fe.modified_newton,
                                                "pc": self.scene.fe.petsc_pc} | self.solver_options))

        def run(self, out, resume: bool = False) -> dict:
            if self.root:
                summary = super().run(out, resume=resume)
            else:
                with tempfile.TemporaryDirectory(prefix=f"wrinkletk-rank{self.comm.Get_rank()}-") as tmp:
                    self._resume_dir = Path(out)
                    summary = super().run(tmp, resume=resume)
            summary["mpi_ranks"] = self.comm.Get_size()
            return summary

        def _save_checkpoint(self, out, *args, **kw) -> None:
            if self.root:
                super()._save_checkpoint(out, *args, **kw)

        def _load_checkpoint(self, out: Path) -> dict:
            state, err = None, None
            if self.root:
                try:
                    state = super()._load_checkpoint(out)
                except InputError as exc:
                    err = str(exc)
            state, err = self.comm.bcast((state, err), root=0)
            if err is not None:
                raise InputError(err)
            return state

    return DistributedFEModel


def DistributedFEModel(scene, **kw):
    """Factory of the MPI model (the class needs :mod:`.model`, imported lazily)."""
    return _fe_model_class()(scene, **kw)


# ---------------------------------------------------------------------------- launcher
WORLD_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE")  # Open MPI; MPICH / Intel MPI / srun --mpi=pmi2
WORLD_RANK_VARIABLES = ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK")


def _env_int(names, environ) -> int | None:
    env = os.environ if environ is None else environ
    for k in names:
        v = env.get(k, "").strip()
        if v:
            try:
                return int(v)
            except ValueError:
                raise InputError(f"environment variable {k} = {v!r}: must be an integer (set by mpirun)") from None
    return None


def mpi_world_size(environ=None) -> int:
    """Number of MPI ranks this process was started with, from the launcher's environment
    (``OMPI_COMM_WORLD_SIZE``, ``PMI_SIZE``; 1 if neither is set), without importing mpi4py.
    A PMIx launcher that sets neither (``srun --mpi=pmix``: only ``PMIX_RANK``) is asked
    through mpi4py."""
    n = _env_int(WORLD_SIZE_VARIABLES, environ)
    env = os.environ if environ is None else environ
    if n is None and env.get("PMIX_RANK", "").strip():
        try:
            from mpi4py import MPI
        except ImportError as exc:
            raise InputError(f"started by an MPI launcher (PMIX_RANK = {env['PMIX_RANK']!r}) but mpi4py does not "
                             f"import ({exc}); install: docs/petsc.md") from None
        n = MPI.COMM_WORLD.Get_size()
    return 1 if n is None else n


def mpi_world_rank(environ=None) -> int:
    """This process's rank from the launcher's environment (0 if not started by mpirun)."""
    r = _env_int(WORLD_RANK_VARIABLES, environ)
    return 0 if r is None else r
