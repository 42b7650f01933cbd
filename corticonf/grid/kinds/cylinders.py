"""Cylinders (genus >= 2): one periodic chart per cylinder of a holomorphic 1-form, glued.

The charts and their gluing are :mod:`corticonf.grid.cylinders`: each chart is periodic in
``u`` (its circumference) with one ghost row below and above its owned rows, and the ghost rows
are tied across the cuts to the other charts' owned cells (:attr:`CylinderGluing.ties`; every
exchange order and ring alike: the tie is cubic and reads owned cells only; tangent vector
components carry over unchanged, the charts differing by translations). From a mesh: the
resolution counts cells around the longest cylinder (the edge-length rule in flat units of the
form, capped by the memory budget; raised where a thin cylinder would not hold the rows its
neighbours' stencils read across the cut, :func:`~corticonf.grid.cylinders.atlas_resolution`,
and an :class:`~corticonf.errors.InputError` where the budget does not allow it), per-vertex
fields move onto the grids piecewise-linearly (each cell centre's triangle, ghost rows
included) in every transfer mode and back by bilinear sampling, except at the cone points.
Each zero of the form gets a cone chart in ``w = (z - z0)^(1/(k+1))`` overlapping the
cylinders (:mod:`corticonf.grid.cone_charts`: the cylinder cells next to the zero become
ghosts tied to it, its ghost ring is tied to the cylinders, all in the same tie matrices), and
the vertices next to the zeros are read back from the cone charts by the local fit of
:mod:`corticonf.grid.kinds.cones`; where the grid is too coarse for a cone chart the atlas
keeps the cylinders alone and that fit reads their cells.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from corticonf.errors import InputError
from corticonf.grid.cone_charts import add_cone_charts, cone_reading
from corticonf.grid.cylinder_gluing import cut_bands
from corticonf.grid.cylinders import (
    atlas_resolution,
    chart_rows,
    cylinder_charts,
    cylinder_neighbours,
    edge_topology,
    short_rows,
)
from corticonf.grid.kinds.cones import cone_fit
from corticonf.grid.kinds.raster import Raster
from corticonf.grid.topology import (
    ChartBuild,
    ChartDrawing,
    Resolution,
    ResolutionRequest,
    Topology,
    register_kind,
)

log = logging.getLogger(__name__)

__all__ = [
    "CYLINDERS",
    "CylindersDrawing",
    "CylindersTopology",
    "tie_ghost_rows",
    "tie_ghost_vectors",
]


def tie_ghost_rows(atlas, out: list, cells) -> list:
    """Ghost rows of a cylinder atlas from the tie matrices, in place in ``out`` (``cells``:
    per chart, the only cells to refresh, or None)."""
    g = atlas.gluing
    full = np.concatenate([f.ravel() for f in out])
    for i, f in enumerate(out):
        vals = g.ties[i] @ full
        flat = f.reshape(-1)
        idx = g.ghost[i]
        if cells is not None:
            sel = np.asarray(cells[i], dtype=bool).reshape(-1)[idx]
            idx, vals = idx[sel], vals[sel]
        flat[idx] = vals
    return out


def tie_ghost_vectors(atlas, out: list, cells) -> list:
    """Ghost cells of tangent vector fields ``(X^1, X^2)`` per chart from the complex vector
    ties (cone charts: the components move by the chart change's ``dzeta/dw``,
    :mod:`corticonf.grid.cone_charts`), in place in ``out``."""
    g = atlas.gluing
    full = np.concatenate([(a + 1j * b).ravel() for a, b in out])
    for i, (a, b) in enumerate(out):
        vals = g.vector_ties[i] @ full
        idx = g.ghost[i]
        if cells is not None:
            sel = np.asarray(cells[i], dtype=bool).reshape(-1)[idx]
            idx, vals = idx[sel], vals[sel]
        a.reshape(-1)[idx] = vals.real
        b.reshape(-1)[idx] = vals.imag
    return out


def _fit_rows(F: np.ndarray, area: np.ndarray, cut: dict, n: int, cap: int) -> int:
    """``n``, or the fewest cells round the longest cylinder above it at which every row the
    stencils read across the cuts lands in the neighbour's owned rows
    (the bands of :func:`~corticonf.grid.cylinder_gluing.cut_bands`;
    :func:`~corticonf.grid.cylinders.atlas_resolution`, depth
    :data:`~corticonf.grid.cylinders.STENCIL_DEPTH`: a cylinder thinner than 1.5 rows of its
    neighbour is crossed by that neighbour's stencil). Raises :class:`InputError` when that
    exceeds ``cap`` (the memory budget and ``max_resolution``)."""
    hom = edge_topology(F)
    circ = cut["circumference"]
    _, height = cut_bands(
        F, hom, cut["face_z"], cut["face_chart"], cut["v_lo"], cut["height"],
        cut["critical_values"],
    )  # fmt: skip
    pairs = cylinder_neighbours(F, cut["face_chart"], hom)
    if not short_rows(circ, height, pairs, n):
        return n
    fit = atlas_resolution(circ, height, pairs, n, cap)
    if fit is not None:
        log.warning(
            "cylinders atlas: %d cells round the longest cylinder instead of %d, so that "
            "the thinnest cylinder (%.3g flat units) holds its neighbours' stencil rows",
            fit, n, float(np.min(height)),
        )  # fmt: skip
        return fit
    i, j = (short_rows(circ, height, pairs, cap) or short_rows(circ, height, pairs, n))[0]
    need = atlas_resolution(circ, height, pairs, cap)
    cells = sum(nx * (m + 2) for nx, m, _, _ in chart_rows(circ, height, need))
    faces = np.flatnonzero(np.asarray(cut["face_chart"]) == j)
    Z = cut["face_z"][faces]
    flat = np.abs(np.imag(np.conj(Z[:, 1] - Z[:, 0]) * (Z[:, 2] - Z[:, 0]))).sum() / 2
    mm = float(height[j]) * np.sqrt(float(area[faces].sum()) / max(flat, 1e-300))
    raise InputError(
        f"cylinder {j} of the cut is only about {mm:.2g} mm tall ({float(height[j]):.3g} of "
        f"the form's flat units, under 1.5 grid rows of its neighbour, cylinder {i}): the "
        f"grid would need {need} cells round the longest cylinder ({cells:,} cells), over the "
        f"cap of {cap} (grid.max_cells, grid.max_resolution); raise grid.max_cells, or remesh "
        "the surface finer so that parametrize cuts it into wider cylinders"
    )


@dataclass
class CylindersDrawing(ChartDrawing):
    """Each chart is periodic in ``u`` with circumference ``C``, ``v`` in
    ``[v_lo, v_lo + height]``; its boundary is the two cut edges and the seam ``u = 0``."""

    def _chart_boundary_distance(self, q, c):
        C, lo, H = self.periods[c]
        u, v = q[:, 0], q[:, 1]
        du = np.abs(u - np.rint(u / C) * C)
        return np.minimum(du, np.minimum(np.abs(v - lo), np.abs(v - lo - H)))

    def reduce(self, q, chart: int = 0):
        """``u`` moved into ``[0, C)``."""
        q = np.asarray(q, dtype=np.float64)
        C = self.periods[chart][0]
        return np.stack([q[..., 0] - np.floor(q[..., 0] / C) * C, q[..., 1]], axis=-1)

    def checker_sides(self, square, chart: int = 0):
        """``su`` rounded so that an even number fits round the cylinder."""
        C = self.periods[chart][0]
        return C / max(2, 2 * int(round(C / (2 * square)))), float(square)

    def cell(self, chart: int = 0):
        C, lo, H = self.periods[chart]
        return 0.0, float(C), float(lo), float(lo + H)

    def domain(self, c: int):
        """The chart's faces with ``u`` moved into the cell, and their copies one turn either
        way (the periodic chart covered without gaps)."""
        faces = self.chart_faces(c)
        tri = self.face_uv[faces]
        C = self.periods[c][0]
        tri = tri - (np.floor(tri.mean(axis=1)[:, 0] / C) * C)[:, None, None] * [1.0, 0.0]
        shifted = [tri + [a * C, 0.0] for a in (-1, 0, 1)]
        return np.concatenate(shifted), np.tile(faces, 3)


@dataclass(frozen=True)
class CylindersTopology(Topology):
    """Periodic cylinder charts glued across the cuts (module docstring)."""

    name: str = "cylinders"
    boundary_text: str = (
        "each cylinder's two cut edges v = v_lo and v = v_lo + height (the "
        "critical horizontal leaves of the holomorphic 1-form, where cylinders are glued) "
        "and its periodic seam u = 0"
    )
    n_charts: int | None = None
    periodic: bool = True
    glued: bool = True

    def check_atlas(self, atlas) -> None:
        if atlas.gluing is None:
            raise ValueError("a cylinders atlas needs its gluing (corticonf.grid.cylinders)")

    def exchange_cells(self, atlas, index: int, ring: str) -> np.ndarray:
        c = atlas.charts[index]
        return c.inside & ~c.owned  # the ghost rows across the cuts

    def exchange_scalars(self, atlas, fields, out, order, ring, cells):
        return tie_ghost_rows(atlas, out, cells)

    def exchange_vectors(self, atlas, fields, out, order, ring, cells):
        if getattr(atlas.gluing, "vector_ties", None) is not None:
            return tie_ghost_vectors(atlas, out, cells)
        # the charts differ by translations z -> z + T: dw/dz = 1, components carry over
        first = tie_ghost_rows(atlas, [a for a, _ in out], cells)
        second = tie_ghost_rows(atlas, [b for _, b in out], cells)
        return list(zip(first, second, strict=True))

    def build_charts(self, V: np.ndarray, param, request: ResolutionRequest) -> ChartBuild:
        Fp = np.asarray(param.F, dtype=np.int64)
        fuv = np.asarray(param.face_uv, dtype=np.float64)
        Z = fuv[..., 0] + 1j * fuv[..., 1]
        per = np.asarray(param.periods, dtype=np.float64)
        if param.face_chart is None or per.ndim != 2 or per.shape[1] != 3:
            raise InputError("the cylinders parametrization lacks its cut; run parametrize again")
        cut = {
            "face_chart": np.asarray(param.face_chart, dtype=np.int64),
            "face_z": Z,
            "circumference": per[:, 0],
            "v_lo": per[:, 1],
            "height": per[:, 2],
            "critical_values": np.asarray(param.metrics["critical_values"], dtype=np.float64),
        }
        area = 0.5 * np.linalg.norm(
            np.cross(V[Fp[:, 1]] - V[Fp[:, 0]], V[Fp[:, 2]] - V[Fp[:, 0]]), axis=1
        )
        lengths = np.abs(Z - np.roll(Z, -1, axis=1)).ravel()
        q = float(np.percentile(lengths[lengths > 0], request.edge_percentile))
        cmax = float(per[:, 0].max())
        flat_area = float(np.sum(per[:, 0] * per[:, 2]))
        cap = max(8, int(np.floor(cmax * np.sqrt(int(request.max_cells) / flat_area))))
        if request.max_resolution is not None:
            cap = min(cap, int(request.max_resolution))
        rule = int(max(np.ceil(cmax / (request.cell_fraction * q)), request.min_resolution))
        requested = None
        if request.resolution is not None:
            requested = int(np.ceil(request.resolution / request.cell_fraction - 1e-9))
        nres = max(8, min(requested if requested is not None else rule, cap))
        nres = _fit_rows(Fp, area, cut, nres, cap)
        base = cylinder_charts(Fp, area, cut, nres)
        fit = cone_fit(V, Fp, base, Z)
        atlas = add_cone_charts(base, V, Fp, area) if fit is not None else None
        cone = fit
        if atlas is None:
            atlas = base
        else:
            cone = cone_reading(atlas, V, Fp, fit)
        g = atlas.gluing
        n = V.shape[0]
        rasters, restrictions = [], []
        cones = g.cones or []
        faces = list(g.cell_face) + [c.cell_face for c in cones]
        barys = list(g.cell_bary) + [c.cell_bary for c in cones]
        for c, fm, bc in zip(atlas.charts, faces, barys, strict=True):
            cells = np.arange(c.lam.size)
            verts = Fp[fm.ravel()]
            w = bc.reshape(-1, 3)
            rasters.append(Raster(cells, verts, w, fm.ravel(), cells))
            R = sp.csr_matrix(
                (w.ravel(), (np.repeat(cells, 3), verts.ravel())), shape=(c.lam.size, n)
            )
            restrictions.append((R, cells))
        c0 = atlas.charts[0]
        return ChartBuild(
            list(atlas.charts),
            rasters,
            Resolution(int(nres), rule, requested, cap),
            c0.hx,
            c0.hy,
            lengths[lengths > 0],
            spec={"uncovered_cells": int(g.uncovered), "flipped_faces": int(g.flipped)},
            gluing=g,
            restrictions=restrictions,
            transfer_mode="linear",
            cone=cone,
        )

    def chart_drawing(self, F, face_uv, face_chart, param) -> ChartDrawing:
        periods = np.asarray(param["periods"], dtype=np.float64)
        if periods.ndim != 2 or periods.shape[1] != 3 or param.get("face_chart") is None:
            raise ValueError(
                "a 'cylinders' parametrization needs face_chart and periods (k, 3) "
                f"[circumference, v_lo, height]; got periods {np.shape(periods)}"
            )
        return CylindersDrawing(
            face_uv,
            face_chart,
            len(periods),
            periods=periods,
            boundary_pixels=1.0,
        )


#: the cylinders kind
CYLINDERS = register_kind(CylindersTopology())
