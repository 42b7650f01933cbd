"""Mesh <-> chart-grid transfer for a :class:`~corticonf.conformal.Parametrization`.

:func:`build_atlas` turns a parametrization into a :class:`~corticonf.grid.ChartAtlas` in the
exact conventions of :mod:`corticonf.grid` (paper section 3: the PDE is solved on regular grids
of the conformal charts, with metric ``lam (du^2 + dv^2)``) and returns a
:class:`MeshGridTransfer` that moves piecewise-linear vertex fields onto the grids (barycentric
rasterisation at cell centres) and back (bilinear interpolation at each vertex's ``(u, v)`` in
its own chart).

Grid resolution rule
--------------------
The cell size is ``h = cell_fraction * q``, with ``q`` the ``edge_percentile``-th percentile
(default the 1st) of the mesh edge lengths *in the parameter domain* (each face's edges in its
own chart). Edges that are short in the chart are where ``lam`` is large relative to the mesh
edge length, i.e. where the map squeezes the surface most; taking a low percentile makes even
those regions get about one cell per edge (``cell_fraction = 1``). The number of cells is then
``span / h`` (sphere: across the unit disk ``|z| <= 1``; disk: across the longer side of the
chart's bounding box; torus: along the first period), clipped to ``[min_resolution,
max_resolution]`` (32 and 512 by default) to keep grids fast. ``resolution`` overrides the rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from corticonf.conformal.param import Parametrization
from corticonf.conformal.sphere import stereographic
from corticonf.grid import ChartAtlas, ChartGrid, fill_outside, sphere_grid_layout


@dataclass
class _Raster:
    cells: np.ndarray  # (k,) flat cell indices covered by a face
    verts: np.ndarray  # (k, 3) mesh vertex indices of that face
    weights: np.ndarray  # (k, 3) barycentric weights of the cell centre
    faces: np.ndarray  # (k,) face index (into Parametrization.F)
    fill_index: np.ndarray  # (ny*nx,) flat index of the nearest covered cell, for every cell


@dataclass
class MeshGridTransfer:
    """Moves per-vertex fields onto the chart grids of an atlas and back.

    Attributes
    ----------
    atlas : ChartAtlas
    vertex_chart : (n,) int ndarray
        Chart of each vertex (-1 outside the mask).
    vertex_uv : (n, 2) ndarray
        Each vertex's coordinates in its own chart.
    """

    atlas: ChartAtlas
    vertex_chart: np.ndarray
    vertex_uv: np.ndarray
    _rasters: list[_Raster]

    @property
    def n_vertices(self) -> int:
        return int(self.vertex_chart.shape[0])

    def to_grids(self, values: np.ndarray) -> list[np.ndarray]:
        """Rasterise a piecewise-linear vertex field: each covered cell centre gets the
        barycentric interpolation of its face's vertex values; uncovered cells (outside the
        mesh's image) copy the nearest covered cell so grid stencils stay finite."""
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (self.n_vertices,):
            raise ValueError(f"values must have shape ({self.n_vertices},), got {values.shape}")
        out = []
        for chart, r in zip(self.atlas.charts, self._rasters, strict=True):
            g = np.zeros(chart.lam.size)
            g[r.cells] = np.einsum("ij,ij->i", values[r.verts], r.weights)
            out.append(g[r.fill_index].reshape(chart.shape))
        return out

    def to_mesh(self, fields: list[np.ndarray]) -> np.ndarray:
        """Bilinear interpolation of grid fields at every vertex's ``(u, v)`` in its own chart
        (cells outside a chart's ``inside`` mask are first filled from the nearest inside cell).
        Vertices outside the mask get NaN."""
        if len(fields) != len(self.atlas.charts):
            raise ValueError(f"need {len(self.atlas.charts)} fields, got {len(fields)}")
        out = np.full(self.n_vertices, np.nan)
        for c, (chart, f) in enumerate(zip(self.atlas.charts, fields, strict=True)):
            f = np.asarray(f, dtype=np.float64)
            if f.shape != chart.shape:
                raise ValueError(f"field {c} has shape {f.shape}, chart needs {chart.shape}")
            sel = self.vertex_chart == c
            f = fill_outside(f, chart.inside)
            out[sel] = chart.sample(f, self.vertex_uv[sel, 0], self.vertex_uv[sel, 1])
        return out


