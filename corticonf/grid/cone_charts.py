"""Cone charts at the zeros of the form: an overlapping chart per zero of a cylinder atlas.

At a zero ``p0`` of order ``k`` of the holomorphic 1-form ``phi`` the flat metric ``|phi|^2``
of the cylinder charts has a cone of angle ``2 pi (k + 1)`` and their conformal factor
``lam = 1 / |phi|^2`` blows up (``~ |z - z0|^(-2k/(k+1))``): one flat cell spans the whole
star of triangles next to the zero. In the coordinate ``w`` with

(K1)  ``zeta = z - z0 = w^(k+1)``, i.e. ``phi = (k + 1) w^k dw``,

the metric ``lam_w |dw|^2`` is smooth and ``lam_w = lam |dzeta/dw|^2`` finite and positive at the
zero. Each zero gets a square grid in ``w`` (:class:`ConeChart`), overlapping the cylinders
(a Chimera / overset chart):

Development
    ``zeta`` and the branch of ``w`` over a disk round the zero
    (:mod:`corticonf.grid.cone_development`).
Grid
    Square cells of size ``h_w`` (``CONE_CELL_FACTOR`` times the cylinders' median surface cell
    size over the disk's median ``sqrt(lam_w)``: the cylinders' surface resolution), centred on
    the zero. A cell's mesh point is the face holding ``zeta = w^(k+1)`` on the cell's sheet
    and its barycentric coordinates in ``zeta``
    (:func:`~corticonf.grid.cone_development.sheet_locate`): the charts are tied through (K1)
    itself, not through each face's affine maps in ``z`` and in ``w``, which differ by the
    face's non-conformal part (a fixed mismatch at the mesh scale that refining the grid does
    not remove). ``lam_w`` is the cylinders' ``lam`` (the vertices' area ratios read at the
    point, :func:`~corticonf.grid.cylinder_raster.vertex_lam`) pulled back by
    ``|dzeta/dw|^2`` where the cylinders own cells too (``|zeta| > r_convert``), so both charts
    discretise one metric there; inside, where the cone chart alone owns cells, it blends into
    its own smooth ``lam_w`` (each developed vertex: the 3D area of its star over the star's
    ``w`` area, linear on the ``w`` triangles), finite and positive at the zero, where the
    pulled-back one vanishes. ``owned``: ``|w| <= rho_own``; ``inside``: ``|w| <= rho_own +
    2.5 h_w`` (a ghost ring two cells wide). ``rho_in`` is the developed disk's radius less one
    flat edge, so the developed faces cover ``inside``.
Ties (the atlas layer's exchange, :attr:`CylinderGluing.ties`)
    A point of the surface is one point ``zeta`` of the zero's developed disk in every chart
    (on a cylinder: affine on its face in ``z``; on the cone chart: ``w^(k+1)``). The cone
    chart's ghost ring reads the cylinders: a ring cell is its mesh point in that face's own
    cylinder frame, read by 4 x 4 cubic Lagrange of the cylinder's owned rows (past an edge:
    carried across the cut, :func:`~corticonf.grid.cylinder_gluing.cross_cut`). The cylinder
    cells within ``|zeta| < r_convert`` (``rho_convert = min(rho_own - 3 h_w, 0.7 rho_own)``),
    and the cylinders' ghost rows wherever the cone chart's stencil stays in its owned cells,
    become ghosts read from the cone chart (4 x 4 cubic Lagrange at the root ``w`` of their
    ``zeta`` on their sheet; a ghost cell no ring triangle covers, which copies its nearest
    covered neighbour's face, is read at its own ``zeta``: the neighbour's plus the offset of
    the centres), so no owned cell sees the singular ``lam`` next to the zero and no tie there
    reads across the cone's fan. A tie that reads a converted cylinder cell reads that cell's
    tie instead (one substitution: the converted cells read owned cone cells only), so every
    tie reads owned cells. Tangent vectors: the charts differ by ``zeta = w^(k+1)``, so
    components move by ``dzeta/dw = (k + 1) w^k`` (complex multiplication) at the destination
    cell (:attr:`CylinderGluing.vector_ties`).
Quadrature
    A smooth partition of unity: the cone chart weighs its owned cells by
    ``s(|zeta|) = cos^2(pi t / 2)``, ``t = (|zeta| - r_convert) / (r_own - r_convert)``
    clipped to [0, 1], the cylinders by ``1 - s`` (0 on converted cells).

The radii are flat lengths fixed by the geometry (``CONE_RADIUS_FRACTION`` of the shortest
circumference or height, or less where the walk stops being a disk; the smallest over the
zeros), not by the grid: refining the grid refines the cone chart with it, at the same radius.
The mesh -> grid -> mesh transfer reads the vertices next to the zeros from the cone charts
(:class:`ConeChartReading`).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from corticonf.grid.cone_development import (
    cone_orders,
    develop_disk,
    face_neighbourhoods,
    nearest_root,
    raster_nowrap,
    sheet_locate,
    vertex_faces,
)
from corticonf.grid.cone_stencils import smooth_weight
from corticonf.grid.cone_ties import cone_tie_matrices, copied_offset
from corticonf.grid.cylinder_raster import vertex_lam

log = logging.getLogger(__name__)

__all__ = [
    "CONE_CELL_FACTOR",
    "CONE_RADIUS_FRACTION",
    "ConeChart",
    "ConeChartReading",
    "add_cone_charts",
    "cone_reading",
    "without_cone_charts",
]

#: the flat radius of a cone chart's developed disk, as a fraction of the shortest cylinder
#: circumference or height (shrunk by 0.85 while the development is not a disk)
CONE_RADIUS_FRACTION = 0.25
#: a cone chart's cell size in surface length over the cylinders' median one
CONE_CELL_FACTOR = 1.0
_GHOST_WIDTH = 2.5  # the cone chart's ghost ring, in cells beyond rho_own
_STENCIL = 3.0  # cells a converted cylinder cell's cubic stencil needs inside rho_own
_CONVERT_FRACTION = 0.7  # rho_convert / rho_own at most: an overlap wide enough to couple
# |w| / rho_convert where lam_w starts to go from the smooth per-vertex one to the cylinders'
# pulled back (all pulled back at rho_convert, where the cylinders own cells again): the
# pulled-back lam_w vanishes at the zero (the vertex ratio there is finite, |dzeta/dw|^2 is
# 0), so the cone chart keeps its own where it alone owns cells (reports/topology.md, session 3)
_LAM_BLEND_START = 0.9


@dataclass
class ConeChart:
    """One zero's chart in ``w`` (module docstring).

    Attributes
    ----------
    vertex : int
        The zero's mesh vertex.
    order : int
        ``k``: the cone angle is ``2 pi (k + 1)``.
    chart : int
        Its index in the atlas's charts.
    verts : (s,) int ndarray
        The developed vertices.
    zeta, w : (s,) complex ndarray
        Their ``zeta = z - z0`` and ``w`` (K1).
    faces : (f,) int ndarray
        The developed faces.
    face_w : (f, 3) complex ndarray
        Their corners in ``w``.
    r_convert, r_own : float
        Flat radii: cylinder cells within ``r_convert`` are read from this chart; it owns
        ``|zeta| <= r_own``.
    cell_face : (ny, nx) int ndarray
        Mesh face whose ``w`` triangle holds each cell centre (nearest covered cell outside).
    cell_bary : (ny, nx, 3) ndarray
        The centre's barycentric coordinates in it.
    """

    vertex: int
    order: int
    chart: int
    verts: np.ndarray
    zeta: np.ndarray
    w: np.ndarray
    faces: np.ndarray
    face_w: np.ndarray
    r_convert: float
    r_own: float
    cell_face: np.ndarray
    cell_bary: np.ndarray
    face_nbrs: np.ndarray | None = None

    def locate(self, w: np.ndarray, hint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mesh faces (global) and barycentric coordinates (in ``zeta``) of points ``w`` of
        this chart through (K1) (:func:`~corticonf.grid.cone_development.sheet_locate`;
        ``hint``: the local index of the developed face whose ``w`` triangle is nearest)."""
        local, bary = sheet_locate(self.face_w, self.order + 1, w, hint, self.face_nbrs)
        return self.faces[local], bary

    def w_of(self, vertices: np.ndarray) -> np.ndarray:
        """``w`` of developed vertices (NaN for the others)."""
        v = np.asarray(vertices, dtype=np.int64).ravel()
        pos = np.clip(np.searchsorted(self.verts, v), 0, self.verts.size - 1)
        return np.where(self.verts[pos] == v, self.w[pos], np.nan + 0j)


