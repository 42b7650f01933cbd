"""How the cylinder charts of a genus >= 2 atlas are glued, and points carried across the cuts.

:class:`CylinderGluing` is what a ``"cylinders"`` :class:`~corticonf.grid.ChartAtlas` keeps
(:mod:`corticonf.grid.cylinders` builds it); :class:`CutSides` the sides of the cut on the two
edges of one chart, with the translation ``T`` of each (``dz`` is the same 1-form on both sides
of a critical leaf, so the two cylinders' flat frames differ by ``p -> p - T`` there).

Points across the cuts (:func:`cross_cut`): a point past an edge is carried through the cut
side the vertical line through it meets first coming from the band (:func:`vertical_side`,
``q = p + m c - T``, ``m c`` the whole turns of the circumference between the point and the
side's developed frame). That side agrees with a walk through the developed mesh also next to
the zeros, where the nearest side (:func:`nearest_side`, the rule of the first ghost rows,
:mod:`corticonf.grid.cylinder_ties`) can lie on the other segment of the leaf when the mesh cut
zig-zags about the level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from corticonf.conformal.genus.develop import corner_of

__all__ = [
    "ChartCut",
    "CutMesh",
    "CutSides",
    "CylinderGluing",
    "cross_cut",
    "cut_bands",
    "cut_sides",
    "nearest_side",
    "vertical_side",
]


@dataclass
class CylinderGluing:
    """How the charts of a cylinder atlas are glued (kept on :attr:`ChartAtlas.gluing`).

    Attributes
    ----------
    ties : list of scipy.sparse.csr_matrix
        Per chart ``i``, ``(n_ghost_i, N)``: ghost values of chart ``i`` (its flat indices
        ``ghost[i]``, in that order) from the concatenated C-order fields of all charts
        (``offsets``), reading owned cells only.
    ghost : list of ndarray
        Flat indices of each chart's ghost cells (its first and last row).
    offsets : ndarray
        ``offsets[i]`` is where chart ``i`` starts in the concatenated vector.
    faces : list of ndarray
        Mesh faces of each cylinder.
    face_z : (m, 3) complex ndarray
        Per-corner flat coordinates of every face in its own cylinder's frame (the chart's
        ``u + i v``; ``u`` not yet reduced mod the circumference).
    face_chart : (m,) int ndarray
        Cylinder of every face.
    circumference, height : ndarray
        Per cylinder.
    cell_face, cell_bary : list of ndarray
        Per chart, (ny, nx) mesh face whose triangle holds the cell centre and (ny, nx, 3) the
        centre's barycentric coordinates in it (ghost rows: the neighbouring cylinder's
        triangle translated across the cut; cells no triangle covered copy the nearest covered
        cell's). ``vertex_values[F[cell_face]] . cell_bary`` samples a per-vertex field.
    uncovered : int
        Owned cells no triangle covered.
    flipped : int
        Negatively oriented developed triangles, over all charts.
    v_lo : ndarray
        Per cylinder, the lower critical level (its owned band is
        ``[v_lo, v_lo + height]``).
    sides : list of CutSides
        Per chart, the sides of the cut on its two edges (:class:`CutSides`): what
        :func:`cross_cut` and the ties read.
    cones : list of ConeChart, optional
        The cone charts at the zeros (:mod:`corticonf.grid.cone_charts`), after the
        cylinder charts in the atlas; None without them. ``faces``, ``circumference``,
        ``height``, ``cell_face``, ``cell_bary``, ``v_lo`` and ``sides`` stay per cylinder;
        ``ties``, ``ghost`` and ``offsets`` cover every chart.
    base : ChartAtlas, optional
        With cone charts: the cylinder charts alone (what the cone charts were added to).
    vector_ties : list of scipy.sparse.csr_matrix, optional
        With cone charts: ``ties`` for tangent vectors ``X^1 + i X^2`` (complex weights: the
        Jacobian of the chart change at each ghost cell); None: the charts differ by
        translations and ``ties`` serve vectors too.
    cell_shift : list of ndarray, optional
        Per chart, (ny, nx) complex: the translation of each cell's face (``cell_face``) from
        its own cylinder's frame into this chart's (0 on the chart's own faces, a cut's
        translation on the ring across it); a copied cell's is its source's, so
        ``centre - (face point + shift)`` is how far a copy lies from the point it names.
    """

    ties: list
    ghost: list
    offsets: np.ndarray
    faces: list
    face_z: np.ndarray
    face_chart: np.ndarray
    circumference: np.ndarray
    height: np.ndarray
    cell_face: list
    cell_bary: list
    uncovered: int
    flipped: int
    v_lo: np.ndarray | None = None
    sides: list | None = None
    cones: list | None = None
    base: object = None
    vector_ties: list | None = None
    cell_shift: list | None = None


@dataclass
class CutSides:
    """The sides of the cut on the two edges of one chart, in that chart's frame.

    Attributes
    ----------
    za, zb : (s,) complex ndarray
        End points of every side that carries the chart across a critical leaf (``u`` not
        reduced mod the circumference).
    shift : (s,) complex ndarray
        The translation ``T`` of that side: a point ``p`` just across it is ``q = p - T`` in
        the neighbour's frame (the two developed positions of the side's end point differ by
        ``T``; ``dz`` is the same 1-form on both sides).
    chart : (s,) int ndarray
        The neighbour cylinder across the side.
    top : (s,) bool ndarray
        Whether the side lies on the chart's upper edge ``v = v_hi`` (else ``v = v_lo``).
    ring_faces : (r,) int ndarray
        Faces of the other cylinders across every cut side of this chart (the ring of
        triangles rasterised for ``lam`` and the ghost rows).
    ring_shift : (r,) complex ndarray
        Their translation into this chart's frame (``face_z[ring_faces] + ring_shift``).
    """

    za: np.ndarray
    zb: np.ndarray
    shift: np.ndarray
    chart: np.ndarray
    top: np.ndarray
    ring_faces: np.ndarray
    ring_shift: np.ndarray


@dataclass(frozen=True, eq=False)
class CutMesh:
    """The developed mesh that every chart's cut sides are read from.

    Attributes
    ----------
    F : (m, 3) int ndarray
        Faces.
    hom : object
        ``edges`` (ne, 2) and ``edge_faces`` (ne, 2) of the closed mesh
        (:func:`corticonf.grid.cylinders.edge_topology`).
    face_z : (m, 3) complex ndarray
        Per-corner flat coordinates of every face in its own cylinder's frame.
    face_chart : (m,) int ndarray
        Cylinder of every face.
    v_lo, height : (k,) ndarray
        Per cylinder, its lower critical level and its height.
    """

    F: np.ndarray
    hom: object
    face_z: np.ndarray
    face_chart: np.ndarray
    v_lo: np.ndarray
    height: np.ndarray


@dataclass(frozen=True, eq=False)
class ChartCut:
    """The half-sides of the cut that have one face in a given chart.

    Attributes
    ----------
    inner, outer : (s,) int ndarray
        Per half-side, the chart's own face and the face of the other cylinder.
    shift : (s,) complex ndarray
        The translation ``T`` between the two developed positions of the side's first vertex
        (the chart's minus the other's).
    edge : (s,) int ndarray
        The mesh edge of the side.
    v_lo, v_hi : float
        The chart's two critical levels (its owned band).
    """

    inner: np.ndarray
    outer: np.ndarray
    shift: np.ndarray
    edge: np.ndarray
    v_lo: float
    v_hi: float


def _wrap(d: np.ndarray) -> np.ndarray:
    """Level differences moved into ``[-1/2, 1/2)`` (levels are defined mod 1: the form's
    imaginary periods are integers)."""
    return (np.asarray(d) + 0.5) % 1.0 - 0.5


def cut_bands(
    F: np.ndarray,
    hom,
    face_z: np.ndarray,
    face_chart: np.ndarray,
    v_lo: np.ndarray,
    height: np.ndarray,
    critical_values: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Owned bands of the charts that meet where the mesh's cut between cylinders lies.

    A cylinder's band ``[v_lo, v_lo + height]`` is the band between two consecutive critical
    levels that holds its faces. Where two critical levels lie closer than the mesh's faces
    are tall (a band between them too thin to hold a face: its faces were merged into the
    cylinders on either side), the cylinders on either side of that thin band are glued to
    each other, across it, and their bands leave a gap: a ghost row read across the cut lands
    in that gap, outside the neighbour's owned rows. Here every edge of a chart is moved to
    the level of the cut it actually meets: the edges that meet along the sides of the mesh
    between two cylinders (one's upper edge, the other's lower) are joined into classes
    (union-find), each class takes the critical level nearest to the median level of its sides
    (mod 1), and a chart edge takes its class's level (the lift nearest to where it was). An
    edge whose level does not change keeps its value bit for bit (every band of a cut with no
    such thin band).

    Parameters
    ----------
    F : (m, 3) int ndarray
        Faces.
    hom : object
        ``edges`` and ``edge_faces`` (:func:`corticonf.grid.cylinders.edge_topology`).
    face_z : (m, 3) complex ndarray
        Per-corner flat coordinates of every face in its own cylinder's frame.
    face_chart : (m,) int ndarray
        Cylinder of every face.
    v_lo, height : (k,) ndarray
        Per cylinder, its band from the cut.
    critical_values : (c,) ndarray
        The critical levels (mod 1).

    Returns
    -------
    v_lo, height : (k,) ndarray
        The bands (copies).

    Raises
    ------
    ValueError
        When a band would close (a cut that puts a cylinder's two edges on one level).
    """
    lab = np.asarray(face_chart, dtype=np.int64)
    lows = np.array(v_lo, dtype=np.float64)
    height = np.array(height, dtype=np.float64)
    highs = lows + height
    crit = np.asarray(critical_values, dtype=np.float64).ravel()
    k = len(lows)
    ef = hom.edge_faces
    e = np.flatnonzero(lab[ef[:, 0]] != lab[ef[:, 1]])
    if e.size == 0 or crit.size == 0:
        return lows, height
    ends = []
    for f in (ef[e, 0], ef[e, 1]):
        c = lab[f]
        v = 0.5 * (
            face_z[f, corner_of(F, f, hom.edges[e, 0])].imag
            + face_z[f, corner_of(F, f, hom.edges[e, 1])].imag
        )
        top = np.abs(v - highs[c]) < np.abs(v - lows[c])
        ends.append((2 * c + top, v))
    (na, va), (nb, _) = ends
    # an interface: one chart's upper edge meets the other's lower edge (else a side inside
    # a strip of the cut, next to a zero)
    keep = (na % 2) != (nb % 2)
    na, nb, va = na[keep], nb[keep], va[keep]
    parent = np.arange(2 * k)

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in set(zip(na.tolist(), nb.tolist(), strict=True)):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    cls = np.array([root(x) for x in range(2 * k)])
    side_cls = cls[na]
    moved = np.zeros(k, dtype=bool)
    for r in np.unique(side_cls):
        lv = va[side_cls == r]
        med = lv[0] + np.median(_wrap(lv - lv[0]))
        level = crit[np.argmin(np.abs(_wrap(crit - med)))]
        for node in np.flatnonzero(cls == r):
            edges = highs if node % 2 else lows
            c = node // 2
            new = edges[c] + _wrap(level - edges[c])
            if abs(new - edges[c]) > 1e-9:
                edges[c] = new
                moved[c] = True
    if np.any(highs <= lows):
        raise ValueError("the cut closes a cylinder's band (its two edges on one level)")
    height[moved] = highs[moved] - lows[moved]
    return lows, height


