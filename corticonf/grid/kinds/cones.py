"""The local reading of the grids at the cone points of a cylinder atlas (genus >= 2).

A cylinder atlas (:mod:`corticonf.grid.cylinders`) moves vertex fields onto the grids
piecewise-linearly (each cell centre's triangle, exact for a P1 field) and back by bilinear
sampling at each vertex's ``(u, v)``. At a zero of the form the flat metric ``|phi|^2`` has a
cone of angle ``2 pi (k + 1)`` and ``lam = 1 / |phi|^2`` blows up (``~ 1/|z|`` at a simple
zero): the star of triangles around the cone vertex is tiny in the chart, one cell spans the
whole star, and the four cells a vertex there reads lie on both sides of the cone's fan, far
apart on the surface. The bilinear reading is then off by a fixed amount for a linear field at
the cone and its first ring and does not converge with the grid, while the mesh -> grid step is
exact there (the cells take the P1 value of the triangle holding them). ``to_mesh`` therefore
reads the vertices ``S`` within two rings of each cone by a local least-squares fit to the grid
instead (:func:`cone_fit`):

``min_u sum_c w_c (B_c u - g_c)^2 + alpha u^T K u``  over ``u_S``, the other vertices fixed at
their bilinear values,

with ``c`` the owned cells whose centre lies in one of their own chart's triangles touching
``S`` (``B_c u`` the P1 value there, ``w_c = lam_c hx hy`` its surface area), ``K`` the cotangent
stiffness of those triangles and ``alpha = median_c w_c`` (one cell's area: the Dirichlet
energy only decides the vertices no cell constrains). It is exact for a P1 field whose cells are
exact, so the round trip at ``S`` converges with the cell size like the rest of the mesh. The
cones are the vertices whose developed triangles' angles sum to more than ``3 pi``
(:func:`flat_angle_sums`; ``2 pi`` elsewhere): the cone points the grid sees, from the stored
``face_uv`` alone. The Cholesky factor is computed once. With cone charts at the zeros
(:mod:`corticonf.grid.cone_charts`) the same fit takes the cone charts' owned cells as its data
(:func:`assemble_fit`; :class:`~corticonf.grid.cone_charts.ConeChartReading`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_factor, cho_solve

__all__ = [
    "ConeFit",
    "assemble_fit",
    "cone_fit",
    "cotangent_stiffness",
    "flat_angle_sums",
    "treated_vertices",
]


@dataclass
class ConeFit:
    """Local mesh-side reading of the grids at the cone points of a cylinder atlas.

    See :func:`cone_fit` (the least-squares problem, eq. (C1)-(C3) there)."""

    vertices: np.ndarray  # (s,) treated vertices: the cones and ``rings`` rings around them
    cones: np.ndarray  # (c,) vertices of flat angle sum > 3 pi
    chart_cells: list  # per chart, flat indices of the data cells
    D: sp.csr_matrix  # (k, n) P1 sampling of the data cells (barycentric weights)
    D_S: sp.csr_matrix  # (k, s) its columns of the treated vertices
    K_S: sp.csr_matrix  # (s, n) rows S of the cotangent stiffness of the faces touching S
    w: np.ndarray  # (k,) surface area of each data cell, lam hx hy
    alpha: float  # weight of the Dirichlet energy (C2)
    cho: tuple  # Cholesky factor of D_S^T W D_S + alpha K_SS

    def solve(self, fields: list[np.ndarray], out: np.ndarray) -> np.ndarray:
        """The treated vertices' values (C3) from the grid fields and ``out`` elsewhere."""
        g = np.concatenate(
            [
                np.asarray(f, dtype=np.float64).ravel()[c]
                for f, c in zip(fields, self.chart_cells, strict=True)
            ]
        )
        fixed = np.where(np.isfinite(out), out, 0.0)
        fixed[self.vertices] = 0.0
        r = g - self.D @ fixed
        rhs = self.D_S.T @ (self.w * r) - self.alpha * (self.K_S @ fixed)
        return cho_solve(self.cho, rhs)


def flat_angle_sums(F: np.ndarray, Z: np.ndarray, n: int) -> np.ndarray:
    """Sum over each vertex's faces of the developed triangles' angles at it (``Z`` (m, 3)
    complex per-corner flat coordinates): ``2 pi`` at a regular vertex, ``2 pi (k + 1)`` at a
    zero of order ``k`` of the form (the cone angle of ``|phi|^2``)."""
    F = np.asarray(F, dtype=np.int64)
    out = np.zeros(n)
    for k in range(3):
        a, b, c = Z[:, k], Z[:, (k + 1) % 3], Z[:, (k + 2) % 3]
        ang = np.abs(np.angle((c - a) / (b - a)))
        out += np.bincount(F[:, k], weights=ang, minlength=n)
    return out


def cotangent_stiffness(V: np.ndarray, F: np.ndarray, n: int) -> sp.csr_matrix:
    """P1 stiffness ``K_ij = -(cot a_ij + cot b_ij) / 2`` of the faces ``F`` (``u^T K u`` the
    Dirichlet energy of the P1 function ``u`` on them)."""
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        e1, e2 = V[i] - V[o], V[j] - V[o]
        cot = np.einsum("ij,ij->i", e1, e2) / np.maximum(
            np.linalg.norm(np.cross(e1, e2), axis=1), 1e-300
        )
        w = 0.5 * cot
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [-w, -w, w, w]
    return sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()


