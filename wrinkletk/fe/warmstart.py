"""FE warm start from a reduced-model result: the surface field w(x, y) mapped onto the 3D mesh.

``wrinkletk fe SCENE --from-reduced DIR`` (issue 5 item 7).  Pure functions; the FE model
(:mod:`.model`) adds the result to the homogeneous confined state of the start load and
begins its load march there.

Choice of the snapshot.  The reduced result must be of the same physics
(:func:`check_same_physics`: material.mu_ratio, material.K_over_mu, material.energy_per,
geometry.Lx, geometry.Ly equal to 1e-12 relative).  The FE start load is the first of the
scene's ``loading.eps_p`` (so that every FE snapshot is still computed); the reduced
snapshot taken is the one with the largest eps_p at or below it (:func:`choose_snapshot`),
and the FE march starts at that snapshot's eps_p (a later snapshot would start the FE run
above a load it has to report).

Mapping (per Fourier mode of w; :func:`mode_profiles`).  The reduced w is the FvK film
deflection (the top-surface height relative to the flat state, docs/architecture.md, "File contracts").  With the wave vector
k, kappa = |k|, the mode's amplitude w_k and Z the reference height (film 0 <= Z <= h,
substrate Z <= 0):

- film, Kirchhoff kinematics (normal inextensible): u_z = w_k, u_a = um_a + i k_a (h/2 - Z) w_k
  (a = x, y), with um the film mid-plane in-plane displacement; the top surface gets exactly
  w, the film/substrate interface u0_a = um_a + i k_a (h/2) w_k.  The reduced field files
  store w only; um is recomputed from w by the exact elimination shared with the reduced model
  (:func:`wrinkletk.membrane.membrane_displacement`, the minimiser of the FvK membrane + substrate energy at
  fixed w; it is O(w^2) and relieves the film stretch w_,a w_,b / 2, which at wrinkle
  amplitudes ~ h is as large as the mismatch strain itself), or zero (``membrane=None``);
- substrate: the exact decaying solution of linear isotropic elasticity (Navier) for this
  interface displacement.  Papkovich-Neuber, 2 mu u = grad(phi + z psi) - 4 (1 - nu) psi e_z
  with the harmonic phi = A e^{kappa z + i k.x}, psi = B e^{kappa z + i k.x}, the two
  constants from u(0) = (u0, w_k), gives::

      u_z = (w0 + kappa beta Z) e^{kappa Z},   u_L = (u0_L + i kappa beta Z) e^{kappa Z},
      u_T = u0_T e^{kappa Z},   beta = (-i u0_L - w0) / (3 - 4 nu),

  (L along k, T normal to it; :func:`substrate_mode`), nu = (3 K/mu - 2) / (2 (3 K/mu + 1)).
  For um = 0 this is u_z = (1 + kappa b Z) e^{kappa Z} w_k, u_a = i k_a (h/2 + b Z) e^{kappa Z}
  w_k with b = (kappa h / 2 - 1) / (3 - 4 nu) (:func:`mode_profiles`).

  In the homogeneous confined state the substrate is unstressed (F = I), so its linearised
  equations are exactly these: this is the substrate part of the exact bifurcation eigenmode
  for the given interface displacement.  The simpler e^{kappa Z} for all components solves
  Navier only for the one ratio u0 = i k/kappa w_k (the irrotational phi part alone); for
  the Kirchhoff interface displacement (kappa h < 2, so b < 0) the decay is e^{kappa Z} times
  the factor 1 + kappa b Z > 1: slower than e^{kappa Z} (tested in tests/test_fe_warmstart.py).
  With the sequential y-stretch the substrate is pre-stretched and the profile is then an
  approximation (Newton corrects it).
- the mean mode (k = 0, a uniform shift of the surface) is dropped: it is not a wrinkle and
  with a finite depth it is a compression of the whole substrate.

Boundary conditions.  Periodic FE boxes use the modes of the reduced box directly (w is
periodic on it; the images at x = Lx, y = Ly get the same values).  Roller boxes use the
even extension of w over 2 Lx x 2 Ly (cosine series): the grid values are reproduced and
u_x = 0 on x = 0, Lx, u_y = 0 on y = 0, Ly hold exactly (odd derivatives of an even field);
the reduced pattern is periodic, so next to the walls the mapped state is not an
equilibrium and Newton corrects it.  Exact alternative: a reduced run of the doubled box
2 Lx x 2 Ly from an imperfection even about the walls keeps that symmetry (the walls of a
roller box are mirror planes), so its field is the even extension of a roller-box solution;
such a result (box sides twice the scene's, field even to MIRROR_RTOL) is taken with its round-off
asymmetry removed (:func:`mirror_symmetrize`)
(``WarmStart.mirrored``; validation/fe_fig4_reduced.py makes one from the FE's own imperfection).
The bottom rollers (u_z = 0 at Z = -H; the profile is e^{-kappa H} there) and all other
constrained DOFs are set to their prescribed values by :func:`apply_constraints`.

Evaluation: trigonometric interpolation (exact for the band-limited reduced field) at the
mesh nodes, separable in x and y (``E_y C E_x^T`` per reference height level).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import material
from ..errors import InputError
from ..membrane import membrane_displacement, wavenumbers

PHYSICS_KEYS = (("material", "mu_ratio"), ("material", "K_over_mu"), ("material", "energy_per"),
                ("geometry", "Lx"), ("geometry", "Ly"))


# ---------------------------------------------------------------------------- Fourier modes
@dataclass
class SurfaceModes:
    """Fields Re sum_{j,i} c[j, i] exp(i (kx[i] x + ky[j] y)) on a box of periods (Px, Py):
    c = the deflection w, cux, cuy = the film mid-plane in-plane displacement (zeros if not
    given)."""

    kx: np.ndarray
    ky: np.ndarray
    c: np.ndarray  # (nky, nkx) complex
    Px: float
    Py: float
    cux: np.ndarray | None = None
    cuy: np.ndarray | None = None

    def kappa(self) -> np.ndarray:
        return np.hypot(self.kx[None, :], self.ky[:, None])


def even_extension(w: np.ndarray) -> np.ndarray:
    """(2 ny, 2 nx) mirror image of a periodic (ny, nx) grid field about x = 0, Lx and y = 0, Ly.

    The periodic closure w(Lx) = w(0) is used at the far wall (DCT-I symmetric extension)."""
    w = np.asarray(w, dtype=float)
    wc = np.concatenate((w, w[:, :1]), axis=1)  # (ny, nx + 1), includes x = Lx
    wc = np.concatenate((wc, wc[:1, :]), axis=0)  # (ny + 1, nx + 1)
    wx = np.concatenate((wc, wc[:, -2:0:-1]), axis=1)  # (ny + 1, 2 nx)
    return np.concatenate((wx, wx[-2:0:-1, :]), axis=0)  # (2 ny, 2 nx)


def surface_modes(w: np.ndarray, Lx: float, Ly: float, even: bool = False, tol: float = 1e-13,
                  membrane: dict | None = None) -> SurfaceModes:
    """Fourier modes of a periodic grid field w (ny, nx) on [0, Lx) x [0, Ly) (x_i = i Lx/nx).

    ``even``: modes of the even extension over 2 Lx x 2 Ly (roller boxes, module docstring).
    ``membrane`` (dict of :func:`membrane_displacement`): also the modes of the film's mid-plane
    in-plane displacement, computed on the same (extended) grid, so that on a roller box u_x is
    odd about the x walls and u_y about the y walls.  The mean is removed; modes outside the
    bounding box of |c| > tol max|c| are dropped (the reduced field is dealiased, so this keeps
    the evaluation cheap without changing it beyond tol)."""
    w = np.asarray(w, dtype=float)
    if w.ndim != 2:
        raise ValueError("w must be a (ny, nx) grid")
    Px, Py = (2 * Lx, 2 * Ly) if even else (Lx, Ly)
    f = even_extension(w) if even else w
    ny, nx = f.shape
    cs = [np.fft.fft2(f) / (nx * ny)]
    if membrane is not None:
        cs += [np.fft.fft2(a) / (nx * ny) for a in membrane_displacement(f, Px, Py, membrane)]
    for c in cs:
        c[0, 0] = 0.0
    kx, ky = wavenumbers(f.shape, Px, Py)
    big = np.zeros(f.shape, dtype=bool)
    for c in cs:
        big |= np.abs(c) > tol * max(np.abs(c).max(), 1e-300)
    if not big.any():
        big[0, 0] = True
    ix, iy = np.flatnonzero(big.any(axis=0)), np.flatnonzero(big.any(axis=1))
    cut = [c[np.ix_(iy, ix)] for c in cs]
    return SurfaceModes(kx[ix], ky[iy], cut[0], Px, Py, *(cut[1:] if membrane is not None else (None, None)))


def evaluate(modes: SurfaceModes, x: np.ndarray, y: np.ndarray, coeff: np.ndarray | None = None) -> np.ndarray:
    """Re sum c' exp(i k.x) on the grid (len(y), len(x)) with c' = ``coeff`` (default modes.c)."""
    c = modes.c if coeff is None else coeff
    Ex = np.exp(1j * np.outer(np.asarray(x, float), modes.kx))  # (npx, nkx)
    Ey = np.exp(1j * np.outer(np.asarray(y, float), modes.ky))  # (npy, nky)
    return np.real(Ey @ (c @ Ex.T))


def substrate_mode(kappa, w0, uL0, uT0, Z: float, nu: float):
    """(u_z, u_L, u_T) at depth Z <= 0 of the decaying Navier solution with interface values
    (w0, uL0, uT0) per mode (longitudinal L along k, transverse T = e_z x k/kappa)::

        u_z = (w0 + kappa beta Z) e^{kappa Z},  u_L = (uL0 + i kappa beta Z) e^{kappa Z},
        u_T = uT0 e^{kappa Z},  beta = (-i uL0 - w0) / (3 - 4 nu)

    (Papkovich-Neuber with phi, psi ~ e^{kappa Z + i k.x}: the (L, z) part; the transverse part
    is harmonic and divergence-free)."""
    e = np.exp(kappa * Z)
    beta = (-1j * uL0 - w0) / (3.0 - 4.0 * nu)
    return (w0 + kappa * beta * Z) * e, (uL0 + 1j * kappa * beta * Z) * e, uT0 * e


def mode_profiles(kappa: np.ndarray, Z: float, h: float, nu: float) -> tuple[np.ndarray, np.ndarray]:
    """(g_z, g_t) of the module docstring, no mid-plane stretching: u_z = g_z w_k, u_a = i k_a g_t w_k."""
    kappa = np.asarray(kappa, dtype=float)
    if Z >= 0.0:  # film
        return np.ones_like(kappa), np.full_like(kappa, 0.5 * h - Z)
    uz, uL, _ = substrate_mode(kappa, 1.0, 1j * kappa * 0.5 * h, 0.0, Z, nu)
    kh = np.where(kappa > 0, kappa, 1.0)
    return np.real(uz), np.real(uL / (1j * kh))


def mapped_displacement(mesh, w: np.ndarray, K_over_mu: float, periodic: bool,
                        membrane: dict | None = None, mirrored: bool = False) -> np.ndarray:
    """(nnode, 3) displacement of the mesh nodes carrying the surface field w (ny, nx) of the box
    [0, Lx) x [0, Ly) (module docstring); ``periodic`` False = roller box (even extension);
    ``mirrored``: w is already the field of the doubled box [0, 2 Lx) x [0, 2 Ly) of a roller box,
    even about x = 0 and y = 0 (a reduced run of the mirror-doubled box), used as it is;
    ``membrane`` (mu_ratio, K_over_mu, eps_p, energy_per): add the film's mid-plane in-plane
    displacement of :func:`membrane_displacement` (else zero).

    Film: u_a = u_mid_a + (h/2 - Z) w_,a, u_z = w.  Substrate: :func:`substrate_mode` with the
    interface values u0_a = u_mid_a + (h/2) w_,a, w0 = w.  Evaluated per lattice level of Z
    (the nominal height of the level: the mean Z of its nodes, so the top-surface noise of the
    mesh does not enter the profile)."""
    if mirrored:
        modes = surface_modes(w, 2.0 * mesh.Lx, 2.0 * mesh.Ly, even=False, membrane=membrane)
    else:
        modes = surface_modes(w, mesh.Lx, mesh.Ly, even=not periodic, membrane=membrane)
    nu = material.poisson_ratio(K_over_mu)
    kap = modes.kappa()
    kh = np.where(kap > 0, kap, 1.0)
    ikx, iky = 1j * modes.kx[None, :], 1j * modes.ky[:, None]
    hx, hy = modes.kx[None, :] / kh, modes.ky[:, None] / kh
    cw = modes.c
    cux = modes.cux if modes.cux is not None else np.zeros_like(cw)
    cuy = modes.cuy if modes.cuy is not None else np.zeros_like(cw)
    h = mesh.h
    u0x, u0y = cux + 0.5 * h * ikx * cw, cuy + 0.5 * h * iky * cw  # interface in-plane displacement
    uL0, uT0 = hx * u0x + hy * u0y, -hy * u0x + hx * u0y
    lat = mesh.lattice
    u = np.zeros((mesh.n_nodes, 3))
    # unique in-plane coordinates of the lattice (structured mesh: X depends on the index only)
    xs = np.zeros(lat[:, 0].max() + 1)
    ys = np.zeros(lat[:, 1].max() + 1)
    xs[lat[:, 0]] = mesh.X[:, 0]
    ys[lat[:, 1]] = mesh.X[:, 1]
    for kz in np.unique(lat[:, 2]):
        nodes = np.flatnonzero(lat[:, 2] == kz)
        Z = float(mesh.X[nodes, 2].mean())
        if Z >= 0.0:
            cz, cx, cy = cw, cux + (0.5 * h - Z) * ikx * cw, cuy + (0.5 * h - Z) * iky * cw
        else:
            cz, cL, cT = substrate_mode(kap, cw, uL0, uT0, Z, nu)
            cx, cy = hx * cL - hy * cT, hy * cL + hx * cT
        i, j = lat[nodes, 0], lat[nodes, 1]
        for comp, cc in ((2, cz), (0, cx), (1, cy)):
            u[nodes, comp] = evaluate(modes, xs, ys, cc)[j, i]
    return u


def apply_constraints(u: np.ndarray, fixed_dofs: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A copy of the unknown-node field u with the constrained DOFs set to ``target``'s values."""
    out = np.array(u, dtype=np.float64).reshape(-1)
    out[fixed_dofs] = np.asarray(target, dtype=np.float64).reshape(-1)[fixed_dofs]
    return out.reshape(-1, 3)