@dataclass
class ConeChartReading:
    """``to_mesh`` at the cone points: the vertices near each zero read from its cone chart.

    The :class:`~corticonf.transfer.MeshGridTransfer` hook that
    :class:`~corticonf.grid.kinds.cones.ConeFit` fills on the cylinders alone: ``vertices``
    (the zeros and two vertex rings round them, as there), ``cones`` and :meth:`solve`, here
    the same local least-squares fit (C1)-(C3) with the cone charts' owned cells as its data
    (each cell's mesh point: its face and barycentric coordinates in the ``w`` triangle), so a
    field linear on the mesh triangles comes back exactly at ``vertices``. ``base`` is the fit
    of the cylinder charts alone, for the atlas without its cone charts
    (:func:`without_cone_charts`)."""

    fit: object
    base: object

    @property
    def vertices(self) -> np.ndarray:
        return self.fit.vertices

    @property
    def cones(self) -> np.ndarray:
        return self.fit.cones

    def solve(self, fields: list[np.ndarray], out: np.ndarray) -> np.ndarray:
        """The treated vertices' values from the cone charts' fields (the other vertices of
        ``out`` fixed, as :meth:`ConeFit.solve`)."""
        return self.fit.solve(fields, out)


def cone_reading(atlas, V: np.ndarray, F: np.ndarray, fit) -> ConeChartReading:
    """The :class:`ConeChartReading` of an atlas with cone charts: the vertices ``fit`` treats
    (:class:`~corticonf.grid.kinds.cones.ConeFit` of the cylinders alone, kept as ``base``),
    fit to the owned cells of the cone charts whose ``w`` triangle touches them."""
    from corticonf.grid.kinds.cones import assemble_fit, treated_vertices

    g = atlas.gluing
    F = np.asarray(F, dtype=np.int64)
    n = np.asarray(V).shape[0]
    S = np.zeros(n, dtype=bool)
    S[fit.vertices] = True
    star = treated_vertices(F, fit.vertices, n, 0)[1]
    chart_cells = [np.zeros(0, dtype=np.int64) for _ in atlas.charts]
    fsel, bsel, w = [], [], []
    for cc in g.cones:
        c = atlas.charts[cc.chart]
        fm = cc.cell_face.ravel()
        sel = np.flatnonzero(c.owned.ravel() & star[fm])
        chart_cells[cc.chart] = sel
        fsel.append(fm[sel])
        bsel.append(cc.cell_bary.reshape(-1, 3)[sel])
        w.append(c.lam.ravel()[sel] * c.hx * c.hy)
    own = assemble_fit(
        np.asarray(V, dtype=np.float64), F, S, star, fit.cones, chart_cells,
        np.concatenate(fsel), np.concatenate(bsel), np.concatenate(w),
    )  # fmt: skip
    return ConeChartReading(own, fit)