def cone_fit(V, F, atlas, Z, rings: int = 2, gamma: float = 1.0) -> ConeFit | None:
    """The local fit at the cone points of a cylinder atlas (module docstring).

    ``S`` = the vertices of flat angle sum above ``3 pi`` (:func:`flat_angle_sums`) and the
    ``rings`` vertex rings around them. Data: every owned cell ``c`` of a chart whose centre
    lies in one of that chart's own faces touching ``S`` (``B_c u`` the P1 value there,
    barycentric), weighted by its surface area ``w_c = lam_c hx hy``. The values ``u_S`` minimise

    (C1)  ``sum_c w_c (B_c u - g_c)^2 + alpha u^T K u``,

    with the other vertices fixed at their bilinear reading, ``K`` the cotangent stiffness of
    the faces touching ``S`` (its Dirichlet energy) and

    (C2)  ``alpha = gamma * median_c w_c``

    (one cell's area: the energy decides only where the cells do not), i.e.

    (C3)  ``(D_S^T W D_S + alpha K_SS) u_S = D_S^T W (g - D_N u_N) - alpha K_SN u_N``.

    ``rings = 2`` and ``gamma = 1`` were chosen on ``double_torus(24)`` (one ring leaves the
    second ring at 0.030-0.044 for a linear field, as untreated; three gain nothing; ``gamma``
    0.1-1 agree, 10 doubles the error, ``1e6``, the harmonic extension from the third ring, stays
    at 0.05 at every resolution); ``tests/transfer/test_transfer.py`` checks them on a held-out
    jittered
    mesh. Returns ``None`` when the cut has no cone vertex."""
    if int(rings) < 0:
        raise ValueError(f"rings must be >= 0, got {rings}")
    if not gamma > 0:
        raise ValueError(f"gamma must be > 0, got {gamma}")
    n = V.shape[0]
    cones = np.flatnonzero(flat_angle_sums(F, Z, n) > 3.0 * np.pi)
    if cones.size == 0:
        return None
    g = atlas.gluing
    S, star = treated_vertices(F, cones, n, rings)  # star: the faces touching S
    chart_cells, rows_f, rows_b, w = [], [], [], []
    for c, (chart, fm, bc) in enumerate(zip(atlas.charts, g.cell_face, g.cell_bary, strict=True)):
        ny, nx = chart.shape
        iy, ix = np.divmod(np.arange(ny * nx), nx)
        fmr, bcr = fm.ravel(), bc.reshape(-1, 3)
        # the cell centre's own position, and where its (face, barycentric) puts it: a copied
        # (uncovered) cell or a neighbour's translated face is not data
        pos = np.sum(Z[fmr] * bcr, axis=1)
        du = (pos.real - (chart.u0 + ix * chart.hx) + chart.hx * nx / 2) % (chart.hx * nx)
        dv = pos.imag - (chart.v0 + iy * chart.hy)
        own = (g.face_chart[fmr] == c) & (np.abs(du - chart.hx * nx / 2) < 1e-6 * chart.hx)
        own &= np.abs(dv) < 1e-6 * chart.hy
        sel = np.flatnonzero(chart.owned.ravel() & own & star[fmr])
        chart_cells.append(sel)
        rows_f.append(fmr[sel])
        rows_b.append(bcr[sel])
        w.append(chart.lam.ravel()[sel] * chart.hx * chart.hy)
    return assemble_fit(
        V, F, S, star, cones, chart_cells, np.concatenate(rows_f), np.concatenate(rows_b),
        np.concatenate(w), gamma,
    )  # fmt: skip


def treated_vertices(F: np.ndarray, cones: np.ndarray, n: int, rings: int = 2):
    """The vertices ``S`` a cone fit treats (the cones and ``rings`` vertex rings round them)
    and the faces touching them, as (n,) and (m,) bool arrays."""
    S = np.zeros(n, dtype=bool)
    S[cones] = True
    A = sp.coo_matrix(
        (np.ones(F.size), (np.repeat(np.arange(len(F)), 3), F.ravel())), shape=(len(F), n)
    ).tocsr()
    for _ in range(int(rings)):
        S |= (A.T @ (A @ S.astype(np.float64))) > 0
    return S, (A @ S.astype(np.float64)) > 0


def assemble_fit(V, F, S, star, cones, chart_cells, fsel, bsel, w, gamma: float = 1.0) -> ConeFit:
    """The :class:`ConeFit` (C1)-(C3) of the treated vertices ``S`` ((n,) bool) from data
    cells: per chart the flat indices ``chart_cells`` of the cells read, and per data cell (in
    that order) its face ``fsel``, barycentric coordinates ``bsel`` and area weight ``w``;
    ``star`` (m,) bool marks the faces whose Dirichlet energy enters (those touching ``S``)."""
    n = V.shape[0]
    k = len(fsel)
    D = sp.coo_matrix(
        (bsel.ravel(), (np.repeat(np.arange(k), 3), F[fsel].ravel())), shape=(k, n)
    ).tocsr()
    verts = np.flatnonzero(S)
    K_S = cotangent_stiffness(V, F[star], n)[verts]
    alpha = float(gamma * np.median(w)) if k else 1.0
    Ds = D[:, verts]
    M = (Ds.T @ sp.diags(w) @ Ds).toarray() + alpha * K_S[:, verts].toarray()
    return ConeFit(verts, cones, chart_cells, D, Ds.tocsr(), K_S, w, alpha, cho_factor(M))
