"""wrinkletk.reduced: the spectral Foppl-von Karman film on a Fourier-space substrate (docs/physics.md,
'Reduced model'; the data path: docs/architecture.md)."""
