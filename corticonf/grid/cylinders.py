"""Chart grids of a genus >= 2 surface: the cylinders of a periodic holomorphic 1-form.

Lui, Wang & Chan (2005) section 3.1 (Fig. 1): a holomorphic 1-form ``phi`` cuts a closed
surface of genus ``g >= 2`` along its critical horizontal trajectories (the horizontal leaves
through its ``2g - 2`` zeros) into rectangles / cylinders, and ``z = int phi`` is a conformal
coordinate on each piece. With the form of
:func:`corticonf.conformal.genus.forms.best_periodic_form` (imaginary periods integers)
every horizontal leaf is closed and the pieces are annuli; in ``z = u + i v`` an annulus
is the periodic rectangle ``[0, c) x [v_lo, v_hi]`` (``c`` its circumference, ``v_lo``,
``v_hi`` two consecutive critical levels).

Charts (:func:`cylinder_atlas`)
    One :class:`~corticonf.grid.ChartGrid` per cylinder, periodic in ``u`` (``nx`` cells of
    ``hx = c / nx``), ``m`` owned rows of ``hy = (v_hi - v_lo) / m`` between the two critical
    levels (the cut lies exactly on cell faces), plus one *ghost row* below and one above
    (``inside`` but not ``owned``). The metric is ``lam (du^2 + dv^2)`` with
    ``lam = 1 / |phi|^2`` (surface area per flat area): on the mesh ``z`` is affine on every
    triangle, and ``lam`` at a vertex is its star's area ratio (3D area / flat area,
    :func:`~corticonf.grid.cylinder_raster.vertex_lam`), read at a cell centre by the
    barycentric weights of the triangle containing it (each triangle's own ratio jumps
    between neighbours, and a jump sampled at cell centres gives an error of one cell whose
    sign depends on where the centres fall): one of the cylinder's own faces or of the ring
    across its cut sides (rasterised), or, for an owned cell next to an edge that neither
    holds, the face a
    vertical walk from the column's nearest covered cell reaches
    (:mod:`corticonf.grid.cylinder_walk`; the mesh cut zig-zags about the critical level by
    more than one face, and a band that spans a thin band holds faces of other cylinders).
Faces to cylinders
    Every face goes to the band between critical levels that holds its centroid's ``v``; the
    connected face sets of one band are the cylinders (tiny sets left by the ragged edge are
    merged into the neighbour they share most sides with). Each cylinder's faces are developed
    into one frame by a breadth-first walk (``u`` mod ``c``); ``c`` is the jump of the
    development across the walk's last cut side. Two critical levels closer than the faces
    are tall leave a band that holds no cylinder (its faces merged into the cylinders on
    either side, which then meet across it): the chart edges that meet along the mesh's cut
    are moved onto one critical level (:func:`~corticonf.grid.cylinder_gluing.cut_bands`).
Resolution (:func:`atlas_resolution`)
    A ghost row ``d`` rows past an edge lies ``(d - 1/2) hy`` inside the neighbour across the
    cut; the neighbour must be at least that tall (``d = 1``: the ghost rows, ``2``: the
    cubic sampler's, :data:`STENCIL_DEPTH`), which bounds ``h`` by the thinnest cylinder.
Value exchange across the cuts (:mod:`corticonf.grid.cylinder_ties`)
    A ghost cell is the surface point reached by going vertically across the critical leaf:
    there the two cylinders' flat structures differ by a translation ``p -> p + T``; its value
    is cubic Lagrange interpolation of the other chart's owned rows at ``p + T``.
Points across the cuts (:mod:`corticonf.grid.cylinder_gluing`)
    :func:`cross_cut` carries any point past an edge through the cut side the vertical line
    through it meets first; :func:`ghost_ties` ties the grid rows deeper past the edges.
Cone points (zeros of ``phi``)
    A simple zero is a cone point of angle ``4 pi`` of the flat metric ``|phi|^2`` and lies on
    the cut; there ``lam = 1 / |phi|^2`` blows up like ``|z|^-1`` (order ``k``:
    ``|z|^(-2k/(k+1))``), integrably. On the cylinder charts alone (this module): (1) ``lam``
    on a cell is read from the vertices' area ratios, finite at every cell; (2) the ghost cells on
    either side of the zero's ``u`` take their translation from the side of the leaf they lie
    above (vertical crossing), so the ``4 pi`` of angle is distributed over the charts exactly
    as on the surface, and the few cells next to the zero see a local ``O(1)`` stencil error.
    :func:`corticonf.grid.cone_charts.add_cone_charts` adds a chart in
    ``w = (z - z0)^(1/(k+1))`` at each zero that takes those cells over (what
    :func:`corticonf.transfer.build_atlas` builds).
"""

