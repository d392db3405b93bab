"""Pieces shared by the FE solver benchmarks of this folder (not a benchmark itself).

- :func:`scene_tangent`: the FE model of the default scene with overrides, built as a run builds
  it, and its tangent at a fraction of the exact onset (the homogeneous state: SPD below 1).
- :func:`write_table_md`: the markdown report of a list of rows (title, command, note, table).
"""

from __future__ import annotations

from pathlib import Path

from wrinkletk.fe.bcs import apply_dirichlet, fixed_mask
from wrinkletk.fe.model import FEModel
from wrinkletk.fe.output import atomic_write_text
from wrinkletk.scene import Scene


def scene_tangent(overrides, factor: float = 0.9):
    """(model, tangent with identity constrained rows, constrained mask) of the default scene with
    ``overrides`` at ``factor`` x eps_c (the exact homogeneous state)."""
    m = FEModel(Scene.default().with_overrides(list(overrides)), progress=lambda s: None)
    m.build()
    lp = m.load(factor * m.onset.eps_c)
    m.asm.set_layers(**lp.layer)
    m.asm.assemble(lp.u_hom, tangent=True)
    A = m.asm.matrix()
    fixed = fixed_mask(m.asm.n_dof, m.fixed)
    apply_dirichlet(m.asm.indptr, m.asm.indices, m.asm.data, fixed)
    return m, A, fixed


def write_table_md(path: Path, title: str, command: str, note: str, rows: list[dict]) -> None:
    """``# title``, the command, a note and the rows as one table (columns: the first row's keys)."""
    keys = list(rows[0])
    md = [f"# {title}", "", f"Command: `{command}`", "", note, "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r.get(k, "")) for k in keys) + " |" for r in rows]
    atomic_write_text(path, "\n".join(md) + "\n")
