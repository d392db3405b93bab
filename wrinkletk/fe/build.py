"""Building an FE model: the solver kind of a scene, the mesh with its constraints, the assembler
and the linear solver (docs/architecture.md, "FE model").

- :func:`solver_kind`: ``fe.solver`` ("auto": sparse LU below DIRECT_BELOW DOF, else p-multigrid
  for Hex20 and smoothed-aggregation AMG for Hex8; ``fe.backend = "petsc"``: PETSc CG with the
  preconditioner ``fe.petsc_pc``, GAMG or the p-multigrid as a shell) and the
  checks of the combinations a scene may ask for;
- :func:`build_geometry`: mesh, element rule, periodic node map, constrained DOFs;
- :func:`make_assembler`, :func:`make_model_solver`: the assembler (with the periodic jump of an
  imposed mean y-strain) and the linear solver with its mesh data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .assembly import Assembler
from .bcs import make_jump_assembler, periodic_dofs, periodic_node_map, roller_dofs
from .elements import get as get_element, pmg_names, scene_rule
from .linsolve import solver_for_mesh
from .mesh import scene_mesh

DIRECT_BELOW = 12_000  # fe.solver = "auto": sparse LU below this many DOF (else the element's iterative_solver).
#   One symmetric-mode LU factorisation + solve per Newton iteration costs 0.2-0.3 s at 4.6k DOF, 2.3-4.5 s at
#   10.8k, 15-30 s at 22.9k (validation/report/fe/fe_memory.md, fe_mesh_direct.csv); a line-smoothed p-MG
#   solve ~1 s at 12.6k and ~1.5-3 s at 31k, set-up included (fe_coarse_solvers_a.md): the LU loses above ~10k


def _petsc_solver_kind(fe) -> str:
    """Solver kind for ``fe.backend = "petsc"``: "petsc" (PETSc CG + ``fe.petsc_pc``, :mod:`.petsc_solver`) if
    petsc4py/mpi4py import and ``fe.solver`` is "auto" or "amg"; InputError otherwise."""
    from .petsc_solver import petsc_available

    if fe.solver not in ("auto", "amg"):
        raise InputError(f"fe.solver = {fe.solver!r} with fe.backend = 'petsc': the PETSc backend solves with CG and "
                         "the preconditioner of fe.petsc_pc ('gamg' or 'pmg'); allowed: fe.solver = 'auto' or 'amg' "
                         f"(or fe.backend = 'pyamg' for {fe.solver!r})")
    if fe.inertia:
        raise InputError("fe.inertia = true with fe.backend = 'petsc': the inertia count needs the direct solver "
                         "of fe.backend = 'pyamg'")
    ok, why = petsc_available()
    if not ok:
        raise InputError(f"fe.backend = 'petsc': {why}; allowed: 'pyamg' (the default, no extra install), or "
                         "'petsc' after installing PETSc: apt-get install python3-petsc4py-real python3-mpi4py "
                         "and a venv with --system-site-packages and numpy 1.26 (docs/petsc.md)")
    return "petsc"


def solver_kind(fe, n_dof: int) -> str:
    """The linear solver kind of the scene's [fe] section for a mesh of ``n_dof`` DOF."""
    el = get_element(fe.element)
    kind = fe.solver if fe.solver != "auto" else ("direct" if n_dof < DIRECT_BELOW else el.iterative_solver)
    if kind == "pmg" and not el.supports_pmg:
        raise InputError(f"fe.solver = 'pmg' with fe.element = {fe.element!r}: p-multigrid needs "
                         f"{', '.join(map(repr, pmg_names()))} (allowed for {fe.element}: 'auto', 'direct', 'amg')")
    if fe.backend == "petsc":  # PETSc CG (GAMG or the p-MG shell) replaces the scipy / pyamg solvers (docs/petsc.md)
        kind = _petsc_solver_kind(fe)
    if fe.inertia and kind != "direct":
        raise InputError("fe.inertia = true needs the direct solver (fe.solver = 'direct' or a small scene)")
    return kind


@dataclass
class Geometry:
    """The mesh of a scene with its element rule and constraints."""

    mesh: object
    rule: object
    periodic: bool
    node_map: np.ndarray | None
    fixed: np.ndarray


def build_geometry(scene, wavelength: float) -> Geometry:
    """Mesh (:func:`.mesh.scene_mesh`), element rule, periodic node map and constrained DOFs."""
    mesh = scene_mesh(scene, wavelength)
    rule = scene_rule(scene.fe.element)
    periodic = scene.fe.boundary == "periodic"
    node_map = periodic_node_map(mesh) if periodic else None
    fixed = periodic_dofs(mesh, node_map) if periodic else roller_dofs(mesh)
    return Geometry(mesh, rule, periodic, node_map, fixed)


def make_assembler(geo: Geometry, jump: bool):
    """The assembler of the geometry; with ``jump`` the periodic jump of an imposed mean y-strain."""
    if jump:
        return make_jump_assembler(geo.mesh, geo.rule, geo.node_map)
    return Assembler(geo.mesh, geo.rule, node_map=geo.node_map)


def make_model_solver(kind: str, asm, geo: Geometry, fe):
    """The linear solver of ``kind`` for this mesh: the backend's :meth:`for_mesh` takes what it
    needs (AMG / PETSc: the coordinates of the unknown nodes for the rigid-body modes; pmg: the
    mesh and the node map; :mod:`.solver_protocol`) and its ``scene_options`` of the scene's [fe]
    section ``fe`` (e.g. ``fe.modified_newton``, pmg's ``fe.smoother``)."""
    X = asm.X[np.unique(geo.node_map, return_index=True)[1]] if geo.periodic else asm.X
    return solver_for_mesh(kind, geo.mesh, geo.node_map, X, fe=fe)