from __future__ import annotations

import logging
import time
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from corticonf.conformal.genus.basis import HolomorphicBasis
from corticonf.conformal.genus.cut import cylinder_cut, frame_cut_sides
from corticonf.conformal.genus.develop import corner_of
from corticonf.grid.cylinder_gluing import (
    ChartCut,
    CutMesh,
    CutSides,
    CylinderGluing,
    cross_cut,
    cut_bands,
    cut_sides,
)
from corticonf.grid.cylinder_raster import rasterise, vertex_lam
from corticonf.grid.cylinder_ties import (
    GhostPoints,
    TieFrame,
    ghost_ties,
    lagrange_weights,
    tie_fields,
    tie_matrix,
)
from corticonf.grid.cylinder_walk import FaceSteps, face_steps, walk_to

if TYPE_CHECKING:
    from corticonf.grid.charts import ChartAtlas

log = logging.getLogger(__name__)

__all__ = [
    "STENCIL_DEPTH",
    "CutSides",
    "CylinderGluing",
    "atlas_resolution",
    "chart_rows",
    "cross_cut",
    "cylinder_atlas",
    "cylinder_charts",
    "cylinder_neighbours",
    "edge_topology",
    "ghost_ties",
    "lagrange_weights",
    "sample_vertices",
    "short_rows",
    "tie_fields",
    "vertical_steps",
]

#: grid rows past each edge of a chart that are read across the cuts: the ghost rows (1) and
#: the second rows of the cubic point stencil
#: (:data:`corticonf.grid.cylinder_sampling.GHOST_DEPTH`, the fluid solver's sampler)
STENCIL_DEPTH = 2
_SEARCH = 4096  # resolutions atlas_resolution tries one by one


