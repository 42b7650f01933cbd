"""The pieces CDD works on, and the isophote curvature tied across seams and cuts.

:func:`corticonf.models.cdd` evolves the inpainting region part by part: each connected part
of the region on one chart (:func:`region_parts`) gets a crop of its chart with a margin of
fixed cells (:func:`crop_chart`), which the stencils never see past. :class:`Piece` holds a
part with its crop and the operators fixed for the run.

Curvature across seams and cuts
-------------------------------
``g(|kappa|)`` is a surface quantity, so a chart's cells that the atlas's exchange refreshes
(a sphere chart's overlap ring, a cylinder chart's ghost rows across a cut of a genus >= 2
surface) take it from the charts that own those points, through the same exchange that carries
``zeta`` (:meth:`~corticonf.grid.ChartAtlas.exchange`): on a cylinder chart the chart's own
stencil in a ghost row is one-sided, and CDD would move an edge lying along a cut into one
cylinder. Per crop, the *tied* cells are the refreshed cells of its band whose exchanged
values read only cells some crop computes (``trusted``: the exchange of that indicator is 1
there). They hold the other charts' curvature, and the curvature smoothing is the atlas's
heat step: the tied cells are Dirichlet data equal to the exchange of the other charts'
smoothed map, solved exactly through the capacitance matrix of the few tied cells the crops'
smoothing reads (``I - M``, ``M`` assembled once, column by column, through the exchange; two
solves per crop and step). A refreshed cell whose sources no crop computes keeps its own
chart's values. On one chart (flat, disk, rectangle, torus) nothing is tied and nothing
changes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy import ndimage
from scipy.linalg import lu_factor, lu_solve

from corticonf import operators
from corticonf.grid import ChartAtlas, ChartGrid

__all__ = [
    "KAPPA_MIN_CELLS",
    "Piece",
    "TiedInterface",
    "crop_chart",
    "curvature_diffusivity",
    "exchange_pieces",
    "isophote_curvature",
    "mean_isophote_curvature",
    "prepare_smoother",
    "region_parts",
    "region_pieces",
    "smoothed_for_curvature",
    "tied_interface",
]

#: smallest smoothing width of the isophote-curvature regularisation, in grid cells
KAPPA_MIN_CELLS = 2.0


def crop_chart(c: ChartGrid, r: np.ndarray, margin: int = 4):
    """Sub-chart around the region (plus ``margin`` fixed cells), or the whole chart.

    The CDD stencil reaches two cells, so with a margin of four the crop edges only ever see
    fixed (non-region) values and the result is that of the full chart at a fraction of the
    cost. A periodic chart is cropped only where the region does not wrap.
    """
    iy, ix = np.nonzero(r)
    ny, nx = c.shape
    y0, y1 = max(iy.min() - margin, 0), min(iy.max() + margin + 1, ny)
    x0, x1 = max(ix.min() - margin, 0), min(ix.max() + margin + 1, nx)
    if c.periodic and (y0 == 0 or x0 == 0 or y1 == ny or x1 == nx):
        return (slice(None), slice(None)), c
    sl = (slice(y0, y1), slice(x0, x1))
    sub = ChartGrid(
        c.name,
        c.lam[sl],
        c.inside[sl],
        c.owned[sl],
        c.hx,
        c.hy,
        c.u0 + x0 * c.hx,
        c.v0 + y0 * c.hy,
        periodic=False,
        weight=c.quad_weight[sl],
    )
    return sl, sub


@dataclasses.dataclass
class Piece:
    """One connected part of the region on one chart, with its crop and fixed operators."""

    k: int  # chart index
    sl: tuple  # crop of the chart
    chart: ChartGrid  # the crop as a sub-chart
    region: np.ndarray  # this part's region cells in the crop
    band: np.ndarray  # crop cells within reach of the part: the curvature smoothing's domain
    trusted: np.ndarray  # band cells this chart evolves whose kappa another chart may read
    tied: np.ndarray  # crop cells the exchange refreshes from trusted cells of other charts
    smoother: object  # solve of the curvature-smoothing heat step, or None
    interface: np.ndarray | None  # flat tied cells the smoothing of the other cells reads
    system: tuple | None  # the implicit step's stencil (set by corticonf.models.cdd)


def region_parts(c: ChartGrid, r: np.ndarray, margin: int) -> list[np.ndarray]:
    """The region of one chart split into parts more than ``2 margin`` cells apart (their crops
    do not interact); a periodic chart is kept whole."""
    if not r.any():
        return []
    if c.periodic:
        return [r]
    labels, n = ndimage.label(ndimage.binary_dilation(r, iterations=margin))
    return [r & (labels == i) for i in range(1, n + 1)]


def region_pieces(atlas: ChartAtlas, region: list, margin: int) -> list[Piece]:
    """The pieces of the region (:func:`region_parts`) with their crops, bands and ties.

    ``band`` is the part dilated by ``margin`` cells (within ``inside``); ``trusted`` is the
    part dilated by ``margin - 1`` cells less the cells the exchange refreshes, where the
    crop's own edge is out of reach of the curvature stencil. ``tied`` are the crop's
    refreshed cells whose exchanged value is read from trusted cells only: the exchange of the
    trusted indicator (:meth:`ChartAtlas.exchange`, linear with weights summing to one) is 1
    there. Those cells take the other charts' smoothed map and curvature; refreshed cells
    read from elsewhere (a region that ends at a cut or seam) keep their own chart's.
    """
    pieces = []
    for k, r in enumerate(region):
        c = atlas.charts[k]
        refreshed = atlas.refreshed_cells(k)
        for part in region_parts(c, r, margin):
            sl, sc = crop_chart(c, part, margin)
            reg = part[sl]
            band = ndimage.binary_dilation(reg, iterations=margin) & sc.inside
            near = ndimage.binary_dilation(reg, iterations=max(margin - 1, 1))
            trusted = near & sc.inside & ~refreshed[sl]
            pieces.append(Piece(k, sl, sc, reg, band, trusted, None, None, None, None))
    indicator = [np.zeros(c.shape) for c in atlas.charts]
    for pc in pieces:
        indicator[pc.k][pc.sl][pc.trusted] = 1.0
    crossing = any((atlas.refreshed_cells(pc.k)[pc.sl] & pc.chart.inside).any() for pc in pieces)
    exchanged = atlas.exchange(indicator) if crossing else indicator
    for pc in pieces:
        refreshed = atlas.refreshed_cells(pc.k)[pc.sl] & pc.chart.inside
        # within the band: the smoothing's data and every face the conductances use
        pc.tied = refreshed & pc.band & (np.abs(exchanged[pc.k][pc.sl] - 1.0) < 1e-9)
    return pieces


def prepare_smoother(pc: Piece, kappa_scale: float) -> None:
    """The piece's curvature smoother (``kappa_scale > 0``): the factorised implicit heat step
    on its band, and its interface (the tied cells that step reads)."""
    sc = pc.chart
    if kappa_scale > 0:
        # smooth only within reach of the part (kappa is needed on it and its neighbours);
        # tied cells are Dirichlet data (the other charts' smoothed map,
        # :func:`smoothed_for_curvature`)
        A = operators.laplace_beltrami_matrix(dataclasses.replace(sc, inside=pc.band))
        # smoothing length: kappa_scale on the surface, but never under KAPPA_MIN_CELLS
        # cells, where the grid is coarse for the surface (large lam) too
        h2 = (KAPPA_MIN_CELLS * min(sc.hx, sc.hy)) ** 2 * sc.lam.ravel()
        width2 = np.maximum(kappa_scale**2, h2) * ~pc.tied.ravel()
        heat_step = (sp.identity(A.shape[0], format="csc") - sp.diags(0.5 * width2) @ A).tocsc()
        pc.smoother = spla.factorized(heat_step)
        tied = pc.tied.ravel()
        reads = abs(heat_step[~tied][:, tied]).sum(axis=0).A1 > 0
        pc.interface = np.flatnonzero(tied)[reads]


def exchange_pieces(atlas: ChartAtlas, pieces: list, local: list) -> list:
    """One :meth:`ChartAtlas.exchange` of per-piece crop fields: each piece's ``local`` values
    on its trusted cells go into charts that are zero elsewhere, and every piece reads the
    exchanged charts back on its crop (its tied cells are then the other charts' values; by
    construction of ``tied`` nothing but trusted cells enters them, so this is linear in
    ``local``)."""
    full = [np.zeros(c.shape) for c in atlas.charts]
    for pc, v in zip(pieces, local, strict=True):
        full[pc.k][pc.sl][pc.trusted] = v[pc.trusted]
    ex = atlas.exchange(full)
    return [ex[pc.k][pc.sl] for pc in pieces]


@dataclasses.dataclass
class TiedInterface:
    """The tied heat step's coupling across seams and cuts, reduced to its interface.

    ``cells[i]`` are the flat crop indices of piece ``i``'s tied cells next to a cell it
    smooths itself (the only Dirichlet data its smoothing reads); ``lu`` factorises
    ``I - M``, ``M`` the map from those cells' data through every piece's smoothing to their
    exchanged values (the capacitance matrix of the tied system); None when no crop's
    smoothing reads a tied cell."""

    cells: list
    lu: tuple


def tied_interface(atlas: ChartAtlas, pieces: list) -> TiedInterface:
    """Assemble :class:`TiedInterface`: one column of ``M`` per interface cell (a unit datum,
    the piece's smoothing, one exchange)."""
    cells = [pc.interface for pc in pieces]
    offsets = np.concatenate([[0], np.cumsum([c.size for c in cells])]).astype(np.int64)
    n = int(offsets[-1])
    M = np.zeros((n, n))
    zero = [np.zeros(pc.chart.shape) for pc in pieces]
    for i, pc in enumerate(pieces):
        for j, cell in enumerate(cells[i]):
            rhs = np.zeros(pc.chart.lam.size)
            rhs[cell] = 1.0
            local = list(zero)
            local[i] = pc.smoother(rhs).reshape(pc.chart.shape)
            ex = exchange_pieces(atlas, pieces, local)
            M[:, offsets[i] + j] = np.concatenate(
                [e.ravel()[c] for e, c in zip(ex, cells, strict=True)]
            )
    return TiedInterface(cells, lu_factor(np.eye(n) - M) if n else None)


def smoothed_for_curvature(atlas, z, pieces, interface):
    """``zeta`` smoothed for the curvature, per piece (crop arrays): one implicit heat step
    ``(I - s^2/2 Delta_M) zeta_s = zeta`` per crop. Across seams and cuts (``interface`` not
    None) the step is the atlas's: the tied cells hold the other charts' ``zeta_s``, solved
    exactly through the interface's capacitance matrix (two solves per crop), then written
    from one exchange."""
    qs = [z[pc.k][pc.sl] for pc in pieces]
    if pieces[0].smoother is None:
        return [q.copy() for q in qs]
    if interface is None:
        return [pc.smoother(q.ravel()).reshape(q.shape) for pc, q in zip(pieces, qs, strict=True)]

    def solve(data):
        out = []
        for pc, q, cells, d in zip(pieces, qs, interface.cells, data, strict=True):
            rhs = np.where(pc.tied, 0.0, q).ravel()
            rhs[cells] = d
            out.append(pc.smoother(rhs).reshape(q.shape))
        return out

    out = solve([np.zeros(c.size) for c in interface.cells])
    if interface.lu is not None:
        ex = exchange_pieces(atlas, pieces, out)
        c = np.concatenate([e.ravel()[i] for e, i in zip(ex, interface.cells, strict=True)])
        d = lu_solve(interface.lu, c)
        offsets = np.cumsum([0] + [cells.size for cells in interface.cells])
        out = solve([d[a:b] for a, b in zip(offsets[:-1], offsets[1:], strict=True)])
    for pc, s, e in zip(pieces, out, exchange_pieces(atlas, pieces, out), strict=True):
        s[pc.tied] = e[pc.tied]
    return out


def isophote_curvature(atlas, z, pieces, grad_reg, coupled, interface) -> list:
    """``kappa`` per piece (crop arrays): the isophote curvature (eq. 31) of the map smoothed
    for the curvature (:func:`smoothed_for_curvature`). Across seams and cuts ``kappa`` on the
    tied cells is the other charts' (:func:`exchange_pieces`), so the faces next to a cut see
    the surface's curvature, not a one-sided stencil's. Also returns the smoothed maps."""
    qs = smoothed_for_curvature(atlas, z, pieces, interface)
    kap = [
        operators.geodesic_curvature(s, pc.chart, grad_reg=grad_reg)
        for s, pc in zip(qs, pieces, strict=True)
    ]
    if coupled:
        for pc, kk, e in zip(pieces, kap, exchange_pieces(atlas, pieces, kap), strict=True):
            kk[pc.tied] = e[pc.tied]
    return kap, qs


def curvature_diffusivity(
    atlas, z, pieces, p, grad_reg, coupled, interface, kappa_reg: float = 0.0
) -> list:
    """``g(kappa) = (kappa^2 + kappa_reg^2)^(p/2)`` per piece (crop arrays; ``|kappa|^p`` for
    ``kappa_reg = 0``), ``kappa`` the isophote curvature of :func:`isophote_curvature`."""
    kap, _ = isophote_curvature(atlas, z, pieces, grad_reg, coupled, interface)
    if kappa_reg == 0:
        return [np.abs(kk) ** p for kk in kap]
    return [(np.square(kk) + kappa_reg**2) ** (0.5 * p) for kk in kap]


def mean_isophote_curvature(atlas, z, pieces, grad_reg, coupled, interface) -> float:
    """The mean absolute isophote curvature of ``z`` over the region's evolved cells, per unit
    length of level line: ``int_D |kappa| |grad_M z_s|_M dS / int_D |grad_M z_s|_M dS`` with
    ``z_s`` the map smoothed for the curvature. By the coarea formula the numerator is the total
    absolute turning of the level lines inside ``D``, integrated over the levels, the
    denominator their total length: a curvature (1 / surface length) independent of the map's
    amplitude. 0 when the map is constant on ``D``."""
    kap, qs = isophote_curvature(atlas, z, pieces, grad_reg, coupled, interface)
    num = den = 0.0
    for pc, kk, s in zip(pieces, kap, qs, strict=True):
        cells = np.zeros(pc.region.size, dtype=bool)
        cells[pc.system[0]] = True
        cells = cells.reshape(pc.region.shape)
        length = pc.chart.quad_weight * operators.tv_density(s, pc.chart)
        num += float(np.sum((np.abs(kk) * length)[cells]))
        den += float(np.sum(length[cells]))
    return num / den if den > 0 else 0.0
