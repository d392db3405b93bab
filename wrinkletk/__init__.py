"""wrinkletk: wrinkle patterns of stiff films bonded on soft substrates.

Lengths are in units of the film thickness h, stresses in units of the
substrate shear modulus mu_s (PHYSICS.md).  Modules:

- :mod:`wrinkletk.scene`     scene files (TOML), defaults, validation
- :mod:`wrinkletk.material`  neo-Hookean energy, stress, tangent (Numba kernels)
- :mod:`wrinkletk.theory`    homogeneous confined state and exact onset of wrinkling
"""

__version__ = "0.1.0"
