"""FE warm start from a reduced result (wrinkletk.fe.warmstart): mapping, decay, BCs, snapshot choice."""

import json

import numpy as np
import pytest

from wrinkletk import material
from wrinkletk.errors import InputError
from wrinkletk.fe import bcs
from wrinkletk.fe import mesh as fm
from wrinkletk.fe import warmstart as ws

L = 12.0


def grid(n, Lb=L):
    x = np.arange(n) * Lb / n
    return x, x.copy()


def one_mode(n, mx, my, amp=0.3, phase=0.4):
    x, y = grid(n)
    X, Y = np.meshgrid(x, y)
    return amp * np.cos(2 * np.pi * (mx * X + my * Y) / L + phase)


@pytest.mark.parametrize("element", ["hex8", "hex20"])
def test_single_mode_reproduced_on_the_top_surface(element):
    """Periodic box: the top-surface u_z of the mapped field is the mode itself at every top node
    (trigonometric interpolation of a band-limited field: round-off), also off the reduced grid."""
    m = fm.box_mesh(L, L, 8.0, 7, 5, element=element, periodic=(0, 1))  # 7 x 5 columns: nodes off the 16^2 grid
    w = one_mode(16, 1, 2)
    u = ws.mapped_displacement(m, w, 20.0, periodic=True)
    top = m.sets["top"]
    X, Y = m.X[top, 0], m.X[top, 1]
    exact = 0.3 * np.cos(2 * np.pi * (1 * X + 2 * Y) / L + 0.4)
    assert np.abs(u[top, 2] - exact).max() < 1e-12
    # the in-plane film displacement on the top is -(h/2) grad w (Kirchhoff)
    k = 2 * np.pi * np.array([1.0, 2.0]) / L
    dw = -0.3 * np.sin(2 * np.pi * (1 * X + 2 * Y) / L + 0.4)
    assert np.allclose(u[top, 0], -0.5 * k[0] * dw, atol=1e-12)
    assert np.allclose(u[top, 1], -0.5 * k[1] * dw, atol=1e-12)


def test_decay_into_the_substrate_matches_the_formula():
    """u_z = (1 + kappa b Z) e^{kappa Z} w, u_a = i k_a (h/2 + b Z) e^{kappa Z} w, b = (kappa h/2 - 1)/(3 - 4 nu)."""
    m = fm.box_mesh(L, L, 10.0, 8, 8, element="hex8", periodic=(0, 1))
    amp = 0.2
    w = one_mode(16, 1, 0, amp=amp, phase=0.0)  # amp cos(kappa x)
    u = ws.mapped_displacement(m, w, 20.0, periodic=True)
    nu = material.poisson_ratio(20.0)
    assert np.isclose(nu, (60 - 2) / (2 * 61))
    kap = 2 * np.pi / L
    b = (0.5 * kap - 1.0) / (3 - 4 * nu)
    sub = np.flatnonzero(m.X[:, 2] < -1e-9)
    X, Z = m.X[sub, 0], m.X[sub, 2]
    assert np.allclose(u[sub, 2], amp * (1 + kap * b * Z) * np.exp(kap * Z) * np.cos(kap * X), atol=1e-13)
    assert np.allclose(u[sub, 0], -amp * kap * (0.5 + b * Z) * np.exp(kap * Z) * np.sin(kap * X), atol=1e-13)
    assert np.abs(u[sub, 1]).max() < 1e-13
    # slower than e^{kappa Z} (factor 1 + kappa b Z > 1 below the interface)
    deep = sub[np.argmin(m.X[sub, 2])]
    assert abs(u[deep, 2]) <= amp * (1 + kap * abs(b) * 10.0) * np.exp(-kap * 10.0) + 1e-15


