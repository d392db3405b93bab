"""The element contract, the registry of elements and their quadrature rules.

An *element* (one :class:`Element` subclass per file, registered with :func:`register`) is a
node layout on the structured lattice of :mod:`wrinkletk.fe.mesh` plus its shape functions;
a *rule* (``ElementRule``, from :func:`element_rule`) is one of the element's formulations:
a tensor Gauss rule and whether the volumetric energy uses mean dilatation.  The numerical
kernels (:mod:`.kernels`) only see the tables of a rule, so they are shared by all elements
(docs/architecture.md, "Extension points").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError


def gauss_legendre_3d(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor-product Gauss-Legendre rule with n points per direction: (points (n^3, 3), weights)."""
    x, w = np.polynomial.legendre.leggauss(n)
    Z, Y, X = np.meshgrid(x, x, x, indexing="ij")
    WZ, WY, WX = np.meshgrid(w, w, w, indexing="ij")
    pts = np.stack((X.ravel(), Y.ravel(), Z.ravel()), axis=1)
    return pts, (WX * WY * WZ).ravel()


class Element:
    """Contract of an element type.  A subclass sets the class attributes and implements
    :meth:`shape`; the other methods have defaults for an element whose nodes are the corners
    of its lattice cell (``lattice_step`` 1, e.g. hex8) and are overridden otherwise.

    Attributes
    ----------
    name : str
        The element's name: ``Mesh.element`` and the scene key ``fe.element``.
    npe : int
        Nodes per element.
    lattice_step : int
        m: an element spans m x m x m cells of the node lattice, whose points are the candidate
        nodes (1: the corner lattice; 2: the doubled lattice of a quadratic element).
    offsets : ndarray (npe, 3) int64
        Local node a -> lattice offset (0..m per axis) from the element's lowest corner, in the
        VTK node order (the order of ``Mesh.conn``).  Reference coordinates: 2 offset / m - 1.
    vtk_cell : str
        meshio cell type of the VTU output ("hexahedron", "hexahedron20").
    rules : dict[str, tuple[int, bool]]
        Rule name -> (Gauss points per axis, mean dilatation) of the formulations offered.
    scene_rule : str
        The rule that ``fe.element = name`` selects in a scene.
    iterative_solver : str
        Linear solver kind of ``fe.solver = "auto"`` above the direct-solver size ("pmg", "amg").
    supports_pmg : bool
        Whether :meth:`coarse_prolongation` exists (``fe.solver = "pmg"`` allowed).
    blocks_per_node : int
        3x3 blocks per block row of the tangent on a box mesh (memory model, fe/model.py), where
        :meth:`block_count` has no exact count.
    bench_elements : int
        Default mesh size of ``bench assembly`` (about equal time per element type).

    Methods: :meth:`shape` (N, dN/dxi at reference points), :meth:`is_node` and
    :meth:`lattice_levels` (the node layout), :meth:`node_count`, :meth:`top_face` (surface
    evaluation), :meth:`straighten_edges` (node placement after the corners moved),
    :meth:`coarse_prolongation` and :meth:`coarse_node_count` (p-multigrid).
    """

    name: str = ""
    npe: int = 0
    lattice_step: int = 1
    offsets: np.ndarray = np.zeros((0, 3), np.int64)
    vtk_cell: str = ""
    rules: dict = {}
    scene_rule: str = ""
    iterative_solver: str = "amg"
    supports_pmg: bool = False
    blocks_per_node: int = 0
    bench_elements: int = 5000

    @property
    def reference_nodes(self) -> np.ndarray:
        """(npe, 3) reference coordinates of the nodes in [-1, 1]^3."""
        return (2.0 / self.lattice_step) * self.offsets - 1.0

    def shape(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N (npts, npe) and dN/dxi (npts, npe, 3) at reference points xi (npts, 3)."""
        raise NotImplementedError

    def is_node(self, I: np.ndarray, J: np.ndarray, K: np.ndarray) -> np.ndarray:
        """Mask of the lattice points (integer indices I, J, K) that are nodes; default: all."""
        return np.ones(np.shape(I), dtype=bool)

    def lattice_levels(self, levels: np.ndarray) -> np.ndarray:
        """Coordinates of the lattice planes along one axis from the element interfaces
        ``levels`` (n + 1,): (m n + 1,).  Default (m = 1): the interfaces themselves."""
        return np.asarray(levels)

    def node_count(self, nx: int, ny: int, nz: int, periodic: bool = False) -> int:
        """Nodes of a structured mesh of nx x ny x nz elements (without building it); ``periodic``
        (in x and y): its unknown nodes, the images on x = Lx and y = Ly sharing their node's."""
        px, py = (nx, ny) if periodic else (nx + 1, ny + 1)
        return px * py * (nz + 1)

    def block_count(self, nx: int, ny: int, nz: int, periodic: bool = False) -> int:
        """3x3 blocks of the tangent's pattern on a structured mesh of nx x ny x nz elements (pairs of
        nodes that share an element; ``periodic``: on the unknown nodes, as :meth:`node_count`).
        Default: ``blocks_per_node`` x :meth:`node_count` (an estimate)."""
        return self.blocks_per_node * self.node_count(nx, ny, nz, periodic)

    def top_face(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points of the top face (xi_3 = +1) on which surface fields are evaluated: their
        in-plane lattice offsets (nf, 2) (0..m, the x offset fastest), and N (nf, npe), dN (nf, npe, 3)
        there.  Default: every point of the face's lattice, xi = 2 offset / m - 1."""
        m = self.lattice_step
        offs = np.array([(i, j) for j in range(m + 1) for i in range(m + 1)])
        xi = np.array([(2.0 * i / m - 1.0, 2.0 * j / m - 1.0, 1.0) for i, j in offs])
        N, dN = self.shape(xi)
        return offs, N, dN

    def straighten_edges(self, mesh) -> None:
        """Re-place the nodes that are not corners after the corners of ``mesh`` moved (in place),
        so that the geometry stays that of straight-edged cells.  Default: nothing to do."""

    def coarse_node_count(self, nx: int, ny: int, nz: int, periodic: bool = False) -> int | None:
        """Nodes of the coarse level of :meth:`coarse_prolongation` (memory model; ``periodic``: on
        the unknown nodes of a box periodic in x and y, as :meth:`node_count`); None: no pmg."""
        return None

    def coarse_prolongation(self, mesh, node_map=None):
        """Scalar prolongation to the coarse element for the p-multigrid on the unknown nodes
        (``node_map``: mesh node -> unknown node, default the identity).  Returns (P (n_fine,
        n_coarse) CSR, the fine unknown node of every coarse node (n_coarse,), coarse node
        coordinates (n_coarse, 3)).  Default: InputError (no p-multigrid for this element)."""
        raise InputError(f"fe.solver = 'pmg' with fe.element = {self.name!r}: p-multigrid needs "
                         f"{', '.join(map(repr, pmg_names()))} (use {self.iterative_solver!r} for {self.name})")


@dataclass(frozen=True)
class ElementRule:
    """An element formulation: shape-function values/derivatives at its Gauss points.

    N (nq, npe), dN (nq, npe, 3) derivatives w.r.t. the reference coordinates,
    w (nq,) Gauss weights, mean_dilatation (hex8fbar), mesh_element (the :class:`Element` name).
    """

    name: str
    mesh_element: str
    N: np.ndarray
    dN: np.ndarray
    w: np.ndarray
    points: np.ndarray
    mean_dilatation: bool

    @property
    def npe(self) -> int:
        return self.N.shape[1]

    @property
    def nq(self) -> int:
        return self.N.shape[0]

    @property
    def element(self) -> Element:
        return get(self.mesh_element)


_ELEMENTS: dict[str, Element] = {}


def register(cls: type[Element]) -> type[Element]:
    """Class decorator: add an :class:`Element` subclass (one instance) to the registry."""
    el = cls()
    if not el.name or el.name in _ELEMENTS:
        raise ValueError(f"element name {el.name!r}: empty or registered twice")
    if el.offsets.shape != (el.npe, 3) or not el.rules or el.scene_rule not in el.rules:
        raise ValueError(f"element {el.name!r}: offsets (npe, 3), rules and scene_rule among them are required")
    taken = set(rule_names())
    if taken & set(el.rules):
        raise ValueError(f"element {el.name!r}: rule names {sorted(taken & set(el.rules))} already registered")
    _ELEMENTS[el.name] = el
    return cls


def names() -> tuple[str, ...]:
    """Registered element names, in registration order."""
    return tuple(_ELEMENTS)


def get(name: str) -> Element:
    """The registered element ``name``; InputError otherwise."""
    try:
        return _ELEMENTS[name]
    except (KeyError, TypeError):
        raise InputError(f"fe.element = {name!r}: must be one of {', '.join(map(repr, names()))}") from None


def by_nodes(npe: int) -> Element:
    """The registered element with npe nodes (the memory model is parameterised by npe)."""
    for el in _ELEMENTS.values():
        if el.npe == npe:
            return el
    raise ValueError(f"no registered element with {npe} nodes")


def pmg_names() -> tuple[str, ...]:
    """Elements that support the p-multigrid (``fe.solver = "pmg"``)."""
    return tuple(n for n, el in _ELEMENTS.items() if el.supports_pmg)


def rule_names() -> tuple[str, ...]:
    """Every registered rule name (elements in registration order, each element's rules in its order)."""
    return tuple(r for el in _ELEMENTS.values() for r in el.rules)


def rule_element(name: str) -> Element:
    """The element that offers rule ``name``; InputError if none does."""
    for el in _ELEMENTS.values():
        if name in el.rules:
            return el
    raise InputError(f"element = {name!r}: must be one of {', '.join(rule_names())}")


def element_rule(name: str) -> ElementRule:
    """The rule ``name`` (e.g. "hex20": 27 points = C3D20, "hex20r": 8, "hex8": 8, "hex8fbar": 8 with
    mean dilatation): Gauss points and weights, shape functions and derivatives there."""
    el = rule_element(name)
    n, mean_dil = el.rules[name]
    pts, w = gauss_legendre_3d(n)
    N, dN = el.shape(pts)
    return ElementRule(name=name, mesh_element=el.name, N=np.ascontiguousarray(N), dN=np.ascontiguousarray(dN),
                       w=np.ascontiguousarray(w), points=pts, mean_dilatation=bool(mean_dil))


def scene_rule(fe_element: str) -> ElementRule:
    """Rule for the scene key ``fe.element`` (the element's ``scene_rule``; a rule name passes through)."""
    el = _ELEMENTS.get(fe_element)
    return element_rule(el.scene_rule if el is not None else fe_element)
