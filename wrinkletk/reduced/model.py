"""The reduced model as a whole: Scene -> snapshots (:class:`wrinkletk.results.Result`).

Resolution follows the physics: the grid spacing is set from the theory wavelength and
``reduced.points_per_wavelength`` (FFT-friendly sizes at or above it; a warning below 8 points per
wavelength).

Default resolution: 16 points per theory wavelength (``reduced.points_per_wavelength``, issue 3:
">= 16"), reached with a coarse-to-fine start (``reduced.coarse_ppw`` = 8, :meth:`ReducedModel._relax`):
every load stage is relaxed on the 8-point grid, prolonged spectrally (zero padding) and finished on
the 16-point grid.  Why this is sound (validation/reduced_bench.py, validation/report-full/reduced/
bench/reduced_bench.md; same noise field at every resolution): with the 2/3 rule, 8 points per
wavelength keep modes up to 2.7 k_c; on a 16 x 16 wavelength box at mu_ratio 10, 1.05 eps_c, the
relaxed energy at rtol 1e-5 differs from the 24-point run by 2.8e-4 at 6 points, 2.7e-6 at 8,
4e-9 at 10 and 7e-11 at 12, while the tolerance itself leaves 2.8e-2 (rtol 1e-4 vs 1e-5); so the
hundreds of steps of growth, coarsening and defect motion run on the cheap grid, and the modes only
the fine grid carries (harmonics above 2.7 k_c, stiff) settle in a few steps.  On the Fig. 3c scene
(800 x 800 h, mu_ratio 10, eps_p 0.08) the 16-point run is 775 steps on 576^2 plus 6 on 1152^2, with
the pattern of the direct 8/10/12/16-point runs (hexagons, 391 defects, psi6 0.2125, wavelength
11.11 h; table C compares with the direct 16-point run); a 6-point coarse grid relaxed to a
different metastable state (376 defects), so the coarse level is 8.  Direct 16-point runs cost 4x an
8-point step (1152^2: 12 FFTs 363 ms + 190 ms loops per step niced at load 9) for 775 steps.
Earlier (direct) figures: 8, 10, 12 points 43, 57, 96 s at load 5.6-6.1; 8 points 30.9 s (38
ms/step, FFT share 69 %), 10 points 50.4 s at load 5.0-5.6.  Far above onset (1.5 eps_c) with
rtol 1e-5 the direct 8-point run relaxed to another metastable state than 10 and 24 points; there
set ``reduced.coarse_ppw = 10`` (or 0: no coarse start) if the stage is long.

Imperfection: seeded Gaussian noise of RMS ``imperfection.amplitude``, band-limited
to |k| < about 2 k_c and the same physical field at every resolution (:meth:`initial_state`), or a
field given by the caller (``ReducedModel(scene, imperfection=w0)``, an (ny, nx) real array on the
model grid, :func:`grid_shape`; its mean and the modes removed by the grid's mask (Nyquist, 2/3
rule) are dropped, the amplitude is used as given).  ``imperfection.kind``:

* ``initial``: the field is the initial deflection only (the energy has no memory of it);
* ``permanent``: the field is the stress-free initial shape w0 of the film (:mod:`.energy`,
  "Permanent imperfection"), as the FE mesh's geometric imperfection; the run starts from w = w0
  (zero energy) and the snapshots report the total deflection w.  Below onset w settles at the
  amplified imperfection w^(k) = w0^(k) / (1 - N0/N_n(k)) instead of decaying; nothing is re-added.

Loading (quasi-static: the gradient flow is relaxed to a steady state at every load): the stages
of the scene's load path (:meth:`wrinkletk.loadpath.LoadPath.stages`; docs/physics.md, "Loading
protocols"), a snapshot after each.  ``monotonic``: every eps_p of ``loading.eps_p`` under full
confinement (mean in-plane strain 0); ``sequential``: the mean strain E_yy = stretch_y held
through ``loading.eps_p``, then released to 0 in ``reduced.release_steps`` steps at the final
eps_p.  The noise is the initial condition at the first load; below onset it decays (the flow
is stopped as 'flat').  With ``kind = "initial"`` the same imperfection is added again when a
load starts from a flat state and when the release starts (in the FE model it is permanent;
here the part transverse to the stripes has decayed in stage 1, and perfect stripes can sit at a
saddle); ``kind = "permanent"`` models that directly.  The substrate is taken as linear about
its stress-free state in both stages (its pre-stretch is neglected).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Protocol, runtime_checkable

import numpy as np

from ..loadpath import load_path
from ..results import Result, Snapshot
from . import cubic
from . import onset as onset_link
from .energy import Material, ReducedEnergy
from .grid import Grid, resample, size_for
from .stepping import StepInfo, finish_scheme, relax

NOISE_PPW = 6.0  # resolution of the reference noise grid (points per theory wavelength)


def material_of(scene) -> Material:
    m = scene.material
    return Material(float(m.mu_ratio), float(m.K_over_mu), float(scene.geometry.depth), m.energy_per)


def grid_for(scene, wavelength: float, ppw: float | None = None) -> Grid:
    r = scene.reduced
    coarse = ppw is not None
    ppw = float(r.points_per_wavelength) if ppw is None else float(ppw)
    if ppw < 8.0 and not coarse:
        warnings.warn(f"reduced.points_per_wavelength = {ppw:g} < 8: the wavelength is under-resolved",
                      stacklevel=2)
    Lx, Ly = float(scene.geometry.Lx), float(scene.geometry.Ly)
    nx, ny = size_for(Lx, wavelength, ppw), size_for(Ly, wavelength, ppw)
    threads = int(r.threads) or None
    if threads is None:
        # 1 FFTW thread unless reduced.threads asks for more: on shared cores FFTW threads mostly wait
        # (the measured FFT times: docs/architecture.md, "Performance habits")
        threads = 1
    return Grid(Lx, Ly, nx, ny, threads=threads)


def grid_shape(scene) -> tuple[int, int]:
    """(ny, nx) of the model grid of a scene (the shape of ``ReducedModel(imperfection=...)``)."""
    mat = material_of(scene)
    _, k_c, _ = onset_link.onset(mat.mu_ratio, mat.K_over_mu, mat.depth, mat.energy_per)
    r = scene.reduced
    lam = 2 * math.pi / k_c
    ppw = float(r.points_per_wavelength)
    return (size_for(float(scene.geometry.Ly), lam, ppw), size_for(float(scene.geometry.Lx), lam, ppw))


def C3_of(scene, mat: Material) -> float:
    r = scene.reduced
    if r.cubic == "off":
        return 0.0
    if r.cubic == "value":
        return float(r.C3)
    return cubic.auto_C3(mat)


@runtime_checkable
class Progress(Protocol):
    """What the reduced model reports while it runs (``ReducedModel(progress=...)``, :func:`run_scene`).

    ``__call__(label, info, E, res)``: after every relaxation step; ``label`` names the load stage
    ("eps_p=0.05", "coarse eps_p=0.05", "release stretch_y=0.02"), ``info`` is the
    :class:`~.stepping.StepInfo` so far (``info.steps``), ``E`` the energy and ``res`` the residual
    of the step.  ``note(text)``: one line about the run (grid, onset, resolution) before it starts.
    Both must be cheap (called every step) and must not raise."""

    def __call__(self, label: str, info: StepInfo, E: float, res: float) -> None: ...

    def note(self, text: str) -> None: ...


class ReducedModel:
    """Spectral FvK screening model for one scene."""

    def __init__(self, scene, progress=None, imperfection=None):
        """``imperfection``: None (seeded noise from the scene's [imperfection]) or an (ny, nx) real
        array on the model grid (:func:`grid_shape`) that replaces the noise; used as the initial
        condition or the permanent shape according to ``imperfection.kind``."""
        self.scene = scene
        self.mat = material_of(scene)
        self.eps_c, self.k_c, self.onset_source = onset_link.onset(
            self.mat.mu_ratio, self.mat.K_over_mu, self.mat.depth, self.mat.energy_per)
        self.wavelength = 2 * math.pi / self.k_c
        self.grid = grid_for(scene, self.wavelength)
        self.C3 = C3_of(scene, self.mat)
        self.energy = ReducedEnergy(self.grid, self.mat, C3=self.C3, k_c=self.k_c,
                                    exact_onset=bool(scene.reduced.exact_onset))
        self.progress = progress  # a Progress (or any callable(label, info, E, res)) or None
        self.permanent = scene.imperfection.kind == "permanent"
        self._given = None if imperfection is None else self._check_field(imperfection)
        self.w0h = self.initial_state()
        if self.permanent:
            self.energy.set_imperfection(self.w0h)
        self.coarse = None  # (Grid, ReducedEnergy) of the coarse-to-fine start
        cp = float(scene.reduced.coarse_ppw)
        if cp > 0:
            gc = grid_for(scene, self.wavelength, ppw=cp)
            if gc.nx < self.grid.nx or gc.ny < self.grid.ny:
                ec = ReducedEnergy(gc, self.mat, C3=self.C3, k_c=self.k_c,
                                   exact_onset=bool(scene.reduced.exact_onset))
                if self.permanent:
                    ec.set_imperfection(resample(self.w0h, self.grid, gc))
                self.coarse = (gc, ec)

    def _check_field(self, w0) -> np.ndarray:
        from ..errors import InputError

        g = self.grid
        a = np.asarray(w0)
        if a.shape != (g.ny, g.nx) or not np.isrealobj(a) or a.dtype.kind not in "fiu":
            raise InputError(f"imperfection = array of shape {a.shape}, dtype {a.dtype}: expected a real "
                             f"(ny, nx) = ({g.ny}, {g.nx}) array on the model grid (grid_shape(scene))")
        if not np.all(np.isfinite(a)):
            raise InputError("imperfection = array with non-finite values: expected finite heights (units of h)")
        g_h = np.where(g.mask, g.forward(a.astype(float)), 0.0)
        return np.where(g.mask, g.project(g_h), 0.0)

    def initial_state(self) -> np.ndarray:
        """The imperfection field w^: the caller's array if one was given, else seeded noise.

        Seeded Gaussian noise is the same physical field at every resolution.

        White noise is drawn on a reference grid of NOISE_PPW points per theory wavelength (seeded)
        and carried to the model grid by its Fourier coefficients (spectral interpolation, modes
        |k| below the reference grid's dealiasing limit, about 2 k_c), then scaled to the RMS
        ``imperfection.amplitude``.  So runs at different ``points_per_wavelength`` start from the
        same field and differ only by resolution.
        """
        if getattr(self, "_given", None) is not None:
            return self._given.copy()
        g = self.grid
        imp = self.scene.imperfection
        rng = np.random.default_rng(int(imp.seed))
        nxr = min(size_for(g.Lx, self.wavelength, NOISE_PPW), g.nx)
        nyr = min(size_for(g.Ly, self.wavelength, NOISE_PPW), g.ny)
        ref = np.fft.rfft2(rng.standard_normal((nyr, nxr)))
        wh = np.zeros(g.K.shape, complex)
        kx = np.arange(nxr // 2 + 1)
        ky = np.fft.fftfreq(nyr, d=1.0 / nyr).astype(int)
        keep_x = kx < nxr / 3.0
        keep_y = np.abs(ky) < nyr / 3.0
        rows = np.where(keep_y)[0]
        wh[np.ix_(ky[rows] % g.ny, kx[keep_x])] = ref[np.ix_(rows, np.where(keep_x)[0])]
        wh = np.where(g.mask, wh, 0.0)
        wh = np.where(g.mask, g.project(wh), 0.0)
        r = math.sqrt(max(g.mean_product(wh, wh), 1e-300))
        return wh * (float(imp.amplitude) / r)

    def _relax(self, wh, label):
        """Relax w^ at the current load; with the coarse-to-fine start first on the coarse grid.

        Coarse-to-fine: restrict w^ (truncate to the coarse grid's modes), relax there to the same
        tolerance, prolong (zero-pad: exact trigonometric interpolation) and finish on the model
        grid.  The modes only the fine grid carries (|k| above about 2.7 k_c at 8 points per
        wavelength) are stiff and settle in a few steps; the slow dynamics of the pattern (growth,
        coarsening, defect motion) runs on the cheap grid.  The steady state is one of the fine
        grid's energy (its residual and energy change pass rtol there); that it is the same state
        as the direct run is shown in validation/reduced_bench.py (part C)."""
        r = self.scene.reduced
        kw = dict(rtol=float(r.rtol), max_steps=int(r.max_steps), stab=float(r.stabilizer),
                  accelerate=bool(r.accelerate), scheme=str(r.scheme))

        def cb_for(lab):
            if self.progress is None:
                return None
            return lambda info, E, res: self.progress(lab, info, E, res)

        coarse = None
        if self.coarse is not None:
            gc, ec = self.coarse
            ec.set_load(self.energy.eps_p, self.energy.Exx, self.energy.Eyy)
            t0 = time.perf_counter()
            whc, ic = relax(ec, resample(wh, self.grid, gc), callback=cb_for("coarse " + label), **kw)
            coarse = {"steps": ic.steps, "wall_s": time.perf_counter() - t0, "stop": ic.reason,
                      "grid": [gc.nx, gc.ny]}
            wh = resample(whc, gc, self.grid)
        if coarse is not None:
            kw["scheme"] = finish_scheme(kw["scheme"])
        wh, info = relax(self.energy, wh, callback=cb_for(label), **kw)
        info.coarse = coarse
        return wh, info

    def _snapshot(self, wh, eps, sy, info, t0) -> Snapshot:
        g = self.grid
        w = g.inverse(wh)
        s = Snapshot(eps_p=float(eps), stretch_y=float(sy), x=g.x.copy(), y=g.y.copy(), w=w,
                     energy=float(info.energy), periodic=True,
                     info={"w_min": float(w.min() - w.mean()), "w_max": float(w.max() - w.mean()),
                           "steps": info.steps, "rejected_steps": info.rejected, "stop": info.reason,
                           "residual": info.residual, "time": info.time,
                           "coarse": getattr(info, "coarse", None),
                           "wall_s": time.perf_counter() - t0})
        return s

    def _stage(self, wh, stage, reseed: bool):
        """Relax the loads of one stage of the load path in turn; (w^, StepInfo of the last load with
        the steps and coarse-grid totals of the stage)."""
        if reseed and not self.permanent:
            wh = wh + self.w0h  # the imperfection is still there (see module docstring)
        steps = csteps = 0
        cwall = 0.0
        for ls, label in zip(stage.loads, stage.labels):
            self.energy.set_load(ls.eps_p, 0.0, ls.stretch_y)
            wh, info = self._relax(wh, label)
            steps += info.steps
            if info.coarse is not None:
                csteps += info.coarse["steps"]
                cwall += info.coarse["wall_s"]
        info.steps = steps
        if info.coarse is not None:  # totals over the loads of the stage
            info.coarse = {**info.coarse, "steps": csteps, "wall_s": cwall}
        return wh, info

    def run(self) -> Result:
        """Relax the stages of the scene's load path (:meth:`wrinkletk.loadpath.LoadPath.stages`), one
        snapshot after each; an ``initial`` imperfection is re-added when a stage asks for it
        (``reseed``) or starts from a flat state."""
        t_start = time.perf_counter()
        wh = self.w0h.copy()
        snaps = []
        for stage in load_path(self.scene.loading).stages(int(self.scene.reduced.release_steps)):
            t0 = time.perf_counter()
            flat = bool(snaps) and snaps[-1].info["stop"] == "flat"
            wh, info = self._stage(wh, stage, reseed=stage.reseed or flat)
            last = stage.loads[-1]
            snaps.append(self._snapshot(wh, last.eps_p, last.stretch_y, info, t0))
        res = Result(model="reduced", scene=self.scene.to_dict(), snapshots=snaps,
                     runtime_s=time.perf_counter() - t_start)
        res.info = self.meta()
        return res

    def meta(self) -> dict:
        g = self.grid
        return {"onset": {"eps_c": self.eps_c, "k_c": self.k_c, "wavelength": self.wavelength,
                          "source": self.onset_source},
                "resolution": {"nx": g.nx, "ny": g.ny, "dx": g.dx, "dy": g.dy,
                               "points_per_wavelength": self.wavelength / max(g.dx, g.dy),
                               "coarse": [self.coarse[0].nx, self.coarse[0].ny] if self.coarse else None},
                "C3": self.C3, "exact_onset": bool(self.energy.target.exact),
                "imperfection": {"kind": self.scene.imperfection.kind,
                                 "given": self._given is not None,
                                 "rms": math.sqrt(max(self.grid.mean_product(self.w0h, self.w0h), 0.0))}}


def run_scene(scene, out=None, progress=None):
    """Run the reduced model on a scene, write what its [output] asks for in ``out`` (None: nothing
    written; :func:`wrinkletk.results.write_result`); returns (Result, summary dict).  ``runtime_s``
    counts all of it (onset, grid and operator set-up, relaxation, analysis, files); ``relax_s`` the
    relaxation of the load path alone.
    ``progress``: a :class:`Progress` or None."""
    from ..errors import InputError
    from ..results import write_result

    t_start = time.perf_counter()
    if scene.output.von_mises:
        raise InputError("output.von_mises = true: the reduced model has no 3D stress field (use it with fe); "
                         "set output.von_mises = false")
    if scene.output.vtu:
        raise InputError("output.vtu = true: VTU output is FE only; set output.vtu = false")
    model = ReducedModel(scene, progress=progress)
    if progress is not None:
        g, info = model.grid, model.meta()
        progress.note(f"reduced model: {g.nx} x {g.ny} grid ({info['resolution']['points_per_wavelength']:.1f} "
                      f"points per wavelength {model.wavelength:.3g} h), eps_c = {model.eps_c:.5g} "
                      f"({model.onset_source}), C3 = {model.C3:.3g}"
                      + (f", coarse start on {model.coarse[0].nx} x {model.coarse[0].ny}" if model.coarse else "")
                      + (", permanent imperfection" if model.permanent else ""))
    result = model.run()
    result.info["relax_s"] = result.runtime_s  # the relaxation alone; runtime_s: everything run_scene did
    if out is not None:
        write_result(result, out, fields=bool(scene.output.fields), plots=bool(scene.output.plots), t_start=t_start)
    else:
        for s in result.snapshots:
            s.analyse()
        result.runtime_s = time.perf_counter() - t_start
    return result, result.summary()
