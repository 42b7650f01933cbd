"""Compiled kernels of the fluid's linear algebra (numba, the optional ``fluid`` extra).

:func:`jacobi_csr` is the Jacobi iteration of
:meth:`corticonf.fluid.linear.AtlasLinearSystem.helmholtz` for a strictly diagonally dominant
CSR matrix, one pass over the matrix per iteration (residual, its norm and the update fused);
without numba the same iteration runs in numpy (scipy's CSR product). :data:`AVAILABLE` says
which.
"""

from __future__ import annotations

import numpy as np

try:  # the optional ``fluid`` extra
    import numba
except ImportError:  # pragma: no cover - exercised by the lean-core check
    numba = None

__all__ = ["AVAILABLE", "jacobi_csr"]

#: whether the compiled kernels can be used (numba importable)
AVAILABLE = numba is not None

if AVAILABLE:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _sweep(indptr, indices, data, inv, b, x, y):  # pragma: no cover
        """``y = x + D^{-1} (b - A x)``; returns ``|b - A x|^2``."""
        rr = 0.0
        for i in range(b.size):
            s = 0.0
            for j in range(indptr[i], indptr[i + 1]):
                s += data[j] * x[indices[j]]
            s = b[i] - s
            rr += s * s
            y[i] = x[i] + s * inv[i]
        return rr

    @numba.njit(cache=True, nogil=True)
    def jacobi_csr(indptr, indices, data, inv, b, x, stop, max_iter):  # pragma: no cover
        """Jacobi iterations ``x <- x + D^{-1} (b - A x)`` from ``x`` until ``|b - A x|^2 <=
        stop`` (or ``max_iter`` updates); one pass over ``A`` per iteration (the residual of
        the current iterate and the next iterate together). Returns the last iterate."""
        y = np.empty(b.size)
        it = 0
        while True:
            if _sweep(indptr, indices, data, inv, b, x, y) <= stop or it == max_iter:
                return x
            it += 1
            if _sweep(indptr, indices, data, inv, b, y, x) <= stop or it == max_iter:
                return y
            it += 1

else:  # pragma: no cover
    jacobi_csr = None
