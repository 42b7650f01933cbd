"""Rasterising developed triangles onto the periodic grids of a cylinder atlas.

A cell of a chart takes the mesh triangle that holds its centre (its conformal factor and a
per-vertex field are read there by barycentric weights, the factor from its value at the
vertices, :func:`vertex_lam`); the ghost rows take the triangles of the ring across the cut
translated into the chart's frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rasterise", "row_triangles", "vertex_lam"]


def rasterise(
    Z: np.ndarray,
    chart_u0: float,
    chart_v0: float,
    hx: float,
    hy: float,
    nx: int,
    ny: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cells of a periodic chart grid whose centre each triangle holds.

    Parameters
    ----------
    Z : (k, 3) complex ndarray
        Triangles in the chart's frame (``u`` anywhere: columns wrap mod ``nx``).
    chart_u0, chart_v0 : float
        Centre of cell ``(0, 0)``.
    hx, hy : float
        Cell sizes.
    nx, ny : int
        Grid shape (rows outside ``0 .. ny - 1`` are dropped).

    Returns
    -------
    face, iy, ix : (h,) int ndarray
        Per hit, the index into ``Z`` and the cell.
    bary : (h, 3) ndarray
        The cell centre's barycentric coordinates in that triangle.
    """
    u, v = Z.real, Z.imag
    ix0 = np.floor((u.min(1) - chart_u0) / hx).astype(np.int64)
    ix1 = np.ceil((u.max(1) - chart_u0) / hx).astype(np.int64)
    iy0 = np.floor((v.min(1) - chart_v0) / hy).astype(np.int64)
    iy1 = np.ceil((v.max(1) - chart_v0) / hy).astype(np.int64)
    wx, wy = ix1 - ix0 + 1, iy1 - iy0 + 1
    cnt = wx * wy
    f = np.repeat(np.arange(len(Z)), cnt)
    start = np.repeat(np.cumsum(cnt) - cnt, cnt)
    local = np.arange(cnt.sum()) - start
    ix = ix0[f] + local % wx[f]
    iy = iy0[f] + local // wx[f]
    pu, pv = chart_u0 + ix * hx, chart_v0 + iy * hy
    a, b, c = Z[f, 0], Z[f, 1], Z[f, 2]
    p = pu + 1j * pv

    def cross(o, q, r):
        return np.imag(np.conj(q - o) * (r - o))

    area = cross(a, b, c)
    l0, l1, l2 = cross(p, b, c) / area, cross(a, p, c) / area, cross(a, b, p) / area
    tol = -1e-12
    hit = (l0 >= tol) & (l1 >= tol) & (l2 >= tol) & (iy >= 0) & (iy < ny)
    bary = np.column_stack([l0[hit], l1[hit], l2[hit]])
    return f[hit], iy[hit], np.mod(ix[hit], nx), bary


def row_triangles(atlas, i: int, row: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangles holding the cell centres of one grid row of a cylinder chart.

    The triangle of the ring across the cut (or, where one covers it, of the chart's own
    faces) holding each centre, as :func:`~corticonf.grid.cylinders.cylinder_charts`
    rasterises the chart's rows.

    Parameters
    ----------
    atlas : ChartAtlas
        A ``"cylinders"`` atlas.
    i : int
        The chart.
    row : int
        Any grid row, past the chart's array too.

    Returns
    -------
    face : (nx,) int ndarray
        Mesh face per centre (0 where none holds it).
    bary : (nx, 3) ndarray
        The centre's barycentric coordinates in it.
    covered : (nx,) bool ndarray
        Whether a triangle holds the centre.
    """
    g = atlas.gluing
    c = atlas.charts[i]
    nx = c.shape[1]
    vrow = c.v0 + row * c.hy
    sides = g.sides[i]
    face = -np.ones(nx, dtype=np.int64)
    bary = np.zeros((nx, 3))
    own = g.faces[i]
    for src_faces, src_Z in (
        (sides.ring_faces, g.face_z[sides.ring_faces] + sides.ring_shift[:, None]),
        (own, g.face_z[own]),
    ):
        near = (src_Z.imag.min(axis=1) <= vrow + c.hy) & (src_Z.imag.max(axis=1) >= vrow - c.hy)
        k, _, ix, bc = rasterise(src_Z[near], c.u0, vrow, c.hx, c.hy, nx, 1)
        face[ix] = src_faces[near][k]
        bary[ix] = bc
    covered = face >= 0
    return np.maximum(face, 0), bary, covered


def vertex_lam(F: np.ndarray, Z: np.ndarray, face_area: np.ndarray, n: int) -> np.ndarray:
    """The conformal factor of the flat metric at every vertex: the 3D area of its star over
    the star's flat area (``Z``: each face's corners in its own frame; the frames differ by
    translations). Linear on every face, it is the continuous ``lam`` both the cylinders and
    the cone charts sample: each face's own ratio jumps between neighbours, and sampling a
    jump at cell centres gives an error of the cell size whose sign depends on where the
    centres fall."""
    F = np.asarray(F, dtype=np.int64)
    Z = np.asarray(Z, dtype=complex)
    az = np.abs(np.imag(np.conj(Z[:, 1] - Z[:, 0]) * (Z[:, 2] - Z[:, 0]))) / 2
    a3 = np.bincount(F.ravel(), np.repeat(np.asarray(face_area, dtype=np.float64), 3), n)
    aw = np.bincount(F.ravel(), np.repeat(az, 3), n)
    return a3 / np.maximum(aw, 1e-300)