@pytest.mark.parametrize("kappa", [0.3, 0.56, 1.2])
def test_substrate_profile_solves_navier_and_plain_exponential_does_not(kappa):
    """mu (u'' - k^2 u) + (lambda + mu) grad(div u) = 0 for the profile of mode_profiles (mu = 1,
    K = 20, lambda + mu = K + 1/3), checked by finite differences in Z; e^{kappa Z} for all
    components with the same interface values leaves an O(1) residual."""
    K = 20.0
    nu = material.poisson_ratio(K)
    lm = K + 1.0 / 3.0
    Z = np.linspace(-3.0, -0.2, 57)
    dz = 1e-4

    def fields(z, plain=False):
        if plain:
            gz, gt = np.exp(kappa * z), 0.5 * np.exp(kappa * z)
        else:
            gz, gt = ws.mode_profiles(np.array(kappa), float(z), 1.0, nu)
        return 1j * kappa * gt, gz  # u_xi, u_z of the mode e^{i kappa xi}

    def residual(plain):
        out = []
        for z in Z:
            (a0, c0), (ap, cp), (am, cm) = fields(z, plain), fields(z + dz, plain), fields(z - dz, plain)
            a2, c2 = (ap - 2 * a0 + am) / dz**2, (cp - 2 * c0 + cm) / dz**2
            c1 = (cp - cm) / (2 * dz)
            div = 1j * kappa * a0 + c1
            ddiv = 1j * kappa * (ap - am) / (2 * dz) + c2
            r_xi = (a2 - kappa**2 * a0) + lm * 1j * kappa * div
            r_z = (c2 - kappa**2 * c0) + lm * ddiv
            scale = lm * kappa**2 * (abs(a0) + abs(c0))
            out.append(max(abs(r_xi), abs(r_z)) / scale)
        return max(out)

    assert residual(False) < 1e-5
    assert residual(True) > 1e-2


def test_general_interface_values_solve_navier():
    """substrate_mode with arbitrary complex (w0, u0_L, u0_T): Navier residual ~ FD error."""
    K, kappa, dz = 20.0, 0.7, 1e-4
    nu, lm = material.poisson_ratio(K), K + 1.0 / 3.0
    w0, uL0, uT0 = 0.3 - 0.1j, 0.05 + 0.2j, -0.07 + 0.01j
    for z in np.linspace(-2.5, -0.1, 13):
        (cm, am, tm), (c0, a0, t0), (cp, ap, tp) = (ws.substrate_mode(kappa, w0, uL0, uT0, zz, nu)
                                                    for zz in (z - dz, z, z + dz))
        div = 1j * kappa * a0 + (cp - cm) / (2 * dz)
        ddiv = 1j * kappa * (ap - am) / (2 * dz) + (cp - 2 * c0 + cm) / dz**2
        r = [(ap - 2 * a0 + am) / dz**2 - kappa**2 * a0 + lm * 1j * kappa * div,
             (cp - 2 * c0 + cm) / dz**2 - kappa**2 * c0 + lm * ddiv,
             (tp - 2 * t0 + tm) / dz**2 - kappa**2 * t0]
        assert max(abs(v) for v in r) < 1e-5 * lm * kappa**2 * (abs(a0) + abs(c0) + abs(t0))
    c, a, t = ws.substrate_mode(kappa, w0, uL0, uT0, 0.0, nu)
    assert np.allclose([c, a, t], [w0, uL0, uT0])


def test_roller_box_walls_and_grid_values():
    """Roller box (even extension): u_x = 0 on x = 0, Lx and u_y = 0 on y = 0, Ly to round-off for a
    generic field; the top u_z equals w at the reduced grid points that are mesh nodes."""
    rng = np.random.default_rng(1)
    n = 24
    c = np.zeros((n, n), complex)
    c[:5, :5] = rng.standard_normal((5, 5)) + 1j * rng.standard_normal((5, 5))
    w = np.real(np.fft.ifft2(c)) * n
    m = fm.box_mesh(L, L, 6.0, 6, 6, element="hex20")  # top lattice spacing L/12 = 2 grid spacings
    mem = {"mu_ratio": 10.0, "K_over_mu": 20.0, "eps_p": 0.08, "energy_per": "expanded"}
    u = ws.mapped_displacement(m, w, 20.0, periodic=False, membrane=mem)
    s = m.sets
    assert np.abs(u[s["xmin"], 0]).max() < 1e-12 and np.abs(u[s["xmax"], 0]).max() < 1e-12
    assert np.abs(u[s["ymin"], 1]).max() < 1e-12 and np.abs(u[s["ymax"], 1]).max() < 1e-12
    assert np.abs(u[:, 2]).max() > 1e-2
    top = s["top"]
    i = np.rint(m.X[top, 0] / (L / n)).astype(int) % n
    j = np.rint(m.X[top, 1] / (L / n)).astype(int) % n
    assert np.allclose(u[top, 2], w[j, i] - w.mean(), atol=1e-12)


