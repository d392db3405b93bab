"""The reduced model as a whole: Scene -> snapshots (:class:`wrinkletk.results.Result`).

Resolution follows the physics: the grid spacing is set from the theory wavelength and
``reduced.points_per_wavelength`` (FFT-friendly sizes at or above it; a warning below 8 points per
wavelength).  Imperfection: seeded Gaussian noise of RMS ``imperfection.amplitude``, band-limited
to |k| < about 2 k_c and the same physical field at every resolution (:meth:`initial_state`).

Loading protocols (quasi-static: the gradient flow is relaxed to a steady state at every load):

* ``monotonic``: for each eps_p of ``loading.eps_p`` (increasing) relax under full confinement
  (mean in-plane strain 0) and record a snapshot.  The noise is the initial condition at the first
  eps_p; below onset it decays (the flow is stopped as 'flat').  Since the FE model's imperfection
  is geometric and permanent, the same seeded noise is added again when a load starts from a flat
  state.  (A permanent imperfection w0 in the energy is the faithful model; next step.)
* ``sequential`` (paper Sec. 3, Fig. 5): stage 1 holds the mean strain E_yy = stretch_y while the
  expansion runs through ``loading.eps_p`` (a snapshot at each, stretch_y reported); stage 2
  releases E_yy back to 0 in ``reduced.release_steps`` equal steps at the final eps_p, relaxing
  each, and records the final equibiaxial snapshot (stretch_y = 0).  The seeded imperfection is
  added again when the release starts (it is permanent in the FE model; here the part transverse
  to the stripes has decayed in stage 1, and perfect stripes can sit at a saddle).  The substrate is taken as
  linear about its stress-free state in both stages (its pre-stretch is neglected).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ..results import Result, Snapshot
from . import cubic
from . import onset as onset_link
from .energy import Material, ReducedEnergy
from .grid import Grid, size_for
from .stepping import relax

NOISE_PPW = 6.0  # resolution of the reference noise grid (points per theory wavelength)


def material_of(scene) -> Material:
    m = scene.material
    return Material(float(m.mu_ratio), float(m.K_over_mu), float(scene.geometry.depth), m.energy_per)


def grid_for(scene, wavelength: float) -> Grid:
    r = scene.reduced
    ppw = float(r.points_per_wavelength)
    if ppw < 8.0:
        warnings.warn(f"reduced.points_per_wavelength = {ppw:g} < 8: the wavelength is under-resolved",
                      stacklevel=2)
    Lx, Ly = float(scene.geometry.Lx), float(scene.geometry.Ly)
    nx, ny = size_for(Lx, wavelength, ppw), size_for(Ly, wavelength, ppw)
    threads = int(r.threads) or None
    if threads is None:
        # measured on the shared 2-core machine (a real FFT pair, other jobs running): 150^2: 0.11 ms
        # with 1 thread vs 6.9 ms with 2; 512^2: 1.3 vs 0.9 ms; 720^2: 8.5 vs 34 ms.  With the cores
        # shared, FFTW threads mostly wait; 1 thread unless reduced.threads asks for more.
        threads = 1
    return Grid(Lx, Ly, nx, ny, threads=threads)


def C3_of(scene, mat: Material) -> float:
    r = scene.reduced
    if r.cubic == "off":
        return 0.0
    if r.cubic == "value":
        return float(r.C3)
    return cubic.auto_C3(mat)


class ReducedModel:
    """Spectral FvK screening model for one scene."""

    def __init__(self, scene, progress=None):
        self.scene = scene
        self.mat = material_of(scene)
        self.eps_c, self.k_c, self.onset_source = onset_link.onset(
            self.mat.mu_ratio, self.mat.K_over_mu, self.mat.depth, self.mat.energy_per)
        self.wavelength = 2 * math.pi / self.k_c
        self.grid = grid_for(scene, self.wavelength)
        self.C3 = C3_of(scene, self.mat)
        self.energy = ReducedEnergy(self.grid, self.mat, C3=self.C3, k_c=self.k_c,
                                    exact_onset=bool(scene.reduced.exact_onset))
        self.progress = progress  # callable(stage_text, info, E, res) or None

    def initial_state(self) -> np.ndarray:
        """Seeded Gaussian noise, the same physical field at every resolution.

        White noise is drawn on a reference grid of NOISE_PPW points per theory wavelength (seeded)
        and carried to the model grid by its Fourier coefficients (spectral interpolation, modes
        |k| below the reference grid's dealiasing limit, about 2 k_c), then scaled to the RMS
        ``imperfection.amplitude``.  So runs at different ``points_per_wavelength`` start from the
        same field and differ only by resolution.
        """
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
        r = self.scene.reduced
        cb = None
        if self.progress is not None:
            def cb(info, E, res, _label=label):
                self.progress(_label, info, E, res)
        return relax(self.energy, wh, rtol=float(r.rtol), max_steps=int(r.max_steps),
                     stab=float(r.stabilizer), callback=cb, accelerate=bool(r.accelerate))

    def _snapshot(self, wh, eps, sy, info, t0) -> Snapshot:
        g = self.grid
        w = g.inverse(wh)
        s = Snapshot(eps_p=float(eps), stretch_y=float(sy), x=g.x.copy(), y=g.y.copy(), w=w,
                     energy=float(info.energy), periodic=True,
                     info={"w_min": float(w.min() - w.mean()), "w_max": float(w.max() - w.mean()),
                           "steps": info.steps, "rejected_steps": info.rejected, "stop": info.reason,
                           "residual": info.residual, "time": info.time,
                           "wall_s": time.perf_counter() - t0})
        return s

    def run(self) -> Result:
        t_start = time.perf_counter()
        lo = self.scene.loading
        wh = self.initial_state()
        snaps = []
        eps_list = [float(e) for e in lo.eps_p]
        sy = float(lo.stretch_y) if lo.protocol == "sequential" else 0.0
        for i, eps in enumerate(eps_list):
            t0 = time.perf_counter()
            if i > 0 and snaps[-1].info["stop"] == "flat":
                wh = wh + self.initial_state()  # the imperfection is still there (see module docstring)
            self.energy.set_load(eps, 0.0, sy)
            wh, info = self._relax(wh, f"eps_p={eps:g}" + (f" stretch_y={sy:g}" if sy else ""))
            snaps.append(self._snapshot(wh, eps, sy, info, t0))
        if lo.protocol == "sequential":
            n = int(self.scene.reduced.release_steps)
            eps = eps_list[-1]
            t0 = time.perf_counter()
            steps = 0
            # The FE imperfection is permanent; here the noise transverse to the stripes has decayed
            # in stage 1, and a perfect stripe state can sit at a saddle of the equibiaxial energy.
            # Re-apply the seeded imperfection when the release starts.
            wh = wh + self.initial_state()
            for j in range(1, n + 1):
                s = sy * (1.0 - j / n)
                self.energy.set_load(eps, 0.0, s)
                wh, info = self._relax(wh, f"release stretch_y={s:g}")
                steps += info.steps
            info.steps = steps
            snaps.append(self._snapshot(wh, eps, 0.0, info, t0))
        res = Result(model="reduced", scene=self.scene.to_dict(), snapshots=snaps,
                     runtime_s=time.perf_counter() - t_start)
        res.info = self.meta()
        return res

    def meta(self) -> dict:
        g = self.grid
        return {"onset": {"eps_c": self.eps_c, "k_c": self.k_c, "wavelength": self.wavelength,
                          "source": self.onset_source},
                "resolution": {"nx": g.nx, "ny": g.ny, "dx": g.dx, "dy": g.dy,
                               "points_per_wavelength": self.wavelength / max(g.dx, g.dy)},
                "C3": self.C3, "exact_onset": bool(self.energy.target.exact)}
