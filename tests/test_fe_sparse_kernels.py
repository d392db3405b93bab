"""Small kernels shared by the solvers: the in-place shift K + s M* and the symmetric-mode LU."""

import numpy as np
import pytest
import scipy.sparse as sp

from wrinkletk.fe.bsr import add_scaled
from wrinkletk.fe.sparse_lu import symmetric_lu


def test_add_scaled_is_the_axpy_in_place():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((50, 3, 3))
    x = rng.standard_normal((50, 3, 3))
    expect = y + 0.37 * x
    ref = y
    add_scaled(y, 0.37, x)
    assert y is ref and np.array_equal(y, expect)


def test_add_scaled_refuses_mismatched_arrays():
    with pytest.raises(ValueError, match="same shape"):
        add_scaled(np.zeros((4, 3, 3)), 1.0, np.zeros((5, 3, 3)))
    with pytest.raises(ValueError, match="C-contiguous"):
        add_scaled(np.zeros((4, 3, 3)), 1.0, np.zeros((3, 3, 4)).transpose(2, 0, 1))


def test_symmetric_lu_solves_an_indefinite_symmetric_system():
    rng = np.random.default_rng(1)
    n = 300
    B = sp.random(n, n, density=0.02, random_state=2)
    A = (B + B.T + sp.diags(np.linspace(-3.0, 5.0, n))).tocsr()  # symmetric, indefinite
    b = rng.standard_normal(n)
    x = symmetric_lu(A).solve(b)
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