def test_a_mirror_doubled_field_maps_as_the_even_extension_of_its_quarter():
    """A roller box warm-started from the field of its doubled box (even about the walls, as a reduced run
    of the mirror-doubled box gives) maps exactly as the even extension of the quarter field does; the
    symmetry is what load_reduced checks (mirror_asymmetry 0 for the doubled field, O(1) otherwise)."""
    rng = np.random.default_rng(3)
    n = 24
    c = np.zeros((n, n), complex)
    c[:5, :5] = rng.standard_normal((5, 5)) + 1j * rng.standard_normal((5, 5))
    w = np.real(np.fft.ifft2(c)) * n
    wd = ws.even_extension(w)
    assert ws.mirror_asymmetry(wd) < 1e-14 and ws.mirror_asymmetry(w) > 0.1
    m = fm.box_mesh(L, L, 6.0, 6, 6, element="hex20")
    mem = {"mu_ratio": 10.0, "K_over_mu": 20.0, "eps_p": 0.08, "energy_per": "expanded"}
    u_even = ws.mapped_displacement(m, w, 20.0, periodic=False, membrane=mem)
    u_mirror = ws.mapped_displacement(m, wd, 20.0, periodic=False, membrane=mem, mirrored=True)
    assert np.allclose(u_mirror, u_even, rtol=0, atol=1e-12 * np.abs(u_even).max())
    sc = {"geometry": {"Lx": L, "Ly": L}, "fe": {"boundary": "rollers"}}
    assert ws.is_mirror_box({"geometry": {"Lx": 2 * L, "Ly": 2 * L}}, sc)
    assert not ws.is_mirror_box({"geometry": {"Lx": L, "Ly": L}}, sc)
    assert not ws.is_mirror_box({"geometry": {"Lx": 2 * L, "Ly": 2 * L}}, {**sc, "fe": {"boundary": "periodic"}})


def test_periodic_images_agree_and_constraints_are_set():
    m = fm.box_mesh(L, L, 6.0, 6, 6, element="hex8", periodic=(0, 1))
    w = one_mode(16, 1, 1)
    u = ws.mapped_displacement(m, w, 20.0, periodic=True)
    nmap = bcs.periodic_node_map(m)
    # every image has the value of its master (the field is periodic)
    master = bcs.reduce_field(nmap, u)[nmap]
    assert np.abs(master - u).max() < 1e-12
    fixed = bcs.periodic_dofs(m, nmap)
    target = np.zeros_like(master[: nmap.max() + 1])
    ur = ws.apply_constraints(bcs.reduce_field(nmap, u), fixed, target)
    assert np.all(ur.reshape(-1)[fixed] == 0.0)
    free = np.setdiff1d(np.arange(ur.size), fixed)
    assert np.array_equal(ur.reshape(-1)[free], bcs.reduce_field(nmap, u).reshape(-1)[free])


def test_choose_snapshot_and_physics_check():
    snaps = [{"eps_p": 0.05}, {"eps_p": 0.08}, {"eps_p": 0.1}]
    assert ws.choose_snapshot(snaps, 0.09) == 1
    assert ws.choose_snapshot(snaps, 0.08) == 1
    assert ws.choose_snapshot(snaps, 0.2) == 2
    with pytest.raises(InputError, match="no reduced snapshot at or below .* 0.04"):
        ws.choose_snapshot(snaps, 0.04)
    a = {"material": {"mu_ratio": 10.0, "K_over_mu": 20.0, "energy_per": "expanded"},
         "geometry": {"Lx": 20.0, "Ly": 20.0}}
    ws.check_same_physics(a, json.loads(json.dumps(a)))
    for sec, key, val in [("material", "mu_ratio", 5.0), ("material", "energy_per", "reference"),
                          ("geometry", "Ly", 21.0), ("material", "K_over_mu", 100.0)]:
        b = json.loads(json.dumps(a))
        b[sec][key] = val
        with pytest.raises(InputError, match=f"{sec}.{key}"):
            ws.check_same_physics(a, b)