# ---------------------------------------------------------------------------- reduced result
@dataclass
class WarmStart:
    """The reduced snapshot chosen for a warm start."""

    eps_p: float
    stretch_y: float
    w: np.ndarray  # (ny, nx) on [0, Lx) x [0, Ly)
    x: np.ndarray
    y: np.ndarray
    field: str  # path of the npz
    pattern: str | None = None
    mirrored: bool = False  # w is on the doubled box 2 Lx x 2 Ly of a roller box (load_reduced)

    def info(self) -> dict:
        return {"eps_p": self.eps_p, "stretch_y": self.stretch_y, "field": self.field, "pattern": self.pattern,
                "grid": [int(self.w.shape[1]), int(self.w.shape[0])], "mirrored": self.mirrored}


# Largest asymmetry (relative to max |w - mean|) of a mirror-doubled reduced field.  A reduced run
# from an imperfection even about the walls keeps the symmetry up to round-off, which the iteration
# amplifies where the doubled box has unstable odd modes: 1e-14 on the 120 h doubled box, 1.7e-8 on
# the 480 h one (Fig. 4 at full size, 600^2 grid); a field from an imperfection that is not even is
# O(0.1-1) (validation/report/fe/fe_at_scale.md, section 19).  The part that is left is removed
# before mapping (:func:`mirror_symmetrize`).
MIRROR_RTOL = 1e-6


