"""Sparse symmetric positive-definite solves shared by the conformal maps and the models.

cholespy (a supernodal CHOLMOD-style sparse Cholesky) is several times faster than SuperLU on
cotangent Laplacians; SciPy's ``splu`` is the fallback when cholespy is missing.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class SPDSolver:
    """Factor a sparse symmetric positive-definite matrix once, solve many right-hand sides."""

    def __init__(self, A: sp.spmatrix) -> None:
        A = sp.coo_matrix(A)
        self.n = A.shape[0]
        try:
            from cholespy import CholeskySolverD, MatrixType
        except ImportError:  # pragma: no cover - cholespy is a dependency
            from scipy.sparse.linalg import splu

            self._lu = splu(A.tocsc())
            self._chol = None
        else:
            self._chol = CholeskySolverD(
                self.n,
                np.ascontiguousarray(A.row, dtype=np.int32),
                np.ascontiguousarray(A.col, dtype=np.int32),
                np.ascontiguousarray(A.data, dtype=np.float64),
                MatrixType.COO,
            )

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        if self._chol is None:
            return self._lu.solve(b)
        x = np.zeros_like(b)
        self._chol.solve(b, x)
        return x


def dirichlet_solve(L: sp.csr_matrix, fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Harmonic extension: ``L x = 0`` on free vertices, ``x = values`` on ``fixed``.

    ``values`` is (k,) or (k, d), real or complex; the result has the same trailing shape.
    """
    n = L.shape[0]
    is_fixed = np.zeros(n, dtype=bool)
    is_fixed[fixed] = True
    free = np.flatnonzero(~is_fixed)
    values = np.asarray(values)
    cplx = np.iscomplexobj(values)
    vals = np.column_stack([values.real, values.imag]) if cplx else values.reshape(len(fixed), -1)
    L = L.tocsr()
    Lff = L[free][:, free]
    Lfb = L[free][:, fixed]
    rhs = -(Lfb @ vals)
    x_free = SPDSolver(Lff).solve(rhs)
    out = np.empty((n, vals.shape[1]))
    out[fixed] = vals
    out[free] = x_free.reshape(len(free), -1)
    if cplx:
        return out[:, 0] + 1j * out[:, 1]
    return out.reshape((n,) + values.shape[1:])