def _rasterise(
    P: np.ndarray,
    u0: float,
    v0: float,
    h: tuple[float, float],
    shape: tuple[int, int],
    periodic: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells whose centres fall in each triangle ``P`` (k, 3, 2), vectorised over faces.

    Returns flat cell indices, the local face index and barycentric weights (first hit kept).
    """
    hx, hy = h
    ny, nx = shape
    lo = P.min(axis=1)
    hi = P.max(axis=1)
    ix0 = np.ceil((lo[:, 0] - u0) / hx - 1e-9).astype(np.int64)
    ix1 = np.floor((hi[:, 0] - u0) / hx + 1e-9).astype(np.int64)
    iy0 = np.ceil((lo[:, 1] - v0) / hy - 1e-9).astype(np.int64)
    iy1 = np.floor((hi[:, 1] - v0) / hy + 1e-9).astype(np.int64)
    if not periodic:
        ix0, iy0 = np.maximum(ix0, 0), np.maximum(iy0, 0)
        ix1, iy1 = np.minimum(ix1, nx - 1), np.minimum(iy1, ny - 1)
    wx = np.maximum(ix1 - ix0 + 1, 0)
    wy = np.maximum(iy1 - iy0 + 1, 0)
    counts = wx * wy
    face = np.repeat(np.arange(len(P)), counts)
    off = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = ix0[face] + off % wx[face]
    iy = iy0[face] + off // wx[face]
    pu = u0 + ix * hx
    pv = v0 + iy * hy
    a = P[face, 0]
    e1 = P[face, 1] - a
    e2 = P[face, 2] - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    du, dv = pu - a[:, 0], pv - a[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        b1 = (du * e2[:, 1] - dv * e2[:, 0]) / det
        b2 = (e1[:, 0] * dv - e1[:, 1] * du) / det
    b0 = 1.0 - b1 - b2
    tol = -1e-9
    hit = (b0 >= tol) & (b1 >= tol) & (b2 >= tol) & np.isfinite(b1)
    if periodic:
        ix, iy = ix % nx, iy % ny
    flat = (iy * nx + ix)[hit]
    cells, first = np.unique(flat, return_index=True)
    w = np.column_stack([b0, b1, b2])[hit][first]
    return cells, face[hit][first], np.clip(w, 0.0, 1.0) / np.clip(w, 0.0, 1.0).sum(1)[:, None]


def _nearest_fill(covered: np.ndarray) -> np.ndarray:
    if covered.all():
        return np.arange(covered.size)
    _, (iy, ix) = ndimage.distance_transform_edt(~covered, return_indices=True)
    return (iy * covered.shape[1] + ix).ravel()


def _auto_cells(
    lengths: np.ndarray, span: float, percentile: float, fraction: float, lo: int, hi: int
) -> int:
    q = float(np.percentile(lengths[lengths > 0], percentile))
    return int(np.clip(np.ceil(span / (fraction * q)), lo, hi))


def _corner_coords(param: Parametrization) -> tuple[np.ndarray, list[np.ndarray]]:
    """Per-face corner coordinates in each chart (sphere: both charts)."""
    F = param.F
    if param.method == "sphere":
        S = param.sphere[F.ravel()]
        out = []
        for c in (0, 1):
            z = stereographic(S, c).reshape(F.shape)
            out.append(np.stack([z.real, z.imag], axis=2))
        return F, out
    if param.method == "torus":
        return F, [param.face_uv]
    return F, [param.uv[F]]


def build_atlas(
    V: np.ndarray,
    F: np.ndarray,
    param: Parametrization,
    resolution: int | None = None,
    *,
    overlap: float = 1.25,
    edge_percentile: float = 1.0,
    cell_fraction: float = 1.0,
    min_resolution: int = 32,
    max_resolution: int = 512,
    skew_tol: float = 1e-2,
) -> tuple[ChartAtlas, MeshGridTransfer]:
    """Chart grids of a parametrization and the transfer between them and the mesh.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices of the parametrized mesh (the cleaned surface).
    F : (m, 3) ndarray of int
        Its faces (used to check that ``param`` belongs to this mesh).
    param : Parametrization
    resolution : int, optional
        Cells across the unit disk (sphere), across the longer side of the chart (disk) or along
        the first period (torus). Default: the rule in the module docstring.
    overlap : float
        Sphere charts cover ``|z| <= overlap`` and own ``|z| <= 1`` (grid convention).
    edge_percentile, cell_fraction : float
        The resolution rule: ``h = cell_fraction * percentile(parameter edge lengths)``.
    min_resolution, max_resolution : int
        Clip of the automatic resolution.
    skew_tol : float
        Largest ``|Re(p2/p1)|`` of a torus lattice accepted for an axis-aligned periodic grid.

    Returns
    -------
    atlas : ChartAtlas
        ``lam`` on cells from the mesh's per-face factor (sphere: ``mesh area / sphere area``
        of the face times the exact stereographic factor ``4 / (1 + |z|^2)^2``), filled outside
        with :func:`corticonf.grid.fill_outside`.
    transfer : MeshGridTransfer

    Raises
    ------
    ValueError
        When ``param`` does not match ``(V, F)``, on a skewed torus lattice, or bad options.
    """
    V = np.asarray(V, dtype=np.float64)
    n = V.shape[0]
    if param.n_vertices != n:
        raise ValueError(f"the parametrization has {param.n_vertices} vertices, the mesh {n}")
    if np.asarray(F).max() >= n:
        raise ValueError("F does not index V")
    if resolution is not None and resolution < 4:
        raise ValueError(f"resolution must be >= 4, got {resolution}")
    if not 0 < edge_percentile <= 100 or cell_fraction <= 0:
        raise ValueError("edge_percentile must be in (0, 100] and cell_fraction > 0")
    Fp, corners = _corner_coords(param)

    def edge_lengths(P: np.ndarray) -> np.ndarray:
        return np.linalg.norm(P - np.roll(P, -1, axis=1), axis=2).ravel()

    charts: list[ChartGrid] = []
    rasters: list[_Raster] = []
    if param.method == "sphere":
        fchart = (param.sphere[Fp, 2].mean(axis=1) < 0).astype(int)
        own = np.concatenate([edge_lengths(corners[c][fchart == c]) for c in (0, 1)])
        nres = resolution or _auto_cells(
            own, 2.0, edge_percentile, cell_fraction, min_resolution, max_resolution
        )
        h, origin, size = sphere_grid_layout(nres, overlap)
        for c, name in enumerate(("north", "south")):
            P = corners[c]
            # faces near the other pole have huge coordinates and are not on this grid
            near = np.all(np.sum(P**2, axis=2) <= (2.0 * overlap) ** 2, axis=1)
            idx = np.flatnonzero(near)
            cells, fl, w = _rasterise(P[idx], origin, origin, (h, h), (size, size))
            faces = idx[fl]
            u = origin + h * np.arange(size)
            U, Vv = np.meshgrid(u, u)
            r2 = U**2 + Vv**2
            inside = r2 <= overlap**2
            owned = r2 <= 1.0
            covered = np.zeros(size * size, dtype=bool)
            covered[cells] = True
            fill = _nearest_fill(covered.reshape(size, size))
            base = np.zeros(size * size)
            base[cells] = param.sphere_lambda[faces]
            lam = base[fill].reshape(size, size) * 4.0 / (1.0 + r2) ** 2
            charts.append(ChartGrid(name, lam, inside, owned, h, h, origin, origin))
            rasters.append(_Raster(cells, Fp[faces], w, faces, fill))
        kind = "sphere"
    elif param.method == "disk":
        P = corners[0]
        lo = P.reshape(-1, 2).min(axis=0)
        hi = P.reshape(-1, 2).max(axis=0)
        span = float((hi - lo).max())
        nres = resolution or _auto_cells(
            edge_lengths(P), span, edge_percentile, cell_fraction, min_resolution, max_resolution
        )
        h = span / nres
        shape = (int(np.ceil((hi[1] - lo[1]) / h)) + 3, int(np.ceil((hi[0] - lo[0]) / h)) + 3)
        u0, v0 = lo[0] - h, lo[1] - h  # one cell of margin keeps the boundary stencil inside
        cells, faces, w = _rasterise(P, u0, v0, (h, h), shape)
        inside = np.zeros(shape[0] * shape[1], dtype=bool)
        inside[cells] = True
        inside = inside.reshape(shape)
        fill = _nearest_fill(inside)
        base = np.zeros(inside.size)
        base[cells] = param.face_lambda[faces]
        lam = base[fill].reshape(shape)
        charts.append(ChartGrid("disk", lam, inside, inside.copy(), h, h, u0, v0))
        rasters.append(_Raster(cells, Fp[faces], w, faces, fill))
        kind = "disk"
    elif param.method == "torus":
        p = param.periods
        if abs(p[1, 0] / p[0, 0]) > skew_tol or abs(p[0, 1]) > 1e-9 * abs(p[0, 0]):
            raise ValueError(
                f"the torus lattice is skewed (Re(p2/p1) = {p[1, 0] / p[0, 0]:.3g}); an "
                "axis-aligned periodic grid needs a rectangular lattice"
            )
        P1, P2 = float(p[0, 0]), float(p[1, 1])
        nx = resolution or _auto_cells(
            edge_lengths(corners[0]),
            P1,
            edge_percentile,
            cell_fraction,
            min_resolution,
            max_resolution,
        )
        hx = P1 / nx
        ny = max(4, int(round(P2 / hx)))
        hy = P2 / ny
        u0, v0 = hx / 2, hy / 2
        cells, faces, w = _rasterise(corners[0], u0, v0, (hx, hy), (ny, nx), periodic=True)
        covered = np.zeros(ny * nx, dtype=bool)
        covered[cells] = True
        fill = _nearest_fill(covered.reshape(ny, nx))
        base = np.zeros(ny * nx)
        base[cells] = param.face_lambda[faces]
        lam = base[fill].reshape(ny, nx)
        ones = np.ones((ny, nx), dtype=bool)
        charts.append(ChartGrid("torus", lam, ones, ones.copy(), hx, hy, u0, v0, periodic=True))
        rasters.append(_Raster(cells, Fp[faces], w, faces, fill))
        kind = "torus"
    else:
        raise ValueError(f"unknown parametrization method {param.method!r}")
    atlas = ChartAtlas(kind, charts)
    return atlas, MeshGridTransfer(atlas, param.chart.astype(np.int64), param.uv, rasters)
