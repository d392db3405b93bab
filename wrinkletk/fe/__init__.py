"""wrinkletk.fe: the 3D finite-strain neo-Hookean finite-element model (docs/physics.md, 'FE model';
its parts and extension points: docs/architecture.md)."""