def cut_sides(mesh: CutMesh, cut: ChartCut) -> CutSides:
    """The :class:`CutSides` of one chart from its half-sides of the cut.

    Keeps the sides that carry the chart across a critical leaf (their midpoint, moved into
    the neighbour's frame, lies at the neighbour's opposite edge), which drops the sides inside
    a strip of the cut.

    Parameters
    ----------
    mesh : CutMesh
    cut : ChartCut

    Returns
    -------
    CutSides
    """
    F, hom, Zall, lab = mesh.F, mesh.hom, mesh.face_z, mesh.face_chart
    lows, height = mesh.v_lo, mesh.height
    fi, fo, T, eid = cut.inner, cut.outer, cut.shift, cut.edge
    vlo, vhi = cut.v_lo, cut.v_hi
    ea, eb = hom.edges[eid, 0], hom.edges[eid, 1]
    # boundary sides: midpoint in this frame, which edge (bottom / top) they lie on
    zi = Zall[fi]
    mid_v = zi.imag.mean(axis=1)
    top = np.abs(mid_v - vhi) < np.abs(mid_v - vlo)
    # a side of the cut carries the chart across a leaf: its midpoint, moved into the
    # neighbour's frame, lies at the neighbour's opposite edge (drops sides inside a strip)
    jn = lab[fo]
    qv = mid_v - T.imag
    lo_j, hi_j = np.asarray(lows)[jn], np.asarray(lows)[jn] + height[jn]
    lands_low = np.abs(qv - lo_j) < np.abs(qv - hi_j)
    valid = np.where(top, lands_low, ~lands_low) & (
        np.minimum(np.abs(qv - lo_j), np.abs(qv - hi_j)) < 0.25 * height[jn]
    )
    k = np.flatnonzero(valid)
    return CutSides(
        za=Zall[fi[k], corner_of(F, fi[k], ea[k])],
        zb=Zall[fi[k], corner_of(F, fi[k], eb[k])],
        shift=T[k],
        chart=jn[k],
        top=top[k],
        ring_faces=fo,
        ring_shift=T,
    )


