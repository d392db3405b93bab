"""Structured hexahedral mesh of the bilayer box (paper Sec. 2, Fig. 2b; docs/physics.md, "FE model").

Geometry (lengths in units of h): the box [0, Lx] x [0, Ly] x [-H, h]; the film is
0 <= Z <= h (``film_layers`` equal layers), the substrate -H <= Z <= 0.  The
substrate layers grow geometrically downwards from the film layer thickness,
t_k = min(t_0 r^k, t_max), t_0 = h / film_layers (paper: "gradient mesh ... fine at the
top ... coarse at the bottom"); the in-plane spacing is uniform,
dx = Lx / ceil(Lx / (wavelength / elements_per_wavelength)), so that at least
``elements_per_wavelength`` elements span one theory wavelength (paper: "more than ten
elements per wrinkle").

Elements (:mod:`wrinkletk.fe.elements`, found by the name ``element``): an element spans
m x m x m cells of the node lattice (m = ``lattice_step``: 1 for hex8, 2 for the quadratic
hex20), the nodes are the lattice points the element keeps (``is_node``: hex20 drops face and
cell centres), local node a sits at lattice offset ``offsets[a]`` from the element's lowest
corner.  ``Mesh.lattice`` stores the integer indices, numbering is lexicographic with the x
index fastest.

Imperfection (paper Sec. 2): Gaussian white noise of standard deviation ``amplitude``
on the Z coordinate of the top-surface corner nodes (seeded); the element then re-places its
other nodes (``straighten_edges``: hex20 puts every mid-edge node back at the midpoint of its
edge, so element edges stay straight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .elements import get as get_element

FILM, SUBSTRATE = 1, 0


@dataclass
class Mesh:
    """A structured bilayer mesh.

    X (nnode, 3) float64 reference coordinates; conn (nel, npe) int32; element: the name of a
    registered element (:func:`wrinkletk.fe.elements.get`, also :attr:`element_type`);
    layer (nel,) int8, FILM = 1 or SUBSTRATE = 0; cell (nel, 3) int32 element indices (i, j, k);
    lattice (nnode, 3) int32 node lattice indices; shape = (nx, ny, nz) elements;
    z_levels (nz+1,) element interface heights; n_sub substrate element layers;
    sets: node sets "xmin", "xmax", "ymin", "ymax", "bottom", "top", "film" (int32 ids).
    """

    X: np.ndarray
    conn: np.ndarray
    element: str
    layer: np.ndarray
    cell: np.ndarray
    lattice: np.ndarray
    shape: tuple[int, int, int]
    z_levels: np.ndarray
    n_sub: int
    Lx: float
    Ly: float
    h: float
    depth: float
    sets: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def element_type(self):
        """The :class:`wrinkletk.fe.elements.Element` of this mesh."""
        return get_element(self.element)

    @property
    def n_nodes(self) -> int:
        return self.X.shape[0]

    @property
    def n_elements(self) -> int:
        return self.conn.shape[0]

    @property
    def n_dof(self) -> int:
        return 3 * self.X.shape[0]

    def top_grid(self) -> np.ndarray:
        """Node ids of the top surface on its lattice, shape (ny_l, nx_l) (row = y index).

        Lattice points of the face that are no nodes (hex20: the face centres) are -1.
        """
        top = self.sets["top"]
        lat = self.lattice[top]
        out = -np.ones((lat[:, 1].max() + 1, lat[:, 0].max() + 1), dtype=np.int64)
        out[lat[:, 1], lat[:, 0]] = top
        return out


def substrate_levels(depth: float, t0: float, ratio: float = 1.3, t_max: float = math.inf) -> np.ndarray:
    """Layer thicknesses of the substrate, from the interface downwards, summing to ``depth``.

    t_k = min(t0 ratio^k, t_max); the last layer takes the remainder, and a remainder
    smaller than half the previous layer is merged into it (so neighbouring layers never
    differ by more than a factor max(ratio, 1.5)).
    """
    if not depth > 0 or not t0 > 0:
        raise InputError(f"substrate depth = {depth!r} and first layer {t0!r} must be > 0")
    if ratio < 1.0:
        raise InputError(f"fe.grading = {ratio!r}: must be >= 1")
    ts: list[float] = []
    total = 0.0
    t = t0
    while total < depth * (1 - 1e-12):
        t_k = min(t, t_max)
        if total + t_k >= depth:
            rest = depth - total
            if ts and rest < 0.5 * ts[-1]:
                ts[-1] += rest
            else:
                ts.append(rest)
            total = depth
            break
        ts.append(t_k)
        total += t_k
        t *= ratio
    return np.array(ts)


def in_plane_divisions(L: float, wavelength: float, elements_per_wavelength: float) -> int:
    """n = ceil(L / (wavelength / elements_per_wavelength)) elements along a side of length L."""
    if not wavelength > 0:
        raise InputError(f"wavelength = {wavelength!r}: must be > 0")
    return max(1, int(math.ceil(L * elements_per_wavelength / wavelength - 1e-9)))


def _z_levels(depth: float, h: float, film_layers: int, grading: float, t_max: float) -> tuple[np.ndarray, int]:
    """Element interface heights -depth ... 0 ... h (substrate graded, film uniform), substrate layer count."""
    t_sub = substrate_levels(depth, h / film_layers, grading, t_max)
    z_sub = -np.concatenate(([0.0], np.cumsum(t_sub)))[::-1]  # -depth ... 0
    z_sub[0] = -depth
    z_film = np.linspace(0.0, h, int(film_layers) + 1)
    return np.concatenate((z_sub, z_film[1:])), len(t_sub)


def _lattice_nodes(el, NI: int, NJ: int, NK: int):
    """Lattice indices I, J, K of the nodes (x fastest) and lookup[k, j, i] -> node id (-1: no node)."""
    K, J, I = np.meshgrid(np.arange(NK), np.arange(NJ), np.arange(NI), indexing="ij")
    I, J, K = I.ravel(), J.ravel(), K.ravel()
    keep = el.is_node(I, J, K)
    I, J, K = I[keep], J[keep], K[keep]
    lookup = -np.ones((NK, NJ, NI), dtype=np.int64)
    lookup[K, J, I] = np.arange(I.size)
    return I, J, K, lookup


def box_mesh(
    Lx: float,
    Ly: float,
    depth: float,
    nx: int,
    ny: int,
    element: str = "hex20",
    film_layers: int = 3,
    h: float = 1.0,
    grading: float = 1.3,
    max_aspect: float = 1.0,
    noise: float = 0.0,
    seed: int = 0,
    periodic: tuple[int, ...] = (),
) -> Mesh:
    """Structured bilayer mesh of [0, Lx] x [0, Ly] x [-depth, h] with nx x ny columns.

    Substrate layers start at the film layer thickness h / film_layers and grow by
    ``grading`` downwards up to ``max_aspect`` x the in-plane spacing min(dx, dy).
    ``noise``: standard deviation of the Gaussian noise added to the Z coordinate of the
    top-surface corner nodes (``numpy.random.default_rng(seed)``); ``periodic``: in-plane
    axes (0 = x, 1 = y) along which the noise is made periodic (see :func:`perturb_top`).
    """
    el = get_element(element)  # InputError for an unknown name
    if int(film_layers) < 1:
        raise InputError(f"fe.film_layers = {film_layers!r}: must be >= 1")
    if nx < 1 or ny < 1:
        raise InputError(f"mesh divisions nx = {nx!r}, ny = {ny!r}: must be >= 1")
    dx, dy = Lx / nx, Ly / ny
    z_levels, n_sub = _z_levels(depth, h, film_layers, grading, max_aspect * min(dx, dy))
    nz = len(z_levels) - 1

    m = el.lattice_step
    NI, NJ, NK = m * nx + 1, m * ny + 1, m * nz + 1
    I, J, K, lookup = _lattice_nodes(el, NI, NJ, NK)

    X = np.empty((I.size, 3))
    X[:, 0] = I * (dx / m)
    X[:, 1] = J * (dy / m)
    X[:, 2] = el.lattice_levels(z_levels)[K]
    # exact side coordinates (no round-off on the walls)
    X[I == NI - 1, 0] = Lx
    X[J == NJ - 1, 1] = Ly

    ck, cj, ci = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    cell = np.stack((ci.ravel(), cj.ravel(), ck.ravel()), axis=1)
    off = el.offsets
    li = m * cell[:, None, 0] + off[None, :, 0]
    lj = m * cell[:, None, 1] + off[None, :, 1]
    lk = m * cell[:, None, 2] + off[None, :, 2]
    conn = lookup[lk, lj, li]
    assert conn.min() >= 0
    layer = np.where(cell[:, 2] >= n_sub, FILM, SUBSTRATE).astype(np.int8)

    lattice = np.stack((I, J, K), axis=1).astype(np.int32)
    sets = {
        "xmin": np.flatnonzero(I == 0),
        "xmax": np.flatnonzero(I == NI - 1),
        "ymin": np.flatnonzero(J == 0),
        "ymax": np.flatnonzero(J == NJ - 1),
        "bottom": np.flatnonzero(K == 0),
        "top": np.flatnonzero(K == NK - 1),
        "film": np.flatnonzero(K >= m * n_sub),
    }
    sets = {k: v.astype(np.int32) for k, v in sets.items()}
    mesh = Mesh(X=X, conn=conn.astype(np.int32), element=element, layer=layer, cell=cell.astype(np.int32),
                lattice=lattice, shape=(nx, ny, nz), z_levels=z_levels, n_sub=n_sub,
                Lx=float(Lx), Ly=float(Ly), h=float(h), depth=float(depth), sets=sets)
    if noise > 0:
        perturb_top(mesh, noise, seed, periodic=periodic)
    return mesh


def perturb_top(mesh: Mesh, amplitude: float, seed: int = 0, periodic: tuple[int, ...] = ()) -> np.ndarray:
    """Add N(0, amplitude^2) noise to Z of the top-surface corner nodes; the element re-places the others.

    ``periodic`` axes: corners on the max face (x = Lx for axis 0, y = Ly for axis 1) take
    the noise of their image on the min face, so the perturbed geometry is periodic.
    Returns the noise (one value per top corner node, in the order of the top corner ids).
    """
    lat = mesh.lattice
    el = mesh.element_type
    m = el.lattice_step
    top = mesh.sets["top"]
    corners = top[(lat[top, 0] % m == 0) & (lat[top, 1] % m == 0)]
    dz = np.random.default_rng(seed).standard_normal(corners.size) * amplitude
    if periodic:
        tl = lat[corners].astype(np.int64)
        hi = tl.max(axis=0)
        img = tl.copy()
        for a in periodic:
            img[img[:, a] == hi[a], a] = 0
        pos = -np.ones((hi[1] + 1, hi[0] + 1), dtype=np.int64)
        pos[tl[:, 1], tl[:, 0]] = np.arange(corners.size)
        dz = dz[pos[img[:, 1], img[:, 0]]]
    mesh.X[corners, 2] += dz
    el.straighten_edges(mesh)
    return dz


def bilayer_mesh(
    Lx: float,
    Ly: float,
    depth: float,
    wavelength: float,
    element: str = "hex20",
    film_layers: int = 3,
    elements_per_wavelength: float = 10.0,
    grading: float = 1.3,
    max_aspect: float = 1.0,
    noise: float = 0.0,
    seed: int = 0,
    periodic: tuple[int, ...] = (),
) -> Mesh:
    """Mesh with in-plane divisions from the theory ``wavelength`` (see :func:`in_plane_divisions`)."""
    nx = in_plane_divisions(Lx, wavelength, elements_per_wavelength)
    ny = in_plane_divisions(Ly, wavelength, elements_per_wavelength)
    return box_mesh(Lx, Ly, depth, nx, ny, element=element, film_layers=film_layers, grading=grading,
                    max_aspect=max_aspect, noise=noise, seed=seed, periodic=periodic)


def scene_mesh(scene, wavelength: float) -> Mesh:
    """Mesh of a :class:`wrinkletk.scene.Scene` for a given theory wavelength (units of h).

    Depth: ``geometry.depth`` if finite, else ``fe.depth_wavelengths * wavelength``.
    """
    g, fe, imp = scene.geometry, scene.fe, scene.imperfection
    depth = g.depth if math.isfinite(g.depth) else fe.depth_wavelengths * wavelength
    return bilayer_mesh(g.Lx, g.Ly, depth, wavelength, element=fe.element, film_layers=fe.film_layers,
                        elements_per_wavelength=fe.elements_per_wavelength,
                        grading=fe.grading, max_aspect=fe.max_aspect,
                        noise=imp.amplitude, seed=imp.seed,
                        periodic=(0, 1) if fe.boundary == "periodic" else ())


def scene_mesh_size(scene, wavelength: float) -> dict:
    """Element/node counts of :func:`scene_mesh` without building it (for the memory estimate):
    ``nodes`` the mesh's, ``unknown_nodes`` the assembler's (a periodic box's images share a node)."""
    g, fe = scene.geometry, scene.fe
    depth = g.depth if math.isfinite(g.depth) else fe.depth_wavelengths * wavelength
    nx = in_plane_divisions(g.Lx, wavelength, fe.elements_per_wavelength)
    ny = in_plane_divisions(g.Ly, wavelength, fe.elements_per_wavelength)
    t_sub = substrate_levels(depth, g.h / fe.film_layers, fe.grading, fe.max_aspect * min(g.Lx / nx, g.Ly / ny))
    nz = len(t_sub) + int(fe.film_layers)
    el = get_element(fe.element)
    return {"nx": nx, "ny": ny, "nz": nz, "elements": nx * ny * nz, "nodes": int(el.node_count(nx, ny, nz)),
            "unknown_nodes": int(el.node_count(nx, ny, nz, periodic=fe.boundary == "periodic")), "npe": el.npe}
