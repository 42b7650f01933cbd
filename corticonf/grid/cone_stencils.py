"""The 4 x 4 cubic Lagrange stencils that tie a cone chart and the cylinders, and the cone
chart's partition-of-unity weight (:mod:`corticonf.grid.cone_charts`)."""

from __future__ import annotations

import numpy as np

from corticonf.grid.cylinder_gluing import cross_cut
from corticonf.grid.cylinder_ties import lagrange_weights

__all__ = ["cone_stencils", "cylinder_stencils", "smooth_weight"]


def cylinder_stencils(charts, offsets, gluing, j, q):
    """Columns (p, 16) and weights (p, 16) of 4 x 4 cubic Lagrange over the owned rows of
    cylinder charts at points ``q`` of chart(s) ``j`` (carried across a cut while outside the
    owned band)."""
    j = np.asarray(j, dtype=np.int64).copy()
    q = np.asarray(q, dtype=complex).copy()
    for _ in range(8):
        ny = np.array([charts[a].shape[0] for a in j])
        fy = (q.imag - np.array([charts[a].v0 for a in j])) / np.array([charts[a].hy for a in j])
        out = (fy < 0.5) | (fy > ny - 1.5)
        if not out.any():
            break
        for a in np.unique(j[out]):
            s = np.flatnonzero(out & (j == a))
            jj, qq = cross_cut(gluing, int(a), q[s])
            j[s], q[s] = jj, qq
    else:
        raise ValueError("a cone chart's ghost point lands in no cylinder's owned rows")
    cols = np.zeros((q.size, 16), dtype=np.int64)
    vals = np.zeros((q.size, 16))
    for a in np.unique(j):
        s = np.flatnonzero(j == a)
        c = charts[a]
        nyj, nxj = c.shape
        fx = (q[s].real - c.u0) / c.hx
        fy = (q[s].imag - c.v0) / c.hy
        r0 = np.clip(np.rint(fy).astype(np.int64) - 1, 1, nyj - 5)
        wy = lagrange_weights(fy - r0)
        x0 = np.floor(fx).astype(np.int64) - 1
        wx = lagrange_weights(fx - x0)
        for p in range(4):
            for b in range(4):
                cols[s, 4 * p + b] = offsets[a] + (r0 + p) * nxj + np.mod(x0 + b, nxj)
                vals[s, 4 * p + b] = wy[:, p] * wx[:, b]
    return cols, vals


def cone_stencils(chart, offset, w):
    """Columns and weights (p, 16) of 4 x 4 cubic Lagrange on a cone chart at points ``w``."""
    fx = (w.real - chart.u0) / chart.hx
    fy = (w.imag - chart.v0) / chart.hy
    x0 = np.floor(fx).astype(np.int64) - 1
    y0 = np.floor(fy).astype(np.int64) - 1
    wx, wy = lagrange_weights(fx - x0), lagrange_weights(fy - y0)
    ny, nx = chart.shape
    cols = np.zeros((w.size, 16), dtype=np.int64)
    vals = np.zeros((w.size, 16))
    for p in range(4):
        for b in range(4):
            iy, ix = y0 + p, x0 + b
            if np.any((iy < 0) | (iy >= ny) | (ix < 0) | (ix >= nx)):
                raise ValueError("a cone chart stencil leaves its grid")  # pragma: no cover
            cols[:, 4 * p + b] = offset + iy * nx + ix
            vals[:, 4 * p + b] = wy[:, p] * wx[:, b]
    return cols, vals


def smooth_weight(r, r0, r1):
    """``cos^2(pi t / 2)``, ``t = (r - r0) / (r1 - r0)`` clipped to [0, 1]: 1 inside ``r0``,
    0 beyond ``r1``."""
    t = np.clip((r - r0) / max(r1 - r0, 1e-300), 0.0, 1.0)
    return np.cos(0.5 * np.pi * t) ** 2
