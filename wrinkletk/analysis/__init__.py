"""wrinkletk.analysis: wavelength, lattice sites, Voronoi defects, order, pattern class.

One entry point for every snapshot of either model::

    from wrinkletk.analysis import analyze, load_field
    a = analyze(w, x, y, periodic=True, polarity="auto", field="height")
    a.pattern, a.wavelength, a.counts, a.defects, a.psi6, a.to_dict()

Modules, one job each: field (npz contract, grid checks), spectrum (power spectrum,
wavelength, peaks), peaks (lattice sites), voronoi (periodic/bounded neighbours), defects
(counts, clusters), order (psi_k, stripe order, Euler characteristic), classify (pattern
label), core (analyze), plot (defect map, counts histogram), synthetic (test fields),
triad (cell shape of a 2-cell hexagon-commensurate box from its triad amplitudes).
"""

from .core import Analysis, analyze, analyze_file
from .field import Field, Grid, check_grid, load_field, save_field
from .triad import triad_cell

__all__ = ["Analysis", "analyze", "analyze_file", "Field", "Grid", "check_grid", "load_field",
           "save_field", "triad_cell"]