def add_cone_charts(atlas, V: np.ndarray, F: np.ndarray, face_area: np.ndarray):
    """The cylinder atlas with one cone chart per zero of the form (module docstring).

    Parameters
    ----------
    atlas : ChartAtlas
        A ``"cylinders"`` atlas without cone charts (:func:`corticonf.grid.cylinders.
        cylinder_charts`).
    V : (n, 3) ndarray
        Vertices (unused but for their count).
    F : (m, 3) int ndarray
        Faces.
    face_area : (m,) ndarray
        Surface area of every face (``lam_w`` = area / ``w`` area).

    Returns
    -------
    ChartAtlas or None
        The atlas with the cone charts appended (``gluing.cones`` the :class:`ConeChart`\\ s,
        ``gluing.base`` the given atlas), or None when a zero's disk cannot be developed or is
        too small for the grid (``r_convert`` under one cylinder cell): the
        caller keeps the atlas as it is.
    """
    from corticonf.grid.charts import ChartAtlas, ChartGrid, nearest_inside_index

    g = atlas.gluing
    if not atlas.topology.glued or getattr(g, "face_z", None) is None:
        raise ValueError(f"cone charts go on a genus >= 2 'cylinders' atlas, not {atlas.kind!r}")
    if getattr(g, "cones", None):
        raise ValueError("the atlas already has cone charts")
    F = np.asarray(F, dtype=np.int64)
    if np.shape(face_area) != (len(F),) or len(F) != len(g.face_z):
        raise ValueError(
            f"the atlas was cut from {len(g.face_z)} faces; got {len(F)} faces and "
            f"{np.shape(face_area)} face areas"
        )
    n = int(np.asarray(V).shape[0])
    Z = np.asarray(g.face_z, dtype=complex)
    cones, orders = cone_orders(F, Z, n)
    if cones.size == 0:
        return None
    ncyl = len(atlas.charts)
    cyl = atlas.charts
    h = max(max(c.hx, c.hy) for c in cyl)
    # the cylinders' surface resolution: median surface cell size of the owned cells
    s_cyl = float(np.median(np.concatenate([np.sqrt(c.lam[c.owned]) for c in cyl]))) * h
    vf = vertex_faces(F, n)
    r_max = CONE_RADIUS_FRACTION * float(min(g.circumference.min(), g.height.min()))
    area3 = np.asarray(face_area, dtype=np.float64)
    stars = []
    for v0, k in zip(cones.tolist(), orders.tolist(), strict=True):
        radius, star = r_max, None
        for _ in range(8):
            star, stop = develop_disk(F, Z, vf, v0, k + 1, radius)
            if star is not None:
                break
            # shrink inside where the walk stopped being a disk (nearest faces first)
            radius = 0.95 * (stop if np.isfinite(stop) and stop < radius else radius)
        if star is None:
            log.warning("cone charts: the disk round zero %d does not develop; none built", v0)
            return None
        stars.append((v0, k, radius, star))
    # one radius for all zeros (the smallest developed one): the same geometry everywhere
    radius = min(s[2] for s in stars)
    specs = []
    for v0, k, _, star in stars:
        k1 = k + 1
        fw = star["face_w"]
        wa = np.abs(np.imag(np.conj(fw[:, 1] - fw[:, 0]) * (fw[:, 2] - fw[:, 0]))) / 2
        lam_f = area3[star["faces"]] / np.maximum(wa, 1e-300)
        # the largest flat edge of the disk: the developed faces cover |zeta| < radius - edge
        zf = Z[star["faces"]]
        edge = float(np.abs(zf - np.roll(zf, 1, axis=1)).max())
        r_in = radius - edge
        hw = CONE_CELL_FACTOR * s_cyl / np.sqrt(float(np.median(lam_f)))
        rho_in = max(r_in, 0.0) ** (1.0 / k1)
        rho_own = rho_in - _GHOST_WIDTH * hw
        rho_conv = min(rho_own - _STENCIL * hw, _CONVERT_FRACTION * rho_own)
        if rho_conv <= 0 or rho_conv**k1 < h:
            log.warning(
                "cone charts: the disk round zero %d (flat radius %.3g) takes under one cell "
                "of the grid (%.3g); none built",
                v0, r_in, h,
            )  # fmt: skip
            return None
        specs.append((v0, k, star, lam_f, hw, rho_in, rho_own, rho_conv))
    lam_zv = vertex_lam(F, Z, area3, n)
    # cone charts
    cone_grids, cone_info = [], []
    for ci, (v0, k, star, _, hw, rho_in, rho_own, rho_conv) in enumerate(specs):
        half = int(np.ceil(rho_in / hw)) + 3
        size = 2 * half
        u0 = -(half - 0.5) * hw
        kf, iy, ix, bc = raster_nowrap(star["face_w"], u0, hw, size, size)
        face_map = -np.ones((size, size), dtype=np.int64)
        lam = np.zeros((size, size))
        bary = np.zeros((size, size, 3))
        # lam_w per vertex, the 3D area of its star over the star's w area, linear on each w
        # triangle: the area ratio of one w triangle jumps by up to e^6 between neighbours in
        # the zero's first rings (the w-affine triangles are far from conformal there)
        fw = star["face_w"]
        wa = np.abs(np.imag(np.conj(fw[:, 1] - fw[:, 0]) * (fw[:, 2] - fw[:, 0]))) / 2
        pos = np.searchsorted(star["verts"], F[star["faces"]])
        a3 = np.bincount(pos.ravel(), np.repeat(area3[star["faces"]], 3), star["verts"].size)
        aw = np.bincount(pos.ravel(), np.repeat(wa, 3), star["verts"].size)
        lam_v = a3 / np.maximum(aw, 1e-300)
        lam_smooth = np.sum(bc * lam_v[pos[kf]], axis=1)
        # the cells' mesh points through (K1) itself, not the faces' affine maps in w: then
        # the cylinders' metric lam |dzeta|^2 pulls back exactly and both charts discretise
        # one metric where both own cells (the affine maps differ by each face's
        # non-conformal part, a fixed mesh-scale mismatch the grid cannot refine away)
        k1 = k + 1
        nbrs = face_neighbourhoods(pos)
        wc = (u0 + hw * ix) + 1j * (u0 + hw * iy)
        fl, bz = sheet_locate(fw, k1, wc, kf, nbrs)
        # the cylinders' own lam at the point, pulled back by |dzeta/dw|^2
        lam_z = np.sum(bz * lam_zv[F[star["faces"][fl]]], axis=1)
        lam_pull = lam_z * np.abs(k1 * wc ** (k1 - 1)) ** 2
        # inside r_convert the cone chart alone owns: the smooth per-vertex lam_w there (the
        # faces' own ratios jump next to the zero), the pulled-back one where both own
        t = smooth_weight(np.abs(wc), _LAM_BLEND_START * rho_conv, rho_conv)
        lam[iy, ix] = t * lam_smooth + (1.0 - t) * lam_pull
        face_map[iy, ix] = star["faces"][fl]
        bary[iy, ix] = bz
        U, W = np.meshgrid(u0 + hw * np.arange(size), u0 + hw * np.arange(size))
        r = np.hypot(U, W)
        inside = r <= rho_in
        owned = r <= rho_own
        covered = face_map >= 0
        if not covered[inside].all():
            log.warning("cone charts: the developed faces miss cells of zero %d; none built", v0)
            return None
        jy, jx = nearest_inside_index(covered)
        lam, face_map, bary = lam[jy, jx], face_map[jy, jx], bary[jy, jx]
        weight = np.where(owned, smooth_weight(r ** (k + 1), rho_conv ** (k + 1),
                                                rho_own ** (k + 1)), 0.0)  # fmt: skip
        chart = ChartGrid(f"cone{ci}", lam, inside, owned, hw, hw, u0, u0, weight=weight)
        cone_grids.append(chart)
        cone_info.append(
            ConeChart(
                vertex=int(v0),
                order=int(k),
                chart=ncyl + ci,
                verts=star["verts"],
                zeta=star["zeta"],
                w=star["w"],
                faces=star["faces"],
                face_w=star["face_w"],
                r_convert=float(rho_conv ** (k + 1)),
                r_own=float(rho_own ** (k + 1)),
                cell_face=face_map,
                cell_bary=bary,
                face_nbrs=nbrs,
            )
        )
    # which cylinder cells each cone chart takes over, and their w
    offsets = np.cumsum([0] + [c.lam.size for c in list(cyl) + cone_grids])
    new_owned = [c.owned.copy() for c in cyl]
    cyl_weight = [c.owned.astype(np.float64) for c in cyl]
    converted = []  # (chart, flat cells, cone, w)
    for cc in cone_info:
        in_star = np.zeros(len(F), dtype=bool)
        in_star[cc.faces] = True
        for i, c in enumerate(cyl):
            fm = g.cell_face[i].ravel()
            bc = g.cell_bary[i].reshape(-1, 3)
            cells = np.flatnonzero(in_star[fm])
            if cells.size == 0:
                continue
            idx = np.searchsorted(cc.verts, F[fm[cells]])  # every corner is developed
            zc = np.sum(bc[cells] * cc.zeta[idx], axis=1)
            zc = zc + copied_offset(c, g, i, cells, Z[fm[cells]], bc[cells])
            r = np.abs(zc)
            near = r < cc.r_own
            wgt = 1.0 - smooth_weight(r[near], cc.r_convert, cc.r_own)
            flat_w = cyl_weight[i].reshape(-1)
            flat_w[cells[near]] = np.minimum(flat_w[cells[near]], wgt)
            # the same mesh point (face and barycentric coordinates) in the w triangle of its
            # face: what the cone chart's cells sample (its rasterised w triangles), so a
            # field linear on the mesh triangles passes exactly, up to the interpolation
            wc = nearest_root(zc, cc.order + 1, np.sum(bc[cells] * cc.w[idx], axis=1))
            # owned cells within r_convert, and the ghost rows (tied across the cut, where the
            # tie next to a zero reads across the cone's fan) wherever the cone chart's
            # stencil stays in its owned cells
            hw = cone_grids[cc.chart - ncyl].hx
            rho_lim = cc.r_own ** (1.0 / (cc.order + 1)) - _STENCIL * hw
            conv = (r < cc.r_convert) | (~c.owned.ravel()[cells] & (np.abs(wc) < rho_lim))
            if not conv.any():
                continue
            wc = wc[conv]
            flat_o = new_owned[i].reshape(-1)
            flat_o[cells[conv]] = False
            flat_w[cells[conv]] = 0.0
            converted.append((i, cells[conv], cc, wc))
    # a cylinder cell two disks claim (two zeros closer than two disk radii) goes to the
    # zero it is nearer to (in |w|: the disks are alike)
    best: dict = {}
    for a, (i, cells, _, wc) in enumerate(converted):
        for cell, r in zip(cells.tolist(), np.abs(wc).tolist(), strict=True):
            if (i, cell) not in best or r < best[(i, cell)][1]:
                best[(i, cell)] = (a, r)
    for a, (i, cells, cc, wc) in enumerate(converted):
        keep = np.array([best[(i, cell)][0] == a for cell in cells.tolist()], dtype=bool)
        converted[a] = (i, cells[keep], cc, wc[keep])
    # cylinder charts with their converted cells no longer owned
    charts = [
        dataclasses.replace(c, owned=o, weight=wt)
        for c, o, wt in zip(cyl, new_owned, cyl_weight, strict=True)
    ]
    charts += cone_grids
    ghosts, ties, vties, conv_global = cone_tie_matrices(
        g, cyl, charts, cone_info, converted, offsets
    )
    glue = dataclasses.replace(
        g,
        ties=ties,
        ghost=ghosts,
        offsets=offsets,
        cones=cone_info,
        base=atlas,
        vector_ties=vties,
    )
    out = ChartAtlas(atlas.kind, charts, gluing=glue)
    log.info(
        "cone charts: %d zeros, %s cells each, %d cylinder cells read from them",
        len(cone_info),
        "/".join(f"{c.shape[0]}x{c.shape[1]}" for c in cone_grids),
        int(conv_global.sum()),
    )
    return out


def without_cone_charts(atlas):
    """The cylinder charts alone (the atlas :func:`add_cone_charts` was given), or ``atlas``
    itself when it has no cone charts."""
    base = getattr(atlas.gluing, "base", None)
    return atlas if base is None else base