def edge_topology(F: np.ndarray) -> SimpleNamespace:
    """Edges and their two faces of a closed mesh.

    Parameters
    ----------
    F : (m, 3) array_like of int
        Faces of a closed 2-manifold mesh.

    Returns
    -------
    SimpleNamespace
        ``edges`` (ne, 2) sorted vertex pairs and ``edge_faces`` (ne, 2) their two faces.

    Raises
    ------
    ValueError
        When an edge is not shared by exactly two faces.
    """
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    a = F.ravel()
    b = np.roll(F, -1, axis=1).ravel()
    key = np.minimum(a, b) * (int(F.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    k = key[order]
    if len(k) % 2 or np.any(k[0::2] != k[1::2]):
        raise ValueError("the mesh is not a closed 2-manifold (an edge without two faces)")
    hf = np.repeat(np.arange(m), 3)[order]
    first = order[0::2]
    edges = np.column_stack([np.minimum(a, b)[first], np.maximum(a, b)[first]])
    return SimpleNamespace(edges=edges, edge_faces=np.column_stack([hf[0::2], hf[1::2]]))


def chart_rows(
    circumference: np.ndarray, height: np.ndarray, n: int
) -> list[tuple[int, int, float, float]]:
    """The grid of every chart of a cylinder atlas with ``n`` cells round the longest cylinder.

    Spacing ``h = max(c) / n``; chart ``i`` has ``nx = max(8, round(c_i / h))`` columns of
    ``hx = c_i / nx`` and ``m = max(4, round(H_i / h))`` owned rows of ``hy = H_i / m``
    (the cut on cell faces; four rows at least for the cubic ties), plus one ghost row below
    and above.

    Parameters
    ----------
    circumference, height : (k,) array_like
        Per cylinder.
    n : int
        Cells round the longest cylinder.

    Returns
    -------
    list of (nx, m, hx, hy)
        Per chart.
    """
    circ = np.asarray(circumference, dtype=np.float64)
    height = np.asarray(height, dtype=np.float64)
    h = circ.max() / int(n)
    out = []
    for c, H in zip(circ, height, strict=True):
        nx = max(8, int(round(c / h)))
        mrows = max(4, int(round(H / h)))
        out.append((nx, mrows, c / nx, H / mrows))
    return out


def cylinder_neighbours(F: np.ndarray, face_chart: np.ndarray, hom=None) -> np.ndarray:
    """Pairs of cylinders that share a mesh edge (both orders): every chart a ghost cell of a
    cylinder can be read from (its cut sides and the ring of triangles across them).

    Parameters
    ----------
    F : (m, 3) int array_like
        The closed mesh's faces.
    face_chart : (m,) int array_like
        Cylinder of every face.
    hom : SimpleNamespace, optional
        :func:`edge_topology` of ``F`` (computed when not given).

    Returns
    -------
    (p, 2) int ndarray
        Unique pairs ``(i, j)``, ``i != j``.
    """
    lab = np.asarray(face_chart, dtype=np.int64)
    if hom is None:
        hom = edge_topology(F)
    a, b = lab[hom.edge_faces[:, 0]], lab[hom.edge_faces[:, 1]]
    cross = a != b
    pairs = np.column_stack([np.r_[a[cross], b[cross]], np.r_[b[cross], a[cross]]])
    return np.unique(pairs, axis=0) if len(pairs) else pairs.reshape(0, 2)


def short_rows(
    circumference: np.ndarray,
    height: np.ndarray,
    pairs: np.ndarray,
    n: int,
    depth: int = STENCIL_DEPTH,
) -> list[tuple[int, int]]:
    """The neighbour pairs ``(i, j)`` where the rows of chart ``i`` up to ``depth`` past an edge
    reach beyond cylinder ``j``'s owned band at resolution ``n``.

    Grid row ``depth`` past an edge of chart ``i`` has its centres ``(depth - 1/2) hy_i``
    beyond the critical leaf; read across the cut (:mod:`corticonf.grid.cylinder_ties`) it lies
    that far inside the neighbour ``j``, whose owned rows span ``H_j``: the tie needs
    ``(depth - 1/2) hy_i <= H_j`` (else the point is beyond ``j`` too, and no 4 x 4 stencil of
    ``j``'s owned rows holds it). ``depth=1``: the ghost rows of :func:`cylinder_charts`;
    ``2``: the cubic point sampler's second rows (:data:`STENCIL_DEPTH`).

    Parameters
    ----------
    circumference, height : (k,) array_like
        Per cylinder.
    pairs : (p, 2) int array_like
        Neighbour pairs (:func:`cylinder_neighbours`).
    n : int
        Cells round the longest cylinder (:func:`chart_rows`).
    depth : int
        Rows past each edge, >= 1.

    Returns
    -------
    list of (i, j)
        The pairs that do not fit (empty: the atlas's ties all land in owned rows).
    """
    if int(depth) < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    height = np.asarray(height, dtype=np.float64)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    hy = np.array([r[3] for r in chart_rows(circumference, height, n)])
    reach = (int(depth) - 0.5) * hy[pairs[:, 0]]
    bad = reach > height[pairs[:, 1]]
    return [(int(i), int(j)) for i, j in pairs[bad]]


def atlas_resolution(
    circumference: np.ndarray,
    height: np.ndarray,
    pairs: np.ndarray,
    n: int,
    n_max: int | None = None,
    depth: int = STENCIL_DEPTH,
) -> int | None:
    """The fewest cells round the longest cylinder, at least ``n``, at which every tie fits
    (:func:`short_rows` empty).

    With ``hy <= 8 h / 7`` on every chart (:func:`chart_rows`), any
    ``n >= 8 (depth - 1/2) max(c) / (7 min(H))`` fits: the search is bounded by that (and
    tries at most 4,096 resolutions, then answers that bound).

    Parameters
    ----------
    circumference, height, pairs, depth
        As :func:`short_rows`.
    n : int
        Where to start (the resolution asked for).
    n_max : int, optional
        The most cells allowed (the memory cap); None: no cap.

    Returns
    -------
    int or None
        The resolution, or None when it would exceed ``n_max``.
    """
    circ = np.asarray(circumference, dtype=np.float64)
    height = np.asarray(height, dtype=np.float64)
    if np.any(height <= 0) or np.any(circ <= 0):
        raise ValueError("every cylinder needs a positive circumference and height")
    n = int(n)
    bound = max(n, int(np.ceil(8 * (int(depth) - 0.5) * circ.max() / (7 * height.min()))) + 1)
    last = bound if n_max is None else min(bound, int(n_max))
    for k in range(n, min(last, n + _SEARCH) + 1):
        if not short_rows(circ, height, pairs, k, depth):
            return k
    # past the searched span: the bound fits (the fewest may lie between)
    return bound if n_max is None or bound <= int(n_max) else None


def _locate_owned(
    steps: FaceSteps,
    face_z: np.ndarray,
    spacing: tuple[float, float],
    face_map: np.ndarray,
    shift_map: np.ndarray,
    bary_map: np.ndarray,
) -> int:
    """Owned cells no rasterised triangle holds, located by a vertical walk (in place).

    Each such cell (owned rows ``1 .. ny - 2``) is reached from the nearest covered owned
    cell of its column by the straight vertical segment between the two centres
    (:func:`~corticonf.grid.cylinder_walk.walk_to`): across a critical leaf that is the
    vertical crossing of :func:`~corticonf.grid.cylinder_gluing.cross_cut`. A column with no
    covered owned cell starts from the nearest covered cell of the chart. Returns the number
    of cells located; cells a walk does not reach stay uncovered (``face_map`` -1).
    """
    ny, nx = face_map.shape
    hx, hy = spacing
    covered = face_map >= 0
    miss = ~covered
    miss[0] = miss[-1] = False
    if not miss.any():
        return 0
    own_cov = covered.copy()
    own_cov[0] = own_cov[-1] = False
    if not own_cov.any():
        return 0
    # nearest covered owned row in each cell's column, above and below
    r = np.arange(ny)[:, None]
    up = np.maximum.accumulate(np.where(own_cov, r, -1), axis=0)
    down = np.flip(np.minimum.accumulate(np.flip(np.where(own_cov, r, ny), 0), axis=0), 0)
    my, mx = np.nonzero(miss)
    a, b = up[my, mx], down[my, mx]
    sy = np.where((a >= 0) & ((b >= ny) | (my - a <= b - my)), a, b)
    sx = mx.copy()
    empty = (sy < 0) | (sy >= ny)
    if empty.any():
        from corticonf.grid.masks import nearest_inside_index

        jy, jx = nearest_inside_index(own_cov)
        sy[empty], sx[empty] = jy[my[empty], mx[empty]], jx[my[empty], mx[empty]]
    f0, s0 = face_map[sy, sx], shift_map[sy, sx]
    p0 = np.sum((face_z[f0] + s0[:, None]) * bary_map[sy, sx], axis=1)
    du = ((mx - sx + nx // 2) % nx - nx // 2) * hx
    f1, s1, b1, ok = walk_to(steps, face_z, f0, s0, p0, p0 + du + 1j * (my - sy) * hy)
    face_map[my[ok], mx[ok]] = f1[ok]
    shift_map[my[ok], mx[ok]] = s1[ok]
    bary_map[my[ok], mx[ok]] = b1[ok]
    return int(ok.sum())


def cylinder_charts(
    F: np.ndarray, face_area: np.ndarray, cut: dict, n: int = 64, walk: bool = True
) -> ChartAtlas:
    """The chart atlas of a cut (:func:`cylinder_cut`): chart grids, ``lam`` and the ties.

    Parameters
    ----------
    F : (m, 3) int ndarray
        The closed mesh's faces.
    face_area : (m,) ndarray
        Surface area of every face (the numerator of ``lam``).
    cut : dict
        :func:`cylinder_cut`'s result (or the same arrays read back from a parametrization).
    n : int
        Cells around the longest circumference; the other charts use the same spacing.
    walk : bool
        Locate the owned cells that no rasterised triangle holds by a vertical walk on the
        developed mesh (:mod:`corticonf.grid.cylinder_walk`); False leaves them copying the
        nearest covered cell (counted in ``gluing.uncovered``), the rasterised atlas alone.

    Returns
    -------
    ChartAtlas
        ``kind="cylinders"``, one periodic chart per cylinder, ``gluing`` a
        :class:`CylinderGluing`.

    Raises
    ------
    ValueError
        When ``n < 8``, or when a ghost row would reach past a neighbouring cylinder
        (:func:`short_rows` with ``depth=1``; :func:`atlas_resolution` gives the ``n`` that
        fits, the rule :mod:`corticonf.grid.kinds.cylinders` sizes with).
    """
    # imported here, not at the top: the atlas layer's registry imports this module
    from corticonf.grid.charts import ChartAtlas, ChartGrid, nearest_inside_index

    if int(n) < 8:
        raise ValueError(f"n must be >= 8 cells around the longest cylinder, got {n}")
    t0 = time.perf_counter()
    F = np.asarray(F, dtype=np.int64)
    hom = edge_topology(F)
    lab = np.asarray(cut["face_chart"], dtype=np.int64)
    Zall = np.asarray(cut["face_z"], dtype=complex)
    circ = np.asarray(cut["circumference"], dtype=np.float64)
    lows, height = cut_bands(F, hom, Zall, lab, cut["v_lo"], cut["height"], cut["critical_values"])
    ncyl = len(circ)
    faces_of = [np.flatnonzero(lab == i) for i in range(ncyl)]
    ef = hom.edge_faces
    cut_side = frame_cut_sides(F, hom, Zall, lab, circ, cut["critical_values"])
    rows = chart_rows(circ, height, n)
    pairs = cylinder_neighbours(F, lab, hom)
    short = short_rows(circ, height, pairs, n, depth=1)
    if short:
        i, j = short[0]
        need = atlas_resolution(circ, height, pairs, n, depth=1)
        raise ValueError(
            f"n={int(n)} is too coarse for this cut: the ghost row of cylinder {i} (rows of "
            f"{rows[i][3]:.4g}) reaches past cylinder {j}, only {height[j]:.4g} tall; use "
            f"n >= {need} (atlas_resolution)"
        )
    charts, cell_face, cell_bary, uncovered, flipped, walked = [], [], [], 0, 0, 0
    steps = face_steps(F, hom, Zall) if walk else None
    ghost_seen, cell_shift = [], []
    geo = []
    area3 = np.asarray(face_area, dtype=np.float64)
    # lam at the vertices, read at each cell centre by its triangle's barycentric weights
    lam_v = vertex_lam(F, Zall, area3, int(F.max()) + 1)
    for i in range(ncyl):
        nx, mrows, hx, hy = rows[i]
        ny = mrows + 2
        u0, v0 = hx / 2, lows[i] - hy / 2
        fs = faces_of[i]
        Z = Zall[fs]
        fa = np.imag(np.conj(Z[:, 1] - Z[:, 0]) * (Z[:, 2] - Z[:, 0])) / 2
        flipped += int(np.sum(fa <= 0))
        # the ring of faces across the cut sides, translated into this frame, covers most of
        # the ragged edge; the owned cells it leaves (the cut zig-zags deeper than one face,
        # or the band spans a thin band merged into other cylinders) are found by a walk;
        # half-sides of the cut with this cylinder's face first (both ways where it meets itself)
        e1 = np.flatnonzero(cut_side & (lab[ef[:, 0]] == i))
        e2 = np.flatnonzero(cut_side & (lab[ef[:, 1]] == i))
        fi = np.r_[ef[e1, 0], ef[e2, 1]]
        fo = np.r_[ef[e1, 1], ef[e2, 0]]
        eid = np.r_[e1, e2]
        vtx = hom.edges[eid, 0]
        T = Zall[fi, corner_of(F, fi, vtx)] - Zall[fo, corner_of(F, fo, vtx)]
        face_map = -np.ones((ny, nx), dtype=np.int64)
        shift_map = np.zeros((ny, nx), dtype=complex)
        bary_map = np.zeros((ny, nx, 3))
        for src_faces, src_T in ((fo, T), (fs, np.zeros(fs.size, dtype=complex))):
            # columns wrap mod nx inside rasterise: faces anywhere along u land once
            k, iy, ix, bc = rasterise(Zall[src_faces] + src_T[:, None], u0, v0, hx, hy, nx, ny)
            face_map[iy, ix] = src_faces[k]
            shift_map[iy, ix] = src_T[k]
            bary_map[iy, ix] = bc
        owned = np.zeros((ny, nx), dtype=bool)
        owned[1:-1] = True
        if walk:
            walked += _locate_owned(steps, Zall, (hx, hy), face_map, shift_map, bary_map)
        lam = np.zeros((ny, nx))
        hit = face_map >= 0
        lam[hit] = np.sum(bary_map[hit] * lam_v[F[face_map[hit]]], axis=1)
        miss = owned & (face_map < 0)
        uncovered += int(miss.sum())
        covered = face_map >= 0
        if not covered.all():
            jy, jx = nearest_inside_index(covered)
            lam, face_map, bary_map = lam[jy, jx], face_map[jy, jx], bary_map[jy, jx]
            shift_map = shift_map[jy, jx]
        lam[0], lam[-1] = lam[1], lam[-2]
        cell_face.append(face_map)
        cell_shift.append(shift_map)
        ghost_seen.append(covered.ravel().copy())
        cell_bary.append(bary_map)
        charts.append(
            ChartGrid(
                f"cylinder{i}",
                lam,
                np.ones((ny, nx), dtype=bool),
                owned,
                hx,
                hy,
                u0,
                v0,
                periodic=True,
            )
        )
        geo.append(
            ChartCut(inner=fi, outer=fo, shift=T, edge=eid, v_lo=lows[i], v_hi=lows[i] + height[i])
        )
    offsets = np.cumsum([0] + [c.lam.size for c in charts])
    mesh = CutMesh(F, hom, Zall, lab, lows, height)
    sides = [cut_sides(mesh, geo[i]) for i in range(ncyl)]
    ties, ghosts = [], []
    for i, c in enumerate(charts):
        ny, nx = c.shape
        ghost = np.r_[np.arange(nx), (ny - 1) * nx + np.arange(nx)]
        gy, gx = np.divmod(ghost, nx)
        p = (c.u0 + gx * c.hx) + 1j * (c.v0 + gy * c.hy)
        seen = (
            cell_face[i].ravel()[ghost],
            cell_bary[i].reshape(-1, 3)[ghost],
            ghost_seen[i][ghost],
        )
        frame = TieFrame(charts, offsets, lab, Zall, sides[i], circ[i], i)
        tie = tie_matrix(frame, GhostPoints(p, gy == ny - 1, *seen))
        ties.append(tie)
        ghosts.append(ghost)
    gluing = CylinderGluing(
        ties=ties,
        ghost=ghosts,
        offsets=offsets,
        faces=faces_of,
        face_z=Zall,
        face_chart=lab,
        circumference=circ,
        height=height,
        cell_face=cell_face,
        cell_bary=cell_bary,
        cell_shift=cell_shift,
        uncovered=uncovered,
        flipped=flipped,
        v_lo=lows.copy(),
        sides=sides,
    )
    log.info(
        "cylinder atlas: %d charts, %d cells, %d owned cells located by a walk past the "
        "rasterised triangles, %d uncovered (%.1f s)",
        ncyl, int(offsets[-1]), walked, uncovered, time.perf_counter() - t0,
    )  # fmt: skip
    return ChartAtlas("cylinders", charts, gluing=gluing)


def cylinder_atlas(
    basis: HolomorphicBasis, x: np.ndarray | None = None, n: int = 64, min_area: float = 1e-3
) -> ChartAtlas:
    """:func:`cylinder_charts` of :func:`cylinder_cut`: the chart atlas of a closed genus >= 2
    mesh from a :class:`~corticonf.conformal.genus.basis.HolomorphicBasis` (parameters as
    there)."""
    return cylinder_charts(basis.F, basis.area, cylinder_cut(basis, x, min_area), n)


def sample_vertices(atlas, values: np.ndarray, F: np.ndarray) -> list[np.ndarray]:
    """A per-vertex field, linear on every triangle, at every cell centre of every chart
    (ghost rows included, through their own triangles: an independent check of the tie)."""
    g = atlas.gluing
    values = np.asarray(values, dtype=np.float64)
    return [
        np.einsum("yxk,yxk->yx", values[F[fm]], bc)
        for fm, bc in zip(g.cell_face, g.cell_bary, strict=True)
    ]


def vertical_steps(atlas, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per pair of vertically adjacent owned cells of every chart, the 3D distance between
    the surface points they sample (:func:`sample_vertices`) over ``hy sqrt(lam)``: about 1
    on a conformal chart, 0 where a cell copies its neighbour's triangle, far above 1 where
    a chart does not map one to one onto the surface there."""
    X = [sample_vertices(atlas, np.asarray(V)[:, k], F) for k in range(3)]
    out = []
    for i, c in enumerate(atlas.charts):
        P = np.stack([x[i] for x in X], axis=-1)[1:-1]
        d = np.linalg.norm(P[1:] - P[:-1], axis=-1)
        lam = np.sqrt(c.lam[1:-2] * c.lam[2:-1])
        out.append((d / (c.hy * np.sqrt(lam))).ravel())
    return np.concatenate(out)