def test_membrane_displacement_relieves_the_film_stretch():
    """For w = a cos(k x) on a stiff film (substrate negligible) the FvK in-plane displacement makes the
    membrane strain u_x,x + w_x^2/2 uniform: its fluctuation drops by > 99 % (it is a k, 2k field)."""
    n, a = 32, 0.5
    x = np.arange(n) * L / n
    k = 2 * np.pi / L
    w = np.tile(a * np.cos(k * x), (n, 1))
    mem = {"mu_ratio": 1e5, "K_over_mu": 20.0, "eps_p": 0.0, "energy_per": "reference"}
    ux, uy = ws.membrane_displacement(w, L, L, mem)
    kx = 2 * np.pi * np.fft.fftfreq(n, d=L / n)
    dux = np.real(np.fft.ifft(1j * kx * np.fft.fft(ux[0])))
    f = 0.5 * (a * k * np.sin(k * x)) ** 2
    e = dux + f
    assert np.std(e) < 1e-2 * np.std(f)
    assert np.abs(uy).max() < 1e-14


def test_load_reduced_takes_a_mirror_doubled_result_for_a_roller_box_and_refuses_an_asymmetric_one(tmp_path):
    """A reduced result on 2 Lx x 2 Ly for a roller scene is a mirror-doubled box: taken (mirrored) when its
    field is even about x = 0 and y = 0, refused with the asymmetry named when it is not; a periodic
    scene of the same box is another physics (geometry.Lx differs)."""
    from wrinkletk.errors import InputError
    from wrinkletk.results import Result, Snapshot, write_result
    from wrinkletk.scene import Scene

    fe = Scene.default().with_overrides(["geometry.Lx=11.0", "geometry.Ly=11.0", "fe.boundary='rollers'",
                                         "loading.eps_p=[0.084]"])
    n = 16
    x = np.arange(n) * 22.0 / n
    X, Y = np.meshgrid(x, x)
    red = fe.with_overrides(["geometry.Lx=22.0", "geometry.Ly=22.0"])
    even = 0.3 * np.cos(2 * np.pi * X / 22.0) * np.cos(4 * np.pi * Y / 22.0)
    odd = 0.3 * np.sin(2 * np.pi * X / 22.0) * np.cos(2 * np.pi * Y / 22.0)
    for name, w in (("even", even), ("odd", odd), ("round-off", even + 1e-8 * odd), ("slightly odd", even + 1e-5 * odd)):
        snaps = [Snapshot(eps_p=0.084, stretch_y=0.0, x=x, y=x.copy(), w=w, energy=0.0)]
        write_result(Result(model="reduced", scene=red.to_dict(), snapshots=snaps), tmp_path / name, plots=False)
    got = ws.load_reduced(tmp_path / "even", fe, 0.084)
    assert got.mirrored and got.info()["mirrored"]
    # a round-off asymmetry (as a large doubled box's run amplifies it) is taken and removed
    rnd = ws.load_reduced(tmp_path / "round-off", fe, 0.084)
    assert ws.mirror_asymmetry(rnd.w) < 1e-14 and np.abs(rnd.w - even).max() < 1e-14
    assert np.array_equal(ws.mirror_symmetrize(even), got.w)
    for name in ("odd", "slightly odd"):
        with pytest.raises(InputError, match="not even about x = 0 and y = 0"):
            ws.load_reduced(tmp_path / name, fe, 0.084)
    with pytest.raises(InputError, match="geometry[.]Lx"):
        ws.load_reduced(tmp_path / "even", fe.with_overrides(["fe.boundary='periodic'"]), 0.084)
