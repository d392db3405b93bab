"""Smoothers of the multigrid preconditioners: block Jacobi and Chebyshev on BSR(3) operators.

- Block Jacobi: D^-1 r, D the 3x3 nodal block diagonal of A (:func:`block_inverse`).
- :class:`Chebyshev`: polynomial smoother for D^-1 A on the interval [0.1, 1.1] lambda_max(D^-1 A),
  as PETSc's KSPCHEBYSHEV default (``-ksp_chebyshev_esteig 0,0.1,0,1.1``; Adams, Brezina, Hu &
  Tuminaro, J. Comput. Phys. 188 (2003) 593); lambda_max from the Lanczos tridiagonal of a few
  block-Jacobi PCG steps (:func:`.krylov.lanczos_lambda_max`); the iteration of Saad, *Iterative
  Methods for Sparse Linear Systems*, 2nd ed., Alg. 12.1 (one A product per degree).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .bsr import BSROperator
from .krylov import lanczos_lambda_max


@njit(cache=True)
def _block_apply(Dinv, x, y):
    n = Dinv.shape[0]
    for i in range(n):
        b = Dinv[i]
        x0, x1, x2 = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        y[3 * i] = b[0, 0] * x0 + b[0, 1] * x1 + b[0, 2] * x2
        y[3 * i + 1] = b[1, 0] * x0 + b[1, 1] * x1 + b[1, 2] * x2
        y[3 * i + 2] = b[2, 0] * x0 + b[2, 1] * x1 + b[2, 2] * x2


def block_inverse(D: np.ndarray) -> np.ndarray:
    """Inverses of the 3x3 nodal blocks (a singular block -> pseudo-inverse, never a crash)."""
    try:
        return np.linalg.inv(D)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(D)


class Chebyshev:
    """Chebyshev polynomial smoother of degree ``degree`` for D^-1 A (D: 3x3 block diagonal).

    Eigenvalue interval [lo, hi] lambda_max with lambda_max estimated by Lanczos
    (:func:`.krylov.lanczos_lambda_max`); iteration of Saad, Alg. 12.1 (one A product per degree).
    """

    def __init__(self, A: BSROperator, degree: int = 3, lo: float = 0.1, hi: float = 1.1, lanczos_steps: int = 12):
        self.A, self.degree = A, int(degree)
        self.Dinv = block_inverse(A.block_diagonal())
        self.n = A.shape[0]
        lmax = lanczos_lambda_max(A, self.dinv, self.n, steps=lanczos_steps)
        self.lmax = lmax
        self.a, self.b = lo * lmax, hi * lmax

    def dinv(self, r: np.ndarray) -> np.ndarray:
        """Block Jacobi: D^-1 r."""
        y = np.empty_like(r)
        _block_apply(self.Dinv, np.ascontiguousarray(r), y)
        return y

    def smooth(self, b: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        theta, delta = 0.5 * (self.b + self.a), 0.5 * (self.b - self.a)
        sigma = theta / delta
        rho = 1.0 / sigma
        if x is None:
            x = np.zeros_like(b)
            r = b.copy()
        else:
            x = x.copy()
            r = b - self.A @ x
        d = self.dinv(r) / theta
        for k in range(self.degree):
            x += d
            if k == self.degree - 1:
                break
            r -= self.A @ d
            rho_new = 1.0 / (2.0 * sigma - rho)
            d = rho_new * rho * d + (2.0 * rho_new / delta) * self.dinv(r)
            rho = rho_new
        return x