def nearest_side(
    sides: CutSides, wrap: float, p: np.ndarray, is_top: bool, i: int = 0
) -> np.ndarray:
    """The cut side of one edge nearest to every point (point to segment, periodic in ``u``).

    Parameters
    ----------
    sides : CutSides
        The chart's cut sides.
    wrap : float
        The chart's circumference.
    p : (k,) complex ndarray
        Points in the chart's frame.
    is_top : bool
        The upper edge (else the lower one).
    i : int
        The chart (for the error message).

    Returns
    -------
    (k,) int ndarray
        Indices into ``sides``.
    """
    sel = np.flatnonzero(sides.top == is_top)
    if sel.size == 0:
        raise ValueError(f"cylinder {i} has no neighbour across an edge")  # pragma: no cover
    za, zb = sides.za[sel], sides.zb[sel]
    seg = zb - za
    seg2 = np.maximum(np.abs(seg) ** 2, 1e-300)
    out = np.empty(p.size, dtype=np.int64)
    step = max(1, 2**20 // sel.size)  # bounded memory for many points
    for a in range(0, p.size, step):
        d = p[a : a + step, None] - za[None, :]
        d = ((d.real + wrap / 2) % wrap - wrap / 2) + 1j * d.imag
        tpar = np.clip((d * np.conj(seg)).real / seg2, 0, 1)
        out[a : a + step] = sel[np.argmin(np.abs(d - tpar * seg), axis=1)]
    return out


def vertical_side(
    sides: CutSides, wrap: float, p: np.ndarray, is_top: bool, i: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cut side of one edge that the vertical line through each point ``p`` crosses first
    coming from the band (the largest crossing ``v`` on the lower edge, the smallest on the
    upper one; a vertical side counts by its end nearer the band), and the whole turns ``m``
    of the circumference ``wrap`` that put ``p + m wrap`` over that side in the frame the
    sides are given in. A point over no side's ``u`` interval (none on a closed cut) takes the
    nearest side (:func:`nearest_side`).

    Returns
    -------
    side, m : (k,) int ndarray
    gap : (k,) bool ndarray
        Points over no side (next to a zero, where a side of the mesh cut joins the wrong
        edges and is left out of :class:`CutSides`): ``side`` is then the nearest one.
    """
    sel = np.flatnonzero(sides.top == is_top)
    if sel.size == 0:
        raise ValueError(f"cylinder {i} has no neighbour across an edge")  # pragma: no cover
    za, zb = sides.za[sel], sides.zb[sel]
    left = za.real <= zb.real
    ua = np.where(left, za.real, zb.real)
    width = np.abs(zb.real - za.real)
    va = np.where(left, za.imag, zb.imag)
    vb = np.where(left, zb.imag, za.imag)
    inner = np.minimum(va, vb) if is_top else np.maximum(va, vb)
    side = np.empty(p.size, dtype=np.int64)
    m = np.empty(p.size, dtype=np.int64)
    gap = np.zeros(p.size, dtype=bool)
    step = max(1, 2**20 // sel.size)
    eps = 1e-12 * wrap
    for a in range(0, p.size, step):
        pu = p.real[a : a + step, None]
        d = np.mod(pu - ua[None, :], wrap)
        d = np.where(d > wrap - eps, d - wrap, d)  # round-off just left of a side's start
        over = (d >= -eps) & (d <= width[None, :] + eps)
        t = np.clip(d / np.maximum(width, 1e-300)[None, :], 0.0, 1.0)
        vc = np.where(width[None, :] > eps, va + t * (vb - va), inner[None, :])
        score = np.where(over, vc if is_top else -vc, np.inf)
        best = np.argmin(score, axis=1)
        rows = np.arange(best.size)
        side[a : a + step] = sel[best]
        m[a : a + step] = np.rint((ua[best] + d[rows, best] - pu[:, 0]) / wrap)
        none = ~over.any(axis=1)
        if none.any():
            k = np.flatnonzero(none) + a
            near = nearest_side(sides, wrap, p[k], is_top, i)
            side[k] = near
            m[k] = np.rint((sides.za[near].real - p.real[k]) / wrap)
            gap[k] = True
    return side, m, gap


def cross_cut(gluing: CylinderGluing, i: int, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of chart ``i`` beyond its owned band, carried across the cut once.

    A point ``p = u + i v`` (complex, chart ``i``'s frame) with ``v > v_hi`` (``v < v_lo``)
    is the surface point reached by going vertically across the critical leaf of the upper
    (lower) edge: it is read through the cut side that the vertical line through ``p`` crosses
    first coming from the band (:func:`vertical_side`: the side below or above ``p``, on the
    right segment of the leaf also next to a zero, where the nearest side, the ghost rows'
    rule, can lie on the other segment when the mesh cut zig-zags about the level) as
    ``q = p + m c - T`` in the neighbour chart ``j`` of that side (``m c`` the whole turns of
    the circumference ``c`` between ``p`` and the side's frame). Points inside the band are
    returned unchanged (``j = i``). One crossing: ``q`` may still lie beyond ``j``'s band
    (a point more than a cylinder's height away); :meth:`CylinderSampler.locate` repeats.

    Parameters
    ----------
    gluing : CylinderGluing
        :attr:`ChartAtlas.gluing` of a ``"cylinders"`` atlas.
    i : int
        The chart the points are given in.
    p : (k,) complex ndarray
        Points in chart ``i``'s frame.

    Returns
    -------
    j : (k,) int ndarray
        The chart each point is given in afterwards.
    q : (k,) complex ndarray
        The points in chart ``j``'s frame.
    """
    if gluing.sides is None:
        raise ValueError("this gluing has no cut sides (made before cross_cut existed)")
    p = np.asarray(p, dtype=complex).ravel()
    lo = float(gluing.v_lo[i])
    hi = lo + float(gluing.height[i])
    j = np.full(p.size, int(i), dtype=np.int64)
    q = p.copy()
    sides = gluing.sides[i]
    for is_top, sel in ((True, p.imag > hi), (False, p.imag < lo)):
        idx = np.flatnonzero(sel)
        if idx.size:
            wrap = float(gluing.circumference[i])
            s, m, _ = vertical_side(sides, wrap, p[idx], is_top, i)
            j[idx] = sides.chart[s]
            q[idx] = p[idx] + m * wrap - sides.shift[s]
    return j, q