def _mirror_x(w: np.ndarray) -> np.ndarray:
    """A periodic grid field's mirror image about x = 0 (w[:, -i])."""
    return np.roll(w[:, ::-1], 1, axis=1)


def _mirror_y(w: np.ndarray) -> np.ndarray:
    """A periodic grid field's mirror image about y = 0 (w[-j, :])."""
    return np.roll(w[::-1, :], 1, axis=0)


def mirror_symmetrize(w: np.ndarray) -> np.ndarray:
    """The even part of a periodic grid field about x = 0 and about y = 0: the mean of its four
    mirror images (the field itself if it is even about both)."""
    w = np.asarray(w, dtype=float)
    w = 0.5 * (w + _mirror_x(w))
    return 0.5 * (w + _mirror_y(w))


def mirror_asymmetry(w: np.ndarray) -> float:
    """max |w - its mirror image about x = 0|, |w - about y = 0| / max |w - mean| of a periodic grid field
    (0 for a field even about both: the doubled box of a roller box)."""
    d = np.asarray(w, dtype=float) - float(np.mean(w))
    worst = max(np.abs(d - _mirror_x(d)).max(), np.abs(d - _mirror_y(d)).max())
    return float(worst / max(np.abs(d).max(), 1e-300))


def is_mirror_box(reduced_scene: dict, scene_dict: dict) -> bool:
    """True if the reduced box is the doubled box (2 Lx, 2 Ly, to 1e-12) of a roller FE scene."""
    try:
        a = (float(reduced_scene["geometry"]["Lx"]), float(reduced_scene["geometry"]["Ly"]))
    except (KeyError, TypeError, ValueError):
        return False
    b = (float(scene_dict["geometry"]["Lx"]), float(scene_dict["geometry"]["Ly"]))
    return scene_dict["fe"]["boundary"] == "rollers" and all(
        math.isclose(p, 2.0 * q, rel_tol=1e-12, abs_tol=0.0) for p, q in zip(a, b))


