"""FE outputs: top-surface fields on a regular grid, VTU, history CSV, atomic files, checkpoints.

The snapshot field npz files are written by the shared writer (``wrinkletk/results.py``,
docs/architecture.md, 'File contracts') and JSON goes through ``results.dumps``; the FE-only
files (VTU, history CSV, checkpoint) are written here, every write to a temporary file in the same
folder renamed into place (``results.atomic_write``), so a killed run never leaves a
half-written file.

Surface fields.  Every film element of the top layer is evaluated at the points of its top
face (xi_3 = +1) given by the element (``Element.top_face``: hex20 at the 3 x 3 points,
corners, mid-edges and face centre, hex8 at its 4 corners), so the values fill the regular
lattice of the top face with spacing dx / m (m = ``lattice_step``) in the reference in-plane
coordinates (wavelengths are measured on the reference coordinates: docs/physics.md,
"Conventions and units").  Values at points shared by neighbouring elements are
averaged (the height is continuous, the stress is not).

- height w(X, Y) = u_z(X, Y, top) - u_z^hom: the top-surface displacement relative to the
  flat (homogeneous) state of the same load, plus the imposed noise of the mesh;
- von Mises stress of the Cauchy stress sigma = P F^T / J, sqrt(3/2 s:s), s = dev sigma
  (P from :func:`wrinkletk.material.stress` with the element's moduli).

On a periodic mesh the last row and column (images of the first) are dropped, so the
grid is one period (analysis/field.py convention).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from .. import material
from ..results import atomic_write, dumps, nan_to_null  # noqa: F401  (dumps: strict JSON, shared with results.py)
from .mesh import FILM, Mesh


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write via a temporary file and rename (:func:`wrinkletk.results.atomic_write`)."""
    atomic_write(Path(path), lambda fh: fh.write(data))


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_savez(path: str | Path, **arrays) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def write_csv(path: str | Path, rows: list[dict]) -> None:
    """history.csv: the union of the row keys in first-seen order; a value that is not defined for a
    row (absent, None or NaN, e.g. ``min_newton_curvature`` of a row without a Newton solve) is an
    empty cell (docs/architecture.md, "File contracts")."""
    rows = [nan_to_null(r) for r in rows]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def surface_fields(mesh: Mesh, u_full: np.ndarray, u_hom: np.ndarray | None = None,
                   moduli: tuple | None = None, periodic: bool = False):
    """(x, y, w, von_mises or None) on the regular top-face lattice (see module docstring).

    u_full, u_hom: (nnode, 3) mesh-node fields; moduli = (mu, K, g) arrays per element
    (von Mises computed only if given).
    """
    nx, ny, nz = mesh.shape
    top = np.flatnonzero((mesh.cell[:, 2] == nz - 1) & (mesh.layer == FILM))
    el = mesh.element_type
    offs, N, dN = el.top_face()
    m = el.lattice_step
    NX, NY = m * nx + 1, m * ny + 1
    wsum = np.zeros((NY, NX))
    vsum = np.zeros((NY, NX)) if moduli is not None else None
    cnt = np.zeros((NY, NX))
    du = u_full - (u_hom if u_hom is not None else 0.0)
    I = m * mesh.cell[top, 0][:, None] + offs[None, :, 0]
    J = m * mesh.cell[top, 1][:, None] + offs[None, :, 1]
    np.add.at(wsum, (J, I), du[mesh.conn[top], 2] @ N.T)
    np.add.at(cnt, (J, I), 1.0)
    if vsum is not None:
        P = np.empty((3, 3))
        for t, e in enumerate(top):
            nodes = mesh.conn[e]
            Xe, ue = mesh.X[nodes], u_full[nodes]
            for q in range(len(offs)):
                dNdX = dN[q] @ np.linalg.inv(Xe.T @ dN[q])
                F = np.eye(3) + ue.T @ dNdX
                material.stress(F, moduli[0][e], moduli[1][e], moduli[2][e], P)
                sig = P @ F.T / np.linalg.det(F)
                sd = sig - np.trace(sig) / 3 * np.eye(3)
                vsum[J[t, q], I[t, q]] += np.sqrt(1.5 * np.sum(sd * sd))
    w = wsum / cnt
    vm = vsum / cnt if vsum is not None else None
    x = np.linspace(0.0, mesh.Lx, NX)
    y = np.linspace(0.0, mesh.Ly, NY)
    if periodic:
        x, y, w = x[:-1], y[:-1], w[:-1, :-1]
        vm = vm[:-1, :-1] if vm is not None else None
    return x, y, w, vm


def write_vtu(path: str | Path, mesh: Mesh, u_full: np.ndarray) -> None:
    """Reference mesh with point data 'u' and cell data 'layer' (meshio; VTK node order = ours)."""
    import meshio

    cells = [(mesh.element_type.vtk_cell, mesh.conn.astype(np.int64))]
    mm = meshio.Mesh(mesh.X, cells, point_data={"u": u_full},
                     cell_data={"layer": [mesh.layer.astype(np.int32)]})
    tmp = Path(path).with_name(f".{Path(path).name}.tmp{os.getpid()}.vtu")
    meshio.write(str(tmp), mm, file_format="vtu")
    os.replace(tmp, path)
