"""Hex8/Hex20 shape functions, Gauss rules, patch tests and the element kernel's derivatives."""

import numpy as np
import pytest

from wrinkletk import material
from wrinkletk.errors import InputError
from wrinkletk.fe import elements as el
from wrinkletk.fe import mesh as fm

RULES = el.RULES
FILM = material.layer_constants(10.0, 200.0, 0.06)  # (mu, K, g) of a film at eps_p = 0.06


def ref_nodes(name):
    return el.HEX20_REF if name.startswith("hex20") else el.HEX8_REF


def distorted_element(name, rng, amp=0.12):
    """A rotated, stretched element with perturbed corners (and curved edges for hex20)."""
    r = ref_nodes(name)
    A = np.array([[1.3, 0.2, 0.1], [-0.1, 0.8, 0.15], [0.05, -0.2, 0.6]])
    X = r @ A.T + 0.3
    X[:8] += amp * rng.uniform(-1, 1, (8, 3))
    if X.shape[0] == 20:
        # mid-edge nodes at the midpoints of the perturbed corners, then moved off them
        edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
        for n, (a, b) in enumerate(edges):
            X[8 + n] = 0.5 * (X[a] + X[b]) + 0.3 * amp * rng.uniform(-1, 1, 3)
    return X


def point_data(rule, Xe, ue):
    nq, npe = rule.nq, rule.npe
    F = np.empty((nq, 3, 3))
    dNdX = np.empty((nq, npe, 3))
    wdet = np.empty(nq)
    el.gradients(Xe, rule.dN, F, ue, dNdX, wdet, rule.w)
    return F, dNdX, wdet


