"""Sparse LU of a structurally symmetric FE operator: SuperLU in its symmetric mode.

One job: the factorisation options shared by the direct solver (:class:`.linsolve.DirectSolver`)
and the exact coarse level of the p-multigrid (:class:`.multigrid.PMultigrid`).

Symmetric mode (SuperLU user guide, Sec. 2.5 'SymmetricMode'; Li, ACM TOMS 31 (2005) 302): the
column ordering is minimum degree on the pattern of A^T + A (``MMD_AT_PLUS_A``), the row
permutation is the same as long as the diagonal pivot passes the threshold test

    |a_jj| >= diag_pivot_thresh * max_i |a_ij|,

so the factor of a symmetric A is L D L^T-like (U = D L^T when no off-diagonal pivot is taken),
with the inertia readable from diag U (Sylvester's law; ``diag_pivot_thresh = 0`` forces diagonal
pivots).  On the structurally symmetric tangent of a box mesh this fills less than COLAMD (scipy's
default): on the periodic Hex8 coarse operator of the default 2-wavelength cell (14.4k DOF) the
fill nnz(L + U) / nnz(A) is 17 against 30, the factorisation 2.7x faster
(validation/fe_coarse_threshold.py; docs/architecture.md, 'Extension points').
"""

from __future__ import annotations

import scipy.sparse as sp
import scipy.sparse.linalg as spla


def symmetric_lu(A, diag_pivot_thresh: float = 0.1):
    """``scipy.sparse.linalg.splu`` of A (any sparse format) in SuperLU's symmetric mode: MMD on
    A^T + A, diagonal pivots preferred above ``diag_pivot_thresh``.  Raises RuntimeError if A is
    singular (as splu)."""
    return spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=diag_pivot_thresh,
                     options={"SymmetricMode": True})
