"""The FE model of a scene: Scene -> mesh, load path, stabilised incremental solution -> snapshots.

Load path (:mod:`wrinkletk.loadpath`, ``loading.protocol``): the pseudo time t of
:func:`.loading.march` is mapped to (eps_p, stretch_y) by the scene's load path, whose analysis
steps give the snapshot targets.  The y-stretch s moves the y walls, u_y(Ly) = s Ly; on a
periodic box (``fe.boundary = "periodic"``) it is the imposed mean strain <du_y/dY> = s,
applied through the periodic jump u(X, Ly, Z) = u(X, 0, Z) + s Ly e_y
(:func:`.bcs.make_jump_assembler`), not through walls.  Side walls and bottom on rollers (or
periodic sides).

Warm start (``from_reduced``, :mod:`.warmstart`): the run starts at the
eps_p of the reduced snapshot at or below the first of ``loading.eps_p`` with the reduced
surface field mapped onto the mesh (decaying into the substrate with the exact half-space
profile of each Fourier mode) on top of the homogeneous state of that load; the march then
continues from there (a static solve at the start load if it is a snapshot target).

Every increment starts from the exact homogeneous state of the new load
(:func:`.states.homogeneous_displacement_stretched`: film F = diag(1, 1+s, l_f), substrate
diag(1, 1+s, l_s), P_33 = 0 in each layer), which also gives the prescribed wall
displacements.  Viscous stabilisation (``fe.stabilize`` = dissipated-energy fraction,
:mod:`.stabilize`), calibrated at the first increment of each step; snapshots are
relaxed to static equilibrium (:func:`.loading.march`).  A checkpoint is written after
every converged increment and every snapshot, so ``resume=True`` continues a killed run
from its last increment with the same state (u, t, c, dissipated energy, next increment).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import numpy as np

from .. import material, theory
from ..errors import InputError
from ..loadpath import load_path
from ..results import Layout, Result, Snapshot, plot_pattern, write_snapshot
from ..threads import blas_threads, cap_malloc_arenas
from . import output as fo
from .bcs import expand_field, reduce_field
from .build import DIRECT_BELOW, build_geometry, make_assembler, make_model_solver, solver_kind  # noqa: F401
from .checkpoint import (CHECKPOINT, RelaxCheckpoints, load_checkpoint,  # noqa: F401  (CHECKPOINT: the file name)
                         save_checkpoint)
from .driver import ProtocolDriver
from .elements import get as get_element
from .loading import LoadPoint, march, run_statistics
from .memory import PMG_COARSE_DIRECT_BELOW, available_memory, lu_fill, memory_estimate  # noqa: F401
from .mesh import scene_mesh_size
from .states import homogeneous_displacement_stretched, layer_thickness_stretch

FE_LAYOUT = Layout(stem=lambda i, snap: f"snapshot_{i:03d}", plot=plot_pattern, relative=True)  # names relative to out


# Absolute Newton / relaxation tolerance on ||R_f||_inf, per unit mu_f/mu_s (units mu_s h^2): the
# residual is a sum of O(mu_f) and O(K_f) element forces, so its round-off floor grows with the ratio
# (measured: 7e-10 at mu 1000 on the stress strip; at mu 1e4 the earlier 1e-13 x mu_ratio was below
# the floor of the exact homogeneous predictor and every first increment was cut to d_min).
NEWTON_ATOL_PER_MU = 1e-11

# Below this fraction of the exact onset strain the increments are not capped by fe.max_increment
# (:func:`.loading.march` ``free_below``): the homogeneous branch is unique and stable there (the
# imperfection's response is amplified at most 1 / (1 - 0.8) = 5 times), so the equilibrium does
# not depend on the increments; the cap is kept where the path-following matters, near and past the
# onset (docs/physics.md, 'Loading protocols').
SUBCRITICAL_FRACTION = 0.8


class FEModel:
    """``FEModel(scene).run(out_dir)`` -> summary dict (summary.json); files in out_dir.

    The model of a scene: mesh and solver (:mod:`.build`), the load at a pseudo time
    (:meth:`load`, from the load path), the warm start, the snapshots (:meth:`snapshot`); the run
    itself is :class:`.driver.ProtocolDriver`, checkpoints :mod:`.checkpoint`, the memory model
    :mod:`.memory`.  ``progress(line)`` receives the run's progress lines; ``on_settle_step(row)``
    (optional) every pseudo-time step of a snapshot settle or of the warm-start relaxation with its
    :func:`.relax.relax` row (diagnostics; ``fe.settle_steps`` caps a settle's steps); ``relaxer`` (optional) replaces
    :func:`.relax.relax` in the settle (same signature and result: experiments with relaxation
    rules)."""

    layout = FE_LAYOUT

    def __init__(self, scene, progress: Callable[[str], None] | None = None, from_reduced: str | Path | None = None,
                 on_settle_step: Callable[[dict], None] | None = None, relaxer: Callable | None = None):
        self.scene = scene
        self.progress = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.on_settle_step = on_settle_step  # every Psi-tc step of a settle (.loading.march) or warm start
        self.relaxer = relaxer  # the settle's relaxation (None: .relax.relax)
        fe, ld, mat = scene.fe, scene.loading, scene.material
        self.path = load_path(ld)  # pseudo time -> (eps_p, stretch_y): wrinkletk.loadpath
        # a stretching path on a periodic box: the y-stretch is the imposed mean strain (periodic jump)
        self.jump = self.path.stretches and fe.boundary == "periodic"
        self.onset = theory.onset_for_scene(scene)
        self.size = scene_mesh_size(scene, self.onset.wavelength)
        n_dof = 3 * self.size["nodes"]
        self.solver_kind = solver_kind(fe, n_dof)  # .build: fe.solver, fe.backend, fe.element, fe.inertia
        sz = self.size
        periodic = fe.boundary == "periodic"
        self.memory = memory_estimate(sz["unknown_nodes"], sz["elements"], sz["npe"], self.solver_kind, fe.stabilize > 0,
                                      jump=self.jump, periodic=periodic, shape=(sz["nx"], sz["ny"], sz["nz"]),
                                      corner_nodes=get_element(fe.element).coarse_node_count(sz["nx"], sz["ny"], sz["nz"],
                                                                                             periodic=periodic),
                                      mesh_nodes=sz["nodes"])
        self.memory["available"] = available_memory()
        self.warm = None
        if from_reduced is not None:
            from .warmstart import load_reduced

            self.warm = load_reduced(from_reduced, scene, float(ld.eps_p[0]))
            s_fe = self.path.at(self.warm.eps_p).stretch_y
            if abs(self.warm.stretch_y - s_fe) > 1e-9 * max(1.0, abs(s_fe)):
                raise InputError(f"--from-reduced: the reduced snapshot at eps_p {self.warm.eps_p:g} has stretch_y "
                                 f"{self.warm.stretch_y:g} but the FE load path has stretch_y {s_fe:g} there "
                                 "(sequential FE runs ramp the stretch with eps_p); allowed: a snapshot with the "
                                 "same stretch_y (e.g. protocol 'monotonic')")

    # ------------------------------------------------------------------ checks and set-up
    def check_memory(self) -> None:
        if getattr(self, "_memory_checked", False):
            return
        self._memory_checked = True
        need, have = self.memory["total"], self.memory["available"]
        self.progress(f"fe: {self.size['elements']} {self.scene.fe.element} elements, {3 * self.size['nodes']:,} mesh-node DOF, "
                      f"solver {self.solver_kind}; memory estimate {need / 2**30:.2f} GiB "
                      f"(available {have / 2**30:.1f} GiB)")
        if need > 0.8 * have:
            raise InputError(f"scene needs about {need / 2**30:.1f} GiB (mesh {self.size['nx']} x {self.size['ny']} x "
                             f"{self.size['nz']} {self.scene.fe.element}, {3 * self.size['nodes']} DOF), more than 80 % "
                             f"of the available {have / 2**30:.1f} GiB: reduce geometry.Lx/Ly/depth or "
                             f"fe.elements_per_wavelength")

    def _build_geometry(self) -> None:
        """Mesh, element rule, periodic node map and constrained DOFs of the scene (no assembler)."""
        geo = build_geometry(self.scene, self.onset.wavelength)
        self._geometry = geo
        self.mesh, self.rule, self.periodic, self.node_map = geo.mesh, geo.rule, geo.periodic, geo.node_map
        self.fixed = geo.fixed

    def build(self) -> None:
        """Geometry, assembler and linear solver (:mod:`.build`)."""
        self._build_geometry()
        self.asm = make_assembler(self._geometry, self.jump)
        self.solver = make_model_solver(self.solver_kind, self.asm, self._geometry, self.scene.fe)

    # ------------------------------------------------------------------ load path
    def _stretch(self, t: float) -> tuple[float, float]:
        """(eps_p, stretch_y) at pseudo time t (:meth:`wrinkletk.loadpath.LoadPath.at`)."""
        ls = self.path.at(t)
        return ls.eps_p, ls.stretch_y

    def layer(self, eps: float, s: float = 0.0) -> dict:
        m = self.scene.material
        d = dict(mu_f=m.mu_ratio, K_over_mu=m.K_over_mu, eps_p=eps, energy_per=m.energy_per)
        if self.jump:
            d["stretch_y"] = s
        return d

    def full_field(self, u: np.ndarray) -> np.ndarray:
        """(nnode, 3) mesh-node displacement of the unknown field u (periodic images, jump)."""
        return self.asm.mesh_field(u) if self.jump else expand_field(self.node_map, u)

    def homogeneous(self, t: float) -> np.ndarray:
        eps, s = self._stretch(t)
        m = self.scene.material
        mu_f, K_f, g = material.layer_constants(m.mu_ratio, m.K_over_mu * m.mu_ratio, eps, m.energy_per)
        l_f = layer_thickness_stretch(mu_f, K_f, g, 1.0 + s)
        l_s = layer_thickness_stretch(1.0, m.K_over_mu, 1.0, 1.0 + s)
        return homogeneous_displacement_stretched(self.mesh, l_f, l_s, s)

    def load(self, t: float) -> LoadPoint:
        eps, s = self._stretch(t)
        uh = reduce_field(self.node_map, self.homogeneous(t))
        return LoadPoint(self.layer(eps, s), uh, uh)

    def warm_field(self) -> np.ndarray:
        """Unknown-node start field of a warm start: homogeneous state at the reduced snapshot's eps_p
        + the mapped reduced surface field (:func:`.warmstart.mapped_displacement`), constrained DOFs
        at their prescribed values."""
        from .warmstart import apply_constraints, mapped_displacement

        t = self.warm.eps_p
        uh = self.homogeneous(t)
        m = self.scene.material
        membrane = {"mu_ratio": m.mu_ratio, "K_over_mu": m.K_over_mu, "eps_p": t, "energy_per": m.energy_per}
        uw = mapped_displacement(self.mesh, self.warm.w, m.K_over_mu, self.periodic, membrane=membrane,
                                 mirrored=self.warm.mirrored)
        return apply_constraints(reduce_field(self.node_map, uh + uw), self.fixed, reduce_field(self.node_map, uh))

    def steps(self) -> list:
        """Analysis steps of the load path (:meth:`wrinkletk.loadpath.LoadPath.steps`), the largest
        increment of the expansion ``fe.max_increment`` x eps_c."""
        return self.path.steps(self.scene.fe.max_increment * self.onset.eps_c)

    def relax_warm_start(self, u: np.ndarray, t: float, history: list, max_steps: int | None = None,
                         on_relax: Callable[[np.ndarray, float, dict], None] | None = None,
                         resume: dict | None = None, relax_every: int = 5) -> tuple[np.ndarray, bool]:
        """Bring the mapped field to a stable equilibrium at the fixed load t.

        Pseudo-transient continuation (:func:`.relax.relax`, the relaxation of the snapshots: one
        linear solve per pseudo-time step of M* du/dtau = -R(u), shift s from 1e-2 x the median of
        diag(K)/diag(M*) at the mapped state, trust-region update of the shift, energy line
        search), at most ``max_steps`` steps (None: ``fe.settle_steps``, the budget of a snapshot
        settle; a resumed relaxation counts the steps before); a static Newton solve from the mapped
        field is not tried first (the mapped state is often outside Newton's basin: its tangent can
        be indefinite).  Returns (u, static): as a snapshot settle, a relaxation that has not reached
        a static equilibrium within the budget returns its last state with static False (the
        snapshot is flagged so and the run goes on from it), not an error.  History rows: kind
        "warm" (step 0).

        ``on_relax(u, t, row)`` every ``relax_every`` accepted steps or 5 min
        (:class:`.checkpoint.RelaxCheckpoints`): the partly relaxed state
        (``row["resume"]``: the relax state, ``row["warm_steps"]`` / ``row["warm_krylov"]``: the
        work of this call so far, rejected steps included), for a checkpoint of a long relaxation;
        ``resume``: such a relax state, with ``u`` the state it came with: the relaxation goes on
        from it on the uninterrupted path (:func:`.relax.relax` ``resume``).
        """
        from .relax import relax

        sc = self.scene
        lp = self.load(t)
        opts = {"rtol": sc.fe.rtol, "atol": NEWTON_ATOL_PER_MU * sc.material.mu_ratio}
        self.asm.set_layers(**lp.layer)
        budget = sc.fe.settle_steps if max_steps is None else max_steps
        work = {"steps": 0, "krylov": 0}  # this call's steps (rejected included) and Krylov iterations
        due = RelaxCheckpoints(relax_every)

        def report(row):
            work["steps"] += 1
            work["krylov"] += int(row.get("krylov_iterations", 0) or 0)
            if self.on_settle_step is not None:
                self.on_settle_step(row)
            if work["steps"] % 10 == 0 or not row.get("ok"):
                self.progress(f"fe: warm-start relaxation s = {row['shift']:.3g}: residual {row['residual']:.3g}"
                              f"{'' if row.get('ok') else ' (step rejected)'}")

        def on_state(uu, row):
            if due.due() and on_relax is not None:
                on_relax(uu, t, dict(row, warm_steps=work["steps"], warm_krylov=work["krylov"]))

        rr = relax(self.asm, u, self.fixed, self.solver, self.asm.mass_data(), target=lp.target,
                   max_steps=budget, on_step=report, on_state=on_state, resume=resume, **opts)
        history.append({"kind": "warm", "t_from": t, "t_to": t, "ok": rr.converged, "shift": rr.history[0]["shift"]
                        if rr.history else 0.0, "step": 0, "iterations": rr.steps,
                        "krylov_iterations": rr.krylov_iterations, "residual": rr.residual, "static": rr.converged,
                        "rejected_steps": sum(1 for h in rr.history if not h.get("ok"))})
        if not rr.converged:
            self.progress(f"fe: warm-start relaxation: no static equilibrium at eps_p {t:.6g} within the "
                          f"{budget} steps of its budget (residual "
                          f"{rr.residual:.3g}); the snapshot is flagged static = false and the run goes on from it")
        return rr.u, bool(rr.converged)

    # ------------------------------------------------------------------ snapshots
    def snapshot(self, out: Path, t: float, u: np.ndarray, index: int, static: bool = True) -> Snapshot:
        """The state u at pseudo time t as snapshot ``index``: top-surface fields
        (:func:`.output.surface_fields`), written by the shared writer
        (:func:`wrinkletk.results.write_snapshot`, :attr:`layout`) and, if asked, as VTU."""
        sc = self.scene
        eps, s = self._stretch(t)
        self.asm.set_layers(**self.layer(eps, s))
        uf = self.full_field(u)
        energy = float(self.asm.energy(u))
        moduli = (self.asm.mu, self.asm.K, self.asm.g) if sc.output.von_mises else None
        x, y, w, vm = fo.surface_fields(self.mesh, uf, self.homogeneous(t), moduli, periodic=self.periodic)
        snap = Snapshot(eps_p=eps, stretch_y=s, x=x, y=y, w=w, energy=energy, periodic=self.periodic, von_mises=vm,
                        info={"static": bool(static)}, t=t)
        meta = {"model": "fe", "scene": sc.to_dict(),
                "resolution": {"element": sc.fe.element, "shape": list(self.mesh.shape)}}
        write_snapshot(out, index, snap, "fe", meta, self.layout, fields=sc.output.fields, plots=sc.output.plots)
        if sc.output.vtu:
            p = out / f"{self.layout.stem(index, snap)}.vtu"
            fo.write_vtu(p, self.mesh, uf)
            snap.files.append(p.name)
        return snap

    def run_info(self, history: list) -> dict:
        """The run statistics of summary.json (after model, scene, runtime_s, snapshots, files)."""
        return {"onset": {"eps_c": self.onset.eps_c, "wavelength": self.onset.wavelength},
                "mesh": {**self.size, "dof": self.asm.n_dof, "solver": self.solver_kind},
                "memory_estimate_bytes": self.memory["total"],
                **run_statistics(history),
                "solver_setups": int(getattr(self.solver, "info", {}).get("setups", 0))}

    # ------------------------------------------------------------------ run
    def march_to(self, targets, **options):
        """:func:`.loading.march` of this model's assembler, constraints, solver and load path to the
        pseudo-time ``targets`` with the scene's Newton tolerances (``options``: the rest)."""
        sc = self.scene
        return march(self.asm, self.fixed, self.solver, self.load, targets,
                     newton_options={"rtol": sc.fe.rtol, "atol": NEWTON_ATOL_PER_MU * sc.material.mu_ratio,
                                     "max_iter": 15},
                     settle_steps=sc.fe.settle_steps, on_settle_step=self.on_settle_step,
                     relaxer=self.relaxer, free_below=self.subcritical_t(), well_posed=sc.fe.well_posed, **options)

    def subcritical_t(self) -> float:
        """The pseudo time below which the load is sub-critical: SUBCRITICAL_FRACTION x eps_c of
        eps_p while the path's pseudo time is eps_p there (both registered protocols), else 0."""
        t = SUBCRITICAL_FRACTION * self.onset.eps_c
        return t if self.path.at(t).eps_p == t else 0.0

    def solve(self, out: str | Path, resume: bool = False) -> Result:
        """Solve the scene, write the outputs into ``out`` (:class:`.driver.ProtocolDriver`); the Result.
        BLAS runs on :data:`wrinkletk.threads.BLAS_THREADS` threads meanwhile, and malloc on
        :data:`wrinkletk.threads.MALLOC_ARENAS` arenas from here on (:mod:`wrinkletk.threads`)."""
        cap_malloc_arenas()
        with blas_threads():
            return ProtocolDriver(self, out).run(resume)

    def run(self, out: str | Path, resume: bool = False) -> dict:
        """:meth:`solve`; returns the summary dict (summary.json)."""
        return self.solve(out, resume=resume).summary()

    # ------------------------------------------------------------------ checkpoints
    def _save_checkpoint(self, out, step, t, u, stab, d_next, history, snaps, runtime, **warm) -> None:
        """:func:`.checkpoint.save_checkpoint` (``warm``: its warm_start / warm_relax)."""
        save_checkpoint(Path(out), self.scene.to_dict(), step, t, u, stab, d_next, history, snaps, runtime, **warm)

    def _load_checkpoint(self, out: Path) -> dict:
        return load_checkpoint(Path(out), self.scene, self.asm.n_nodes)
