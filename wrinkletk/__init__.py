"""wrinkletk: wrinkle patterns of stiff films bonded on soft substrates.

Lengths are in units of the film thickness h, stresses in units of the
substrate shear modulus mu_s (docs/physics.md, "Conventions and units").  Main modules
(all parts and the data path: docs/architecture.md, "Data path"):

- :mod:`wrinkletk.scene`     scene files (TOML), defaults, validation
- :mod:`wrinkletk.material`  neo-Hookean energy, stress, tangent (Numba kernels)
- :mod:`wrinkletk.theory`    homogeneous confined state and exact onset of wrinkling
- :mod:`wrinkletk.reduced`   the spectral reduced model
- :mod:`wrinkletk.fe`        the 3D finite-element model
- :mod:`wrinkletk.analysis`  pattern analysis of the top-surface fields
"""

__version__ = "0.1.0"