@pytest.mark.parametrize("shape,npe", [(el.shape_hex8, 8), (el.shape_hex20, 20)])
def test_shape_functions(shape, npe):
    rng = np.random.default_rng(0)
    xi = rng.uniform(-1, 1, (50, 3))
    N, dN = shape(xi)
    assert N.shape == (50, npe) and dN.shape == (50, npe, 3)
    assert np.allclose(N.sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(dN.sum(axis=1), 0.0, atol=1e-14)
    # Kronecker property at the nodes
    Nn, _ = shape(el.HEX8_REF if npe == 8 else el.HEX20_REF)
    assert np.allclose(Nn, np.eye(npe), atol=1e-15)
    # derivatives against central differences
    h = 1e-6
    for d in range(3):
        e = np.zeros(3); e[d] = h
        fd = (shape(xi + e)[0] - shape(xi - e)[0]) / (2 * h)
        assert np.max(np.abs(fd - dN[..., d])) < 1e-9
    # the element reproduces quadratic (hex20) / bilinear (hex8) fields of the reference coordinates
    nodes = el.HEX8_REF if npe == 8 else el.HEX20_REF
    f = (lambda p: 1 + p[:, 0] - 2 * p[:, 1] + 0.5 * p[:, 0] * p[:, 1] * p[:, 2]) if npe == 8 else \
        (lambda p: 1 + p[:, 0] ** 2 - p[:, 1] * p[:, 2] + 0.3 * p[:, 2] ** 2 * p[:, 0])
    assert np.allclose(N @ f(nodes), f(xi), atol=1e-14)


@pytest.mark.parametrize("n", [2, 3])
def test_gauss_rule_exact_to_degree_2n_minus_1(n):
    pts, w = el.gauss_legendre_3d(n)
    assert pts.shape == (n ** 3, 3) and np.isclose(w.sum(), 8.0, rtol=1e-15)
    p = 2 * n - 2  # even degree <= 2n - 1, exact
    got = np.sum(w * pts[:, 0] ** p * pts[:, 1] ** 2 * pts[:, 2] ** (2 * n - 2))
    exact = (2 / (p + 1)) * (2 / 3) * (2 / (2 * n - 1))
    assert np.isclose(got, exact, rtol=1e-14)
    # and not exact one even degree higher (the rule could fail)
    got2 = np.sum(w * pts[:, 0] ** (2 * n))
    assert not np.isclose(got2, 4 / (2 * n + 1), rtol=1e-6)


@pytest.mark.parametrize("name", RULES)
def test_affine_field_reproduced_on_distorted_element(name):
    rng = np.random.default_rng(1)
    rule = el.element_rule(name)
    Xe = distorted_element(name, rng)
    H = np.array([[0.1, -0.3, 0.05], [0.2, -0.15, 0.1], [-0.05, 0.25, 0.3]])
    ue = Xe @ H.T + np.array([0.3, -1.0, 2.0])
    F, dNdX, wdet = point_data(rule, Xe, ue)
    assert np.all(wdet > 0)
    assert np.max(np.abs(F - (np.eye(3) + H))) < 1e-13
    # gradients of the coordinates themselves are the identity
    assert np.allclose(np.einsum("qaJ,ai->qiJ", dNdX, Xe), np.eye(3), atol=1e-13)


@pytest.mark.parametrize("name", RULES)
def test_volume_is_exact(name):
    rule = el.element_rule(name)
    A = np.array([[1.3, 0.2, 0.1], [-0.1, 0.8, 0.15], [0.05, -0.2, 0.6]])
    Xe = ref_nodes(name) @ A.T
    _, _, wdet = point_data(rule, Xe, np.zeros_like(Xe))
    assert np.isclose(wdet.sum(), 8 * np.linalg.det(A), rtol=1e-14)
    if name.startswith("hex8"):
        # trilinear map: det J is of degree <= 2 per coordinate, 2x2x2 points are exact
        rng = np.random.default_rng(5)
        Xd = distorted_element(name, rng)
        _, _, w8 = point_data(rule, Xd, np.zeros_like(Xd))
        pts, w = el.gauss_legendre_3d(5)
        N, dN = el.shape_hex8(pts)
        Jm = np.einsum("ai,qaj->qij", Xd, dN)
        assert np.isclose(w8.sum(), np.sum(w * np.linalg.det(Jm)), rtol=1e-13)


def patch(name, rng):
    """2x2x2 patch of the box [0,2]x[0,1.5]x[-1,1], interior nodes moved at random."""
    m = fm.box_mesh(2.0, 1.5, 1.0, 2, 2, element=el.element_rule(name).mesh_element, film_layers=1,
                    grading=1.0, max_aspect=10.0)
    assert m.shape == (2, 2, 2)
    on_bnd = np.zeros(m.n_nodes, bool)
    for s in ("xmin", "xmax", "ymin", "ymax", "bottom", "top"):
        on_bnd[m.sets[s]] = True
    inner = ~on_bnd
    m.X[inner] += 0.15 * rng.uniform(-1, 1, (inner.sum(), 3))
    return m, inner


def assemble_python(m, rule, u, mu, K, g):
    R = np.zeros((m.n_nodes, 3))
    npe = rule.npe
    Re = np.empty((npe, 3))
    Ke = np.empty((npe, npe, 3, 3))
    for conn in m.conn:
        el.element_kernel(m.X[conn], u[conn], rule.dN, rule.w, mu, K, g, rule.mean_dilatation, False, Re, Ke)
        R[conn] += Re
    return R


@pytest.mark.parametrize("name", RULES)
def test_patch_test_uniform_stress_on_distorted_patch(name):
    """Affine u = H X with a nonlinear material: interior forces vanish, face forces = P N area."""
    rng = np.random.default_rng(2)
    rule = el.element_rule(name)
    m, inner = patch(name, rng)
    H = np.array([[0.08, -0.1, 0.02], [0.05, -0.12, 0.04], [-0.03, 0.07, 0.15]])
    u = m.X @ H.T
    mu, K, g = FILM
    R = assemble_python(m, rule, u, mu, K, g)
    P, _ = material.tangent(np.eye(3) + H, mu, K, g)
    scale = np.abs(P).max() * 1.0  # forces ~ |P| x face area of one element
    assert np.abs(R[inner]).max() < 1e-12 * scale
    assert np.abs(R.sum(axis=0)).max() < 1e-12 * scale
    # net force on the x = Lx face = P N dA = P[:, 0] * Ly * (depth + h)
    xmax = m.sets["xmax"]
    assert np.allclose(R[xmax].sum(axis=0), P[:, 0] * 1.5 * 2.0, rtol=1e-12, atol=1e-12 * scale)


@pytest.mark.parametrize("name", RULES)
@pytest.mark.parametrize("params", [FILM, (1.0, 20.0, 1.0)])
def test_element_kernel_derivatives(name, params):
    """Residual = dE/du and tangent = dR/du by central differences along random directions."""
    rng = np.random.default_rng(3)
    rule = el.element_rule(name)
    mu, K, g = params
    Xe = distorted_element(name, rng)
    ue = 0.08 * rng.standard_normal(Xe.shape)
    npe = rule.npe
    Re = np.empty((npe, 3)); Ke = np.empty((npe, npe, 3, 3))
    E = el.element_kernel(Xe, ue, rule.dN, rule.w, mu, K, g, rule.mean_dilatation, True, Re, Ke)
    assert np.isclose(E, el.element_energy(Xe, ue, rule.dN, rule.w, mu, K, g, rule.mean_dilatation), rtol=1e-13)
    Km = Ke.transpose(0, 2, 1, 3).reshape(3 * npe, 3 * npe)
    Ronly = np.empty_like(Re)
    E2 = el.element_kernel(Xe, ue, rule.dN, rule.w, mu, K, g, rule.mean_dilatation, False, Ronly, Ke[:1, :1])
    assert E2 == E and np.array_equal(Ronly, Re)
    assert np.abs(Km - Km.T).max() <= 1e-13 * np.abs(Km).max()
    R2 = np.empty_like(Re); K2 = np.empty_like(Ke)
    for _ in range(3):
        d = rng.standard_normal(Xe.shape)
        h = 1e-6
        Ep = el.element_energy(Xe, ue + h * d, rule.dN, rule.w, mu, K, g, rule.mean_dilatation)
        Em = el.element_energy(Xe, ue - h * d, rule.dN, rule.w, mu, K, g, rule.mean_dilatation)
        dE = (Ep - Em) / (2 * h)
        assert abs(dE - np.sum(Re * d)) <= 1e-7 * np.abs(Re).sum() * np.abs(d).max()
        el.element_kernel(Xe, ue + h * d, rule.dN, rule.w, mu, K, g, rule.mean_dilatation, True, R2, K2)
        Rp = R2.copy()
        el.element_kernel(Xe, ue - h * d, rule.dN, rule.w, mu, K, g, rule.mean_dilatation, True, R2, K2)
        dR = (Rp - R2).ravel() / (2 * h)
        Kd = Km @ d.ravel()
        assert np.linalg.norm(dR - Kd) <= 1e-7 * np.linalg.norm(Kd)


def test_mean_dilatation_equals_standard_for_homogeneous_deformation():
    rng = np.random.default_rng(4)
    full, fbar = el.element_rule("hex8"), el.element_rule("hex8fbar")
    Xe = distorted_element("hex8", rng)
    H = np.array([[0.05, 0.1, 0.0], [0.0, -0.1, 0.02], [0.03, 0.0, 0.2]])
    ue = Xe @ H.T
    mu, K, g = FILM
    out = []
    for rule in (full, fbar):
        Re = np.empty((8, 3)); Ke = np.empty((8, 8, 3, 3))
        E = el.element_kernel(Xe, ue, rule.dN, rule.w, mu, K, g, rule.mean_dilatation, True, Re, Ke)
        out.append((E, Re.copy()))
    assert np.isclose(out[0][0], out[1][0], rtol=1e-13)
    assert np.allclose(out[0][1], out[1][1], rtol=0, atol=1e-12 * np.abs(out[0][1]).max())
    # and differs for a non-homogeneous one (the F-bar treatment is active)
    ue2 = ue + 0.05 * rng.standard_normal(ue.shape)
    E1 = el.element_energy(Xe, ue2, full.dN, full.w, mu, K, g, False)
    E2 = el.element_energy(Xe, ue2, fbar.dN, fbar.w, mu, K, g, True)
    assert E2 < E1  # volumetric energy of the mean J is below the mean of the convex U(J)


@pytest.mark.parametrize("name", RULES)
def test_rigid_rotation_is_stress_free(name):
    rng = np.random.default_rng(6)
    rule = el.element_rule(name)
    Xe = distorted_element(name, rng)
    c, s = np.cos(0.7), np.sin(0.7)
    Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    ue = Xe @ Q.T - Xe + 1.0
    Re = np.empty((rule.npe, 3)); Ke = np.empty((rule.npe, rule.npe, 3, 3))
    E = el.element_kernel(Xe, ue, rule.dN, rule.w, 1.0, 20.0, 1.0, rule.mean_dilatation, True, Re, Ke)
    assert abs(E) < 1e-13 and np.abs(Re).max() < 1e-12


# ------------------------------------------------------------------ the element registry and its contract
@pytest.mark.parametrize("name", el.names())
def test_registered_element_meets_the_contract(name):
    """What every registered element must provide (wrinkletk.fe.elements.Element), checked on its own tables."""
    e = el.get(name)
    assert e.name == name and el.get(name) is e and el.by_nodes(e.npe) is e
    m_ = e.lattice_step
    assert e.offsets.shape == (e.npe, 3) and e.offsets.min() == 0 and e.offsets.max() == m_
    assert np.unique(e.offsets, axis=0).shape[0] == e.npe and e.is_node(*e.offsets.T).all()
    N, _ = e.shape(e.reference_nodes)
    assert np.allclose(N, np.eye(e.npe), atol=1e-14)  # nodal basis at the reference nodes
    # rules: the element's shape functions at its Gauss points; the scene rule is one of them
    assert el.scene_rule(name).name == e.scene_rule and e.scene_rule in e.rules
    for r in e.rules:
        rule = el.element_rule(r)
        assert rule.element is e and rule.npe == e.npe and np.isclose(rule.w.sum(), 8.0, rtol=1e-14)
    # node layout: the mesh keeps the lattice points is_node says, node_count counts them
    mesh = fm.box_mesh(3.0, 2.0, 2.0, 3, 2, element=name, film_layers=2, grading=1.5)
    assert mesh.element_type is e and mesh.n_nodes == e.node_count(*mesh.shape)
    from wrinkletk.fe.bcs import periodic_node_map

    node_map = periodic_node_map(mesh)  # a box periodic in x and y: the unknown nodes
    assert int(node_map.max()) + 1 == np.unique(node_map).size == e.node_count(*mesh.shape, periodic=True)
    lev = np.array([-2.0, -0.5, 0.0, 1.0])
    assert np.array_equal(e.lattice_levels(lev)[::m_], lev) and e.lattice_levels(lev).size == 3 * m_ + 1
    # top face: points on xi_3 = +1 interpolate a field linear in the reference coordinates exactly
    offs, Nf, dNf = e.top_face()
    assert offs.min() == 0 and offs.max() == m_ and Nf.shape == (offs.shape[0], e.npe)
    f = e.reference_nodes @ np.array([0.3, -0.2, 0.7]) + 1.0
    xi = np.column_stack((2.0 * offs / m_ - 1.0, np.ones(len(offs))))
    assert np.allclose(Nf @ f, xi @ np.array([0.3, -0.2, 0.7]) + 1.0, atol=1e-14)
    # VTK cell with npe nodes; solver defaults consistent with the p-multigrid support
    import meshio

    assert meshio._common.num_nodes_per_cell[e.vtk_cell] == e.npe
    assert e.iterative_solver in ("pmg", "amg") and (e.iterative_solver != "pmg" or e.supports_pmg)
    # memory model: blocks per node of the tangent pattern approach blocks_per_node from below
    from wrinkletk.fe.assembly import build_pattern

    big = fm.box_mesh(8.0, 8.0, 8.0, 8, 8, element=name, film_layers=1, grading=1.0, max_aspect=10.0)
    bpn = build_pattern(big.conn, big.n_nodes)[1].size / big.n_nodes
    assert 0.75 * e.blocks_per_node <= bpn <= 1.05 * e.blocks_per_node
    # p-multigrid: the coarse prolongation reproduces constants, or the element refuses pmg
    if e.supports_pmg:
        P, coarse, Xc = e.coarse_prolongation(mesh)
        assert P.shape == (mesh.n_nodes, coarse.size) and np.allclose(P @ np.ones(coarse.size), 1.0)
        assert coarse.size == e.coarse_node_count(*mesh.shape) and np.array_equal(Xc, mesh.X[coarse])
        _, coarse_p, _ = e.coarse_prolongation(mesh, node_map)
        assert coarse_p.size == e.coarse_node_count(*mesh.shape, periodic=True)
    else:
        with pytest.raises(InputError, match="pmg"):
            e.coarse_prolongation(mesh)


def test_registry_lookups_and_refusals():
    assert el.names()[:2] == ("hex20", "hex8") and el.RULES[:4] == ("hex20", "hex20r", "hex8", "hex8fbar")
    assert "hex20" in el.pmg_names() and el.scene_rule("hex8").name == "hex8fbar"
    with pytest.raises(InputError, match="fe.element = 'tet4': must be one of 'hex20', 'hex8'"):
        el.get("tet4")
    with pytest.raises(InputError, match="hex8fbar"):
        el.element_rule("tet4")

    class Twin(el.Hex8):
        name = "hex8"

    with pytest.raises(ValueError, match="registered twice"):
        el.register(Twin)
    assert el.get("hex8").__class__ is el.Hex8


def test_every_element_module_of_the_package_is_registered():
    """Adding an element is one new module in wrinkletk/fe/elements/: the package imports every module
    (so its @register runs); every module but the contract and the kernels holds a registered element."""
    import pkgutil

    from wrinkletk.fe import elements as el

    modules = {m.name for m in pkgutil.iter_modules(el.__path__)} - {"base", "kernels"}
    holders = {type(el.get(n)).__module__.rsplit(".", 1)[1] for n in el.names()}
    assert modules == holders


def test_the_scene_offers_exactly_the_registered_elements():
    """scene.py's fe.element choices (checked before any work) are the registry's names."""
    from wrinkletk.fe import elements as el
    from wrinkletk.scene import SCHEMA

    assert tuple(SCHEMA["fe"][1]["element"].choices) == el.names()
