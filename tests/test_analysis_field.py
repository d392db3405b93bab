"""Field npz contract: valid files load, every kind of bad input is a one-line InputError."""

import json

import numpy as np
import pytest

from wrinkletk.analysis import analyze, load_field, save_field
from wrinkletk.errors import InputError


def good_arrays(n=16):
    x = np.arange(n) * 0.5
    y = np.arange(n + 2) * 0.5
    w = np.cos(x[None, :]) * np.ones((n + 2, 1))
    return dict(x=x, y=y, w=w, periodic=np.bool_(True), eps_p=np.float64(0.08),
                meta=np.str_(json.dumps({"model": "test"})))


def write(tmp_path, **arrays):
    p = tmp_path / "f.npz"
    np.savez(p, **arrays)
    return p


def test_roundtrip(tmp_path):
    x = np.arange(20) * 0.25
    w = np.outer(np.sin(x), np.cos(x))
    p = tmp_path / "r.npz"
    save_field(p, x, x, w, False, 0.1, von_mises=w ** 2, meta={"model": "fe", "resolution": 20})
    f = load_field(p)
    assert f.periodic is False and f.eps_p == 0.1
    assert np.array_equal(f.w, w) and np.array_equal(f.array("von_mises"), w ** 2)
    assert f.meta == {"model": "fe", "resolution": 20}


def test_meta_is_optional(tmp_path):
    a = good_arrays()
    del a["meta"]
    assert load_field(write(tmp_path, **a)).meta == {}


def mutate(key, value=None, drop=False):
    a = good_arrays()
    if drop:
        del a[key]
    else:
        a[key] = value
    return a


n = 16
CASES = [
    ("missing w", mutate("w", drop=True), "missing key 'w'"),
    ("missing periodic", mutate("periodic", drop=True), "missing key 'periodic'"),
    ("unknown key", mutate("height", np.zeros((n + 2, n))), "unknown key 'height'"),
    ("NaN in w", mutate("w", np.where(np.eye(n + 2, n) > 0, np.nan, 0.0)), "w: 16 NaN"),
    ("1D w", mutate("w", np.zeros(n)), "w: shape (16,)"),
    ("3D w", mutate("w", np.zeros((2, n + 2, n))), "expected a 2D array"),
    ("transposed w", mutate("w", np.zeros((n, n + 2))), "does not match"),
    ("2D x", mutate("x", np.zeros((n, 1))), "x: shape (16, 1)"),
    ("decreasing y", mutate("y", -np.arange(n + 2.0)), "y: not strictly increasing"),
    ("uneven x", mutate("x", np.arange(n) ** 1.5), "x: spacing varies"),
    ("NaN in x", mutate("x", np.r_[np.nan, np.arange(1.0, n)]), "x: contains NaN"),
    ("eps_p array", mutate("eps_p", np.zeros(3)), "eps_p: shape (3,)"),
    ("eps_p nan", mutate("eps_p", np.float64(np.nan)), "eps_p: nan"),
    ("periodic string", mutate("periodic", np.str_("yes")), "periodic: 'yes'"),
    ("bad meta", mutate("meta", np.str_("{model: fe")), "meta: not valid JSON"),
    ("meta list", mutate("meta", np.str_("[1, 2]")), "meta: JSON list"),
    ("von_mises shape", mutate("von_mises", np.zeros((3, 3))), "von_mises: shape (3, 3)"),
    ("complex w", mutate("w", np.zeros((n + 2, n), complex)), "w: dtype complex128"),
]


@pytest.mark.parametrize("name,arrays,msg", CASES, ids=[c[0] for c in CASES])
def test_bad_files(tmp_path, name, arrays, msg):
    with pytest.raises(InputError) as e:
        load_field(write(tmp_path, **arrays))
    text = str(e.value)
    assert msg in text
    assert "\n" not in text


def test_not_a_file_and_not_an_npz(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_field(tmp_path / "missing.npz")
    p = tmp_path / "junk.npz"
    p.write_text("not a zip")
    with pytest.raises(InputError, match="not a readable npz"):
        load_field(p)
    q = tmp_path / "single.npy"
    np.save(q, np.zeros(3))
    with pytest.raises(InputError, match="single array"):
        load_field(q)


def test_missing_von_mises_requested(tmp_path):
    f = load_field(write(tmp_path, **good_arrays()))
    with pytest.raises(InputError, match="'von_mises' is not in this file"):
        f.array("von_mises")


@pytest.mark.parametrize("kw,msg", [({"polarity": "up"}, "polarity: 'up'"),
                                    ({"field": "stress"}, "field: 'stress'"),
                                    ({"wavelength": -1.0}, "wavelength: -1.0")])
def test_analyze_rejects_bad_options(kw, msg):
    w = np.cos(np.arange(64) / 2.0)[None, :] * np.ones((64, 1))
    with pytest.raises(InputError, match=msg):
        analyze(w, **kw)


def test_analyze_rejects_1d_and_nan():
    with pytest.raises(InputError, match="2D array"):
        analyze(np.zeros(10))
    w = np.zeros((8, 8))
    w[2, 3] = np.nan
    with pytest.raises(InputError, match="1 NaN"):
        analyze(w)
