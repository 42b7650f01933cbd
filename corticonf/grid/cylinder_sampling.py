"""Atlas fields at arbitrary surface points of a genus >= 2 ``"cylinders"`` atlas, across the cuts.

The sibling of :class:`corticonf.grid.AtlasSampler` (same interface and semantics:
:meth:`CylinderSampler.locate`, :meth:`~CylinderSampler.prepare`, :meth:`~CylinderSampler.at`
and its points' ``scalar`` / ``vector``, :meth:`~CylinderSampler.backtrace`) for the atlas of
:mod:`corticonf.grid.cylinders`: one chart per cylinder ``[0, c) x [v_lo, v_hi]`` of a
periodic holomorphic 1-form ``phi`` (Lui, Wang & Chan 2005, section 3.1), periodic in ``u``,
its owned rows between the two critical levels and glued to the other charts across the cuts
by translations ``z -> z - T``.

Crossing a cut (:meth:`CylinderSampler.locate`)
    ``u`` wraps modulo the chart's circumference. A point whose ``v`` leaves the owned band
    ``[v_lo, v_hi]`` is the surface point reached by going vertically across the critical
    leaf of that edge; it is read through the cut side that the vertical line through it
    crosses first coming from the band (:func:`~corticonf.grid.cylinders.cross_cut`) as
    ``q = p + m c - T`` in the neighbour chart ``j`` of that side (``T`` the side's
    translation, ``m c`` whole turns between the point and the side's developed frame). That
    is repeated until the point lies in a band (a long departure may cross several
    cylinders; at most :attr:`CylinderSampler.max_crossings` times, else a ``ValueError``);
    points within ``1e-9 hy`` of a band are clamped into it (round-off of ``T``). The
    vertical side, not the nearest one (the rule of the first ghost rows): where the mesh cut
    zig-zags about the level next to a zero, the nearest side can belong to the other
    segment of the leaf; the vertical side agrees with a walk through the developed mesh
    (reports/topology.md).
Interpolation (:meth:`CylinderSampler.prepare`)
    Every chart's field is extended to its owned rows plus two ghost rows below and two above
    (:func:`~corticonf.grid.cylinders.ghost_ties` of depth 1 and 2: cubic Lagrange from the
    other charts' owned cells, depth 1 being :attr:`CylinderGluing.ties`), one sparse
    product for all charts; the owned rows are copied, the field's own ghost rows are not
    read. A point of the band then has its whole stencil in that array (``u`` wrapped by
    index arithmetic): bilinear (``order=1``) or the 4 x 4 tensor cubic Lagrange
    interpolant (``order=3``; interpolating, so no spline prefilter: a global B-spline
    prefilter could not run across the ties, and ``prepare(..., prefilter=False)`` is the
    same array). Error ``O(h^2)`` (bilinear) and ``O(h^4)`` (cubic) for a smooth field of
    the flat coordinates, the ghost values included; a field only linear on mesh triangles
    (a per-vertex field) converges at first order in the cell size where a stencil straddles
    a triangle edge, whatever the order.
Vectors
    Charts differ by translations (``dw/dz = 1``), so contravariant and covariant
    components alike are read unchanged across the cuts and the wrap.
Cone points (zeros of ``phi``)
    A simple zero is a cone point of angle ``4 pi`` on a cut (it lies on four chart edges),
    where ``lam = 1 / |phi|^2`` blows up like ``|z|^-1``. Nothing special is done there: a
    point past the cut next to a zero takes the translation of the leaf segment it lies above
    or below (vertical crossing), so the ``4 pi`` of angle is shared among the charts as on
    the surface, and located points are the surface points a walk through the developed mesh
    reaches (except, on a mesh whose cut holds a sliver of the other cylinder's faces next to
    a zero, a few points within 1.5 cells of it). But a stencil within a few cells of a zero
    mixes values from both sides of the cone on a flat grid that does not resolve it (a flat
    cell of size ``h`` spans a surface length ``~ h^(1/2)`` there): an ``O(0.1)`` local error
    for a smooth surface field, which hardly shrinks with ``h``; away from the zeros it falls
    about as ``h`` (reports/topology.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from corticonf.grid.charts import ChartAtlas
from corticonf.grid.cylinder_gluing import cross_cut
from corticonf.grid.cylinder_ties import ghost_ties

__all__ = [
    "CylinderSamplePoints",
    "CylinderSampler",
    "LocatedReads",
    "check_fields",
    "cubic_weights",
]

#: rows added beyond each edge of a chart's owned band (a cubic stencil of a band point)
GHOST_DEPTH = 2


def check_fields(charts, fields) -> None:
    """One ``(ny, nx)`` field per chart, or a ``ValueError`` naming the chart that differs."""
    if len(fields) != len(charts):
        raise ValueError(f"need one field per chart ({len(charts)}), got {len(fields)}")
    for f, c in zip(fields, charts, strict=True):
        if np.shape(f) != c.shape:
            raise ValueError(f"field for chart {c.name!r} has shape {np.shape(f)}, not {c.shape}")


def cubic_weights(t: np.ndarray) -> np.ndarray:
    """Cubic Lagrange weights (k, 4) at nodes ``-1, 0, 1, 2`` for positions ``t`` (k,)."""
    return np.stack(
        [
            -t * (t - 1.0) * (t - 2.0) / 6.0,
            (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
            -(t + 1.0) * t * (t - 2.0) / 2.0,
            (t + 1.0) * t * (t - 1.0) / 6.0,
        ],
        axis=1,
    )


class CylinderSamplePoints:
    """Surface points located once by a :class:`CylinderSampler`, to read several fields there.

    Made by :meth:`CylinderSampler.at`: every point's given chart (:attr:`k`) and the chart
    holding it (:attr:`kk`, after crossing the cuts), its stencil's flat indices into the
    concatenated prepared arrays and its weights (``(n, 4)`` bilinear or ``(n, 16)`` cubic).
    :meth:`scalar` and :meth:`vector` read prepared fields (:meth:`CylinderSampler.prepare`)
    there.
    """

    def __init__(self, sampler: CylinderSampler, k, u, v) -> None:
        self.sampler = sampler
        kk, uu, vv = sampler.locate(k, u, v)
        self.n = uu.size
        self.k = np.broadcast_to(np.asarray(k, dtype=np.int64), (self.n,)).copy()
        self.kk = kk
        s = sampler
        nx = s._nx[kk]
        # extended row r holds grid row r - (GHOST_DEPTH - 1); the band is grid rows
        # 0.5 .. ny - 1.5 (cell faces), where every stencil lies in the extended array
        fy = (vv - s._v0[kk]) / s._hy[kk] + (GHOST_DEPTH - 1)
        fy = np.clip(fy, GHOST_DEPTH - 0.5, s._ny[kk] + GHOST_DEPTH - 2.5)
        fx = (uu - s._u0[kk]) / s._hx[kk]
        y0, x0 = np.floor(fy), np.floor(fx)
        ty, tx = fy - y0, fx - x0
        y0, x0 = y0.astype(np.int64), x0.astype(np.int64)
        if s.order == 1:
            wy = np.stack([1.0 - ty, ty], axis=1)
            wx = np.stack([1.0 - tx, tx], axis=1)
            dy = dx = np.arange(2)
        else:
            wy, wx = cubic_weights(ty), cubic_weights(tx)
            dy = dx = np.arange(-1, 3)
        rows = (s._base[kk][:, None] + (y0[:, None] + dy[None, :]) * nx[:, None])[:, :, None]
        cols = np.mod(x0[:, None] + dx[None, :], nx[:, None])[:, None, :]
        m = dy.size
        self.idx = (rows + cols).reshape(self.n, m * m)
        self.w = (wy[:, :, None] * wx[:, None, :]).reshape(self.n, m * m)
        # the four nodes of each point's bilinear cell (the bounds of a limited read)
        c0 = m // 2 - 1  # nodes 0 and 1 of the stencil
        self._cell = self.idx.reshape(self.n, m, m)[:, c0 : c0 + 2, c0 : c0 + 2].reshape(self.n, 4)

    def scalar(self, coeffs, bounds=None) -> np.ndarray:
        """A prepared scalar field at the points.

        Parameters
        ----------
        coeffs : list of ndarray
            The field prepared per chart (:meth:`CylinderSampler.prepare`).
        bounds : list of ndarray, optional
            The same field prepared with ``prefilter=False`` (for this interpolating sampler
            the same arrays): each value read is clamped to the range of the field at the four
            nodes of the point's cell, ``min f_c <= f(x) <= max f_c`` (no new extrema: the
            limited read of :meth:`corticonf.grid.SamplePoints.scalar`, Fedkiw, Stam & Jensen
            2001, appendix B). Cubic samplers only.

        Returns
        -------
        (n,) ndarray
        """
        s = self.sampler
        if bounds is not None and s.order != 3:
            raise ValueError("bounds (a limited read) need a cubic sampler (order=3)")
        flat = s._flat(coeffs, "coeffs")
        out = np.einsum("ij,ij->i", flat[self.idx], self.w)
        if bounds is not None:
            vals = s._flat(bounds, "bounds")[self._cell]
            out = np.clip(out, vals.min(axis=1), vals.max(axis=1))
        return out

    def vector(self, coeffs1, coeffs2, covariant: bool = False):
        """A prepared tangent field at the points, in the coordinate basis of each point's
        own chart: the components read where the point was located, unchanged (the charts
        differ by translations, ``dw/dz = 1``, so ``covariant`` changes nothing; it is
        accepted for :class:`corticonf.grid.AtlasSampler`'s interface).

        Returns
        -------
        a, b : (n,) ndarray
        """
        return self.scalar(coeffs1), self.scalar(coeffs2)


class LocatedReads:
    """The reads every cut-crossing sampler builds on its :meth:`at` (points located once):
    midpoint departure points, a scalar and a tangent field at points ``(k, u, v)``. Shared by
    :class:`CylinderSampler` and :class:`corticonf.grid.cone_sampling.ConeAtlasSampler`."""

    def backtrace(self, k, u, v, g1, g2, coeffs1, coeffs2, dt: float):
        """Midpoint (RK2) departure points of points ``(k, u, v)`` moving with a velocity
        field: ``x_m = x - (dt/2) g``, ``x_dep = x - dt X(x_m)`` in chart ``k``.

        ``(g1, g2)`` is the velocity at the points themselves (contravariant, chart ``k``);
        ``X`` is the field prepared per chart (``coeffs1``, ``coeffs2``) read at the midpoints
        across the cuts, in chart ``k``'s basis (the sampler's points' ``vector``).

        Returns
        -------
        du, dv : (n,) ndarray
            Departure coordinates in chart ``k``, possibly outside it (locate them with
            :meth:`at`).
        """
        dt = float(dt)
        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        g1 = np.asarray(g1, dtype=np.float64).ravel()
        g2 = np.asarray(g2, dtype=np.float64).ravel()
        if not (g1.size == g2.size == u.size):
            raise ValueError("g1, g2 and u, v must have one length")
        a, b = self.at(k, u - 0.5 * dt * g1, v - 0.5 * dt * g2).vector(coeffs1, coeffs2)
        return u - dt * a, v - dt * b

    def sample(self, coeffs, k, u, v) -> np.ndarray:
        """Scalar field (prepared by :meth:`prepare`) at points ``(k, u, v)``."""
        return self.at(k, u, v).scalar(coeffs)

    def sample_vector(self, coeffs1, coeffs2, k, u, v, covariant: bool = False):
        """Tangent field (components prepared per chart) at points ``(k, u, v)``, in chart
        ``k``'s coordinate basis (the sampler's points' ``vector``)."""
        return self.at(k, u, v).vector(coeffs1, coeffs2, covariant=covariant)


class CylinderSampler(LocatedReads):
    """Interpolation of ``"cylinders"`` atlas fields at surface points ``(chart, u, v)``,
    across the cuts (module docstring).

    Parameters
    ----------
    atlas : ChartAtlas
        A genus >= 2 atlas of :func:`corticonf.grid.cylinders.cylinder_atlas`.
    order : {1, 3}, optional
        Bilinear, or 4 x 4 tensor cubic Lagrange (interpolating; no prefilter).
    max_crossings : int, optional
        Most cut crossings :meth:`locate` follows for one point before it gives up.

    Attributes
    ----------
    atlas : ChartAtlas
    order : int
    backend : str
        ``"numpy"`` (the only one: vectorised NumPy, no compiled kernels).
    """

    backend = "numpy"

    def __init__(self, atlas: ChartAtlas, order: int = 3, max_crossings: int = 64) -> None:
        if not isinstance(atlas, ChartAtlas):
            raise ValueError(
                f"atlas must be a corticonf.grid.ChartAtlas, got {type(atlas).__name__}"
            )
        if not atlas.topology.glued:
            raise ValueError(
                f"CylinderSampler samples a genus >= 2 'cylinders' atlas, got {atlas.kind!r} "
                "(use corticonf.grid.AtlasSampler, or corticonf.grid.atlas_sampler)"
            )
        if order not in (1, 3):
            raise ValueError(f"order must be 1 or 3, got {order!r}")
        if int(max_crossings) < 1:
            raise ValueError(f"max_crossings must be >= 1, got {max_crossings}")
        g = atlas.gluing
        if getattr(g, "sides", None) is None:
            raise ValueError("the atlas's gluing has no cut sides (rebuild it with cylinder_atlas)")
        if getattr(g, "cones", None):
            raise ValueError(
                "CylinderSampler crosses the cuts of the cylinder charts; this atlas also has "
                "cone charts at the zeros: sample it with corticonf.grid.cone_sampling."
                "ConeAtlasSampler, or corticonf.grid.cone_charts.without_cone_charts(atlas)"
            )
        self.atlas = atlas
        self.order = order
        self.max_crossings = int(max_crossings)
        charts = atlas.charts
        self._ny = np.array([c.shape[0] for c in charts], dtype=np.int64)
        self._nx = np.array([c.shape[1] for c in charts], dtype=np.int64)
        self._u0 = np.array([c.u0 for c in charts])
        self._v0 = np.array([c.v0 for c in charts])
        self._hx = np.array([c.hx for c in charts])
        self._hy = np.array([c.hy for c in charts])
        self._vlo = np.asarray(g.v_lo, dtype=np.float64)
        self._vhi = self._vlo + np.asarray(g.height, dtype=np.float64)
        self._circ = np.asarray(g.circumference, dtype=np.float64)
        self._ext_shape = [(int(ny) + 2 * GHOST_DEPTH - 2, int(nx)) for ny, nx in
                           zip(self._ny, self._nx, strict=True)]  # fmt: skip
        sizes = [a * b for a, b in self._ext_shape]
        self._base = np.cumsum([0] + sizes)[:-1].astype(np.int64)
        self._size = int(sum(sizes))
        self._extend = self._extension_matrix()

    def _extension_matrix(self) -> sp.csr_matrix:
        """Sparse ``(N_ext, N)``: the concatenated C-order fields of all charts to the
        concatenated extended arrays (owned rows copied, ghost rows of depth 1 and 2 tied)."""
        g = self.atlas.gluing
        ties = {d: ghost_ties(self.atlas, d) for d in range(2, GHOST_DEPTH + 1)}
        ties[1] = g.ties
        n_all = int(g.offsets[-1])
        blocks = []
        for i, c in enumerate(self.atlas.charts):
            ny, nx = c.shape
            below = [ties[d][i][:nx] for d in range(GHOST_DEPTH, 0, -1)]
            above = [ties[d][i][nx:] for d in range(1, GHOST_DEPTH + 1)]
            owned = np.arange(nx, (ny - 1) * nx) + int(g.offsets[i])
            copy = sp.csr_matrix(
                (np.ones(owned.size), (np.arange(owned.size), owned)), shape=(owned.size, n_all)
            )
            blocks += [*below, copy, *above]
        return sp.vstack(blocks, format="csr")

    def _flat(self, coeffs, name: str) -> np.ndarray:
        """The prepared per-chart arrays as one flat vector (shape checked)."""
        if len(coeffs) != len(self.atlas.charts):
            raise ValueError(f"{name} needs one array per chart ({len(self.atlas.charts)})")
        for a, shape in zip(coeffs, self._ext_shape, strict=True):
            if np.shape(a) != shape:
                raise ValueError(
                    f"{name}: prepared arrays have shape {shape} (CylinderSampler.prepare), "
                    f"got {np.shape(a)}"
                )
        return np.concatenate([np.asarray(a, dtype=np.float64).ravel() for a in coeffs])

    # ----------------------------------------------------------------- points

    def locate(self, k, u, v):
        """Canonical ``(chart, u, v)`` of points: across the cuts into the chart whose owned
        band holds them, ``u`` wrapped into ``[u0 - hx/2, u0 - hx/2 + c)`` (module docstring).

        Parameters
        ----------
        k : int or (n,) int array
            Chart of every point (broadcast to ``u``'s shape).
        u, v : (n,) float arrays
            Coordinates in chart ``k`` (anywhere: beyond the band too).

        Returns
        -------
        k, u, v : (n,) ndarray
            The chart holding every point and its coordinates there.

        Raises
        ------
        ValueError
            Mismatched lengths, chart indices out of range, non-finite coordinates, or a
            point still outside every band after :attr:`max_crossings` crossings.
        """
        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        if u.size != v.size:
            raise ValueError(f"u and v must have one length, got {u.size} and {v.size}")
        k = np.asarray(k, dtype=np.int64)
        if k.ndim == 0:
            k = np.full(u.size, int(k), dtype=np.int64)
        k = k.ravel().copy()
        if k.size != u.size:
            raise ValueError(f"k, u and v must have one length, got {k.size}, {u.size}")
        nc = len(self.atlas.charts)
        if k.size and (k.min() < 0 or k.max() >= nc):
            raise ValueError(f"chart indices must lie in [0, {nc})")
        if not (np.isfinite(u).all() and np.isfinite(v).all()):
            raise ValueError("point coordinates must be finite")
        p = u + 1j * v
        g = self.atlas.gluing
        for _ in range(self.max_crossings + 1):
            tol = 1e-9 * self._hy[k]
            out = (p.imag > self._vhi[k] + tol) | (p.imag < self._vlo[k] - tol)
            if not out.any():
                break
            idx = np.flatnonzero(out)
            for i in np.unique(k[idx]):
                sel = idx[k[idx] == i]
                j, q = cross_cut(g, int(i), p[sel])
                k[sel], p[sel] = j, q
        else:
            bad = int(np.flatnonzero(out)[0])
            raise ValueError(
                f"{int(out.sum())} point(s) still outside every cylinder after "
                f"{self.max_crossings} cut crossings (first: input index {bad}, now chart "
                f"{int(k[bad])} at {p[bad]:.6g}); a departure point this far away is not a "
                "surface point one step away (check dt and the velocity)"
            )
        vv = np.clip(p.imag, self._vlo[k], self._vhi[k])
        lo = self._u0[k] - 0.5 * self._hx[k]
        uu = lo + np.mod(p.real - lo, self._circ[k])
        return k, uu, vv

    # ----------------------------------------------------------------- fields

    def prepare(self, fields: Sequence[np.ndarray], prefilter: bool = True) -> list[np.ndarray]:
        """Per-chart extended arrays for :meth:`at` / :meth:`sample`.

        Each chart's owned rows with two ghost rows below and two above, tied from the other
        charts' owned cells (module docstring); the fields' own ghost rows are not read.
        ``prefilter`` is accepted for :class:`~corticonf.grid.AtlasSampler`'s interface: the
        interpolation is Lagrange (no prefilter), so ``prefilter=False`` returns the same
        arrays (the ``bounds`` of a limited read).

        Parameters
        ----------
        fields : list of (ny, nx) ndarray
            One field per chart.

        Returns
        -------
        list of (ny + 2, nx) ndarray
            Row ``r`` holds the chart's grid row ``r - 1`` (rows ``-1 .. ny``).
        """
        check_fields(self.atlas.charts, fields)
        full = np.concatenate([np.asarray(f, dtype=np.float64).ravel() for f in fields])
        ext = self._extend @ full
        return [
            ext[b : b + a * m].reshape(a, m)
            for b, (a, m) in zip(self._base, self._ext_shape, strict=True)
        ]

    def at(self, k, u, v) -> CylinderSamplePoints:
        """Points ``(k, u, v)`` (any chart coordinates) located once, to read several fields."""
        return CylinderSamplePoints(self, k, u, v)
