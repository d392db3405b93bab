"""Trilinear hexahedron (8 nodes, VTK/ABAQUS C3D8 order) and its rules "hex8" and "hex8fbar".

Shape functions on the reference cube [-1, 1]^3 (e.g. Zienkiewicz, Taylor & Zhu, *The Finite
Element Method*, Vol. 1, Sec. 6.5):

    N_a = 1/8 (1 + xi xi_a)(1 + eta eta_a)(1 + zeta zeta_a)

Nodes: the corners of one cell of the plain (nx+1, ny+1, nz+1) lattice.  Rules: "hex8" = 2x2x2
Gauss, full integration; "hex8fbar" = 2x2x2 with the volume-averaged F-bar / mean-dilatation
treatment of the volumetric energy (:mod:`.kernels`), the rule of the scene key
``fe.element = "hex8"``.  No coarse level: large meshes use smoothed-aggregation AMG.
"""

from __future__ import annotations

import numpy as np

from .base import Element, register

HEX8_OFFSETS = np.array(
    [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)], dtype=np.int64
)
HEX8_REF = (2 * HEX8_OFFSETS - 1).astype(np.float64)


def shape_hex8(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """N (npts, 8) and dN/dxi (npts, 8, 3) of the trilinear hexahedron at points xi (npts, 3)."""
    xi = np.atleast_2d(xi)
    r = HEX8_REF
    f = 1.0 + xi[:, None, :] * r[None, :, :]  # (npts, 8, 3)
    N = 0.125 * f[..., 0] * f[..., 1] * f[..., 2]
    dN = np.empty(f.shape)
    dN[..., 0] = 0.125 * r[None, :, 0] * f[..., 1] * f[..., 2]
    dN[..., 1] = 0.125 * r[None, :, 1] * f[..., 0] * f[..., 2]
    dN[..., 2] = 0.125 * r[None, :, 2] * f[..., 0] * f[..., 1]
    return N, dN


@register
class Hex8(Element):
    """The trilinear hexahedron (module docstring); the defaults of :class:`Element` are its layout."""

    name = "hex8"
    npe = 8
    lattice_step = 1
    offsets = HEX8_OFFSETS
    vtk_cell = "hexahedron"
    rules = {"hex8": (2, False), "hex8fbar": (2, True)}
    scene_rule = "hex8fbar"
    iterative_solver = "amg"
    supports_pmg = False
    blocks_per_node = 27
    bench_elements = 20000

    def shape(self, xi):
        return shape_hex8(xi)

    def block_count(self, nx, ny, nz, periodic=False):
        """Exact: nodes couple when they share an element; along an axis of n elements 3n + 1 ordered
        pairs (periodic 3n), so (3 nx + 1)(3 ny + 1)(3 nz + 1) blocks (27 per interior node)."""
        ex, ey = (3 * nx, 3 * ny) if periodic else (3 * nx + 1, 3 * ny + 1)
        return int(ex * ey * (3 * nz + 1))