def check_same_physics(reduced_scene: dict, scene_dict: dict, source: str = "--from-reduced",
                       mirrored: bool = False) -> None:
    """InputError naming the first key in PHYSICS_KEYS whose values differ (``mirrored``: the reduced
    box sides are twice this scene's, :func:`is_mirror_box`)."""
    for sec, key in PHYSICS_KEYS:
        try:
            a = reduced_scene[sec][key]
        except (KeyError, TypeError):
            raise InputError(f"{source}: the reduced result has no {sec}.{key} in its scene") from None
        b = scene_dict[sec][key]
        if mirrored and sec == "geometry":
            b = 2.0 * float(b)
        same = (a == b) if isinstance(b, str) or isinstance(a, str) else \
            math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
        if not same:
            raise InputError(f"{source}: {sec}.{key} = {a!r} in the reduced result but {b!r} in this scene; "
                             f"a warm start needs the same {', '.join(s + '.' + k for s, k in PHYSICS_KEYS)}")


def choose_snapshot(snapshots: list[dict], eps_start: float, source: str = "--from-reduced") -> int:
    """Index of the snapshot with the largest eps_p <= eps_start (ties: the last one)."""
    best = None
    for i, s in enumerate(snapshots):
        e = float(s["eps_p"])
        if e <= eps_start * (1 + 1e-12) and (best is None or e >= float(snapshots[best]["eps_p"])):
            best = i
    if best is None:
        have = ", ".join(f"{float(s['eps_p']):g}" for s in snapshots) or "none"
        raise InputError(f"{source}: no reduced snapshot at or below the FE start load eps_p = {eps_start:g} "
                         f"(the first of loading.eps_p); the reduced result has eps_p = {have}")
    return best


