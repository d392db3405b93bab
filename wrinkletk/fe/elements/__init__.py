"""Finite elements as extension points: one :class:`Element` subclass per file, found by name.

- :mod:`.base`: the contract (:class:`Element`, its docstring lists what an element provides:
  shape functions, quadrature rules, node layout on the mesh lattice, top-face evaluation,
  VTK cell name, coarse prolongation for the p-multigrid, default iterative solver, memory
  figures), the registry (:func:`register`, :func:`get`, :func:`element_rule`) and
  :class:`ElementRule`;
- :mod:`.hex20` (serendipity, C3D20 / C3D20R), :mod:`.hex8` (trilinear, full or F-bar):
  the elements;
- :mod:`.kernels`: the Numba energy / residual / tangent kernels, generic over the rule's
  shape-function tables.

Adding an element: a new module in this package with a registered :class:`Element` subclass;
every module of the package is imported (and so registered) here (docs/architecture.md, "How to
add an element / a linear solver / a load path / a classifier").
"""

import importlib
import pkgutil

from . import hex20, hex8  # noqa: F401  (registration, in this order: hex20 is the default element)
from .base import (Element, ElementRule, by_nodes, element_rule, gauss_legendre_3d, get, names, pmg_names,
                   register, rule_element, rule_names, scene_rule)
from .hex8 import HEX8_OFFSETS, HEX8_REF, Hex8, shape_hex8
from .hex20 import HEX20_OFFSETS, HEX20_REF, Hex20, corner_prolongation, shape_hex20
from .kernels import element_energy, element_kernel, gradients

for _module in pkgutil.iter_modules(__path__):  # any further element module registers itself on import
    if _module.name not in ("base", "kernels", "hex20", "hex8"):
        importlib.import_module(f"{__name__}.{_module.name}")

RULES = rule_names()

__all__ = ["Element", "ElementRule", "HEX8_OFFSETS", "HEX8_REF", "HEX20_OFFSETS", "HEX20_REF", "Hex8", "Hex20",
           "RULES", "by_nodes", "corner_prolongation", "element_energy", "element_kernel", "element_rule",
           "gauss_legendre_3d", "get", "gradients", "names", "pmg_names", "register", "rule_element",
           "rule_names", "scene_rule", "shape_hex8", "shape_hex20"]