def load_reduced(folder: str | Path, scene, eps_start: float) -> WarmStart:
    """Read DIR/summary.json of a reduced run, check the physics, load the chosen snapshot's field."""
    from ..analysis.field import load_field

    folder = Path(folder)
    src = f"--from-reduced = {str(folder)!r}"
    p = folder / "summary.json"
    if not p.is_file():
        raise InputError(f"{src}: no summary.json there (give the --out folder of `wrinkletk screen`)")
    try:
        summary = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{src}: summary.json is unreadable ({exc})") from None
    if summary.get("model") != "reduced":
        raise InputError(f"{src}: summary.json has model = {summary.get('model')!r}; allowed: 'reduced'")
    mirrored = is_mirror_box(summary.get("scene", {}), scene.to_dict())
    check_same_physics(summary.get("scene", {}), scene.to_dict(), src, mirrored)
    snaps = summary.get("snapshots") or []
    k = choose_snapshot(snaps, eps_start, src)
    s = snaps[k]
    if not s.get("field"):
        raise InputError(f"{src}: snapshot {k} (eps_p {s['eps_p']:g}) has no field file "
                         "(run `wrinkletk screen` with output.fields = true)")
    fp = folder / Path(s["field"]).name
    f = load_field(fp)
    if not f.periodic:
        raise InputError(f"{src}: field {str(fp)!r} is not periodic; a reduced-model field is")
    Lx, Ly = float(scene.geometry.Lx), float(scene.geometry.Ly)
    if mirrored:
        Lx, Ly = 2.0 * Lx, 2.0 * Ly
        asym = mirror_asymmetry(f.w)
        if asym > MIRROR_RTOL:
            raise InputError(f"{src}: the reduced box is the doubled box of this roller box, but its field is not "
                             f"even about x = 0 and y = 0 (asymmetry {asym:.2g} > {MIRROR_RTOL:g}); run the reduced "
                             "model of the doubled box from an imperfection even about the walls")
        w = mirror_symmetrize(f.w)
    else:
        w = f.w
    nx, ny = f.x.size, f.y.size
    if not (math.isclose(f.x[1] - f.x[0], Lx / nx, rel_tol=1e-9) and math.isclose(f.y[1] - f.y[0], Ly / ny,
                                                                                     rel_tol=1e-9)):
        raise InputError(f"{src}: field grid spacing ({f.x[1] - f.x[0]:g}, {f.y[1] - f.y[0]:g}) does not "
                         f"cover the box {Lx:g} x {Ly:g} with {nx} x {ny} points")
    return WarmStart(eps_p=float(f.eps_p), stretch_y=float(s.get("stretch_y", 0.0) or 0.0), w=w, x=f.x, y=f.y,
                     field=str(fp), pattern=s.get("pattern"), mirrored=mirrored)
