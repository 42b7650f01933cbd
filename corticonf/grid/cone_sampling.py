"""Atlas fields at surface points of a ``"cylinders"`` atlas with cone charts at the zeros.

The sibling of :class:`corticonf.grid.cylinder_sampling.CylinderSampler` (same interface:
:meth:`ConeAtlasSampler.locate`, :meth:`~ConeAtlasSampler.prepare`,
:meth:`~ConeAtlasSampler.at` and its points' ``scalar`` / ``vector``,
:meth:`~ConeAtlasSampler.backtrace`) for the atlas of
:func:`corticonf.grid.cone_charts.add_cone_charts`: the cylinder charts in ``z`` and one
overset chart per zero in ``w``, ``z - z0 = w^(k+1)`` (eq. K1 of
:mod:`corticonf.grid.cone_charts`).

Which chart reads a point
    Each point as much as possible on the chart it is given in, so that a cell at its own
    centre reads its own value: a point of a cone chart stays on it while its bilinear cell
    lies in the chart's ``inside`` (a cubic read whose 4 x 4 stencil leaves it falls back to
    bilinear there); beyond, it is a cylinder point. A cylinder point (across the cuts,
    :meth:`CylinderSampler.locate`) is read on a cone chart where the atlas reads its own
    cells from it: ``|zeta| < r_convert``, ``zeta`` affine on the point's face (``switch``).
    So the cylinders read only at a fixed flat distance from the zero, where a field smooth on
    the surface is smooth in ``z`` too.
The same surface point in both charts
    A point moves between a cylinder and a cone chart as a mesh point: its face and
    barycentric coordinates (affine on the face in ``z`` on a cylinder, in ``w`` on the cone
    chart), the map the atlas's ties use, so a read agrees with the tied ghost values of the
    same field. The face is found among the zero's developed faces (largest smallest
    barycentric coordinate: the face holding the point).
Vectors
    Components are read in the chart holding the point and carried to the basis of the point's
    given chart by ``dzeta/dw = (k + 1) w^k`` (``X_z = (k + 1) w^k X_w``, complex
    multiplication of ``X^1 + i X^2``); between cylinders they carry over unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from corticonf.grid.charts import ChartAtlas
from corticonf.grid.cone_development import barycentric, nearest_root
from corticonf.grid.cylinder_sampling import (
    CylinderSamplePoints,
    CylinderSampler,
    LocatedReads,
    check_fields,
    cubic_weights,
)

__all__ = ["ConeAtlasSampler", "ConeSamplePoints"]


class ConeSamplePoints(CylinderSamplePoints):
    """Surface points located once by a :class:`ConeAtlasSampler`, to read several fields.

    Attributes: :attr:`k` (the given chart of every point), :attr:`kk` (the chart that reads
    it), :attr:`jac` (complex: ``X_given = jac * X_read`` for tangent vectors), the stencil's
    flat indices into the concatenated prepared arrays and its weights."""

    def __init__(self, sampler: ConeAtlasSampler, k, u, v) -> None:
        self.sampler = sampler
        s = sampler
        k0 = np.broadcast_to(np.asarray(k, dtype=np.int64), np.shape(np.ravel(u))).copy()
        kk, uu, vv = s.locate(k0, u, v)
        self.n = uu.size
        self.k = k0
        self.kk = kk
        m = 2 if s.order == 1 else 4
        idx = np.zeros((self.n, m * m), dtype=np.int64)
        w = np.zeros((self.n, m * m))
        cell = np.zeros((self.n, 4), dtype=np.int64)
        cyl = kk < s.ncyl
        if cyl.any():
            pts = s.cyl.at(kk[cyl], uu[cyl], vv[cyl])
            idx[cyl], w[cyl], cell[cyl] = pts.idx, pts.w, pts._cell
        for ci in range(len(s.cones)):
            sel = np.flatnonzero(kk == s.ncyl + ci)
            if sel.size == 0:
                continue
            c = s.atlas.charts[s.ncyl + ci]
            ny, nx = c.shape
            fy = (vv[sel] - c.v0) / c.hy
            fx = (uu[sel] - c.u0) / c.hx
            y0, x0 = np.floor(fy), np.floor(fx)
            ty, tx = fy - y0, fx - x0
            y0, x0 = y0.astype(np.int64), x0.astype(np.int64)
            if s.order == 1:
                wy = np.stack([1.0 - ty, ty], axis=1)
                wx = np.stack([1.0 - tx, tx], axis=1)
                d = np.arange(2)
            else:
                wy, wx = cubic_weights(ty), cubic_weights(tx)
                d = np.arange(-1, 3)
                # next to the ring's outer edge, where the cubic stencil leaves ``inside``:
                # bilinear (nodes 0 and 1 of the stencil)
                low = ~s._stencil_inside(ci, uu[sel] + 1j * vv[sel], 4)
                if low.any():
                    z = np.zeros(int(low.sum()))
                    wy[low] = np.stack([z, 1.0 - ty[low], ty[low], z], axis=1)
                    wx[low] = np.stack([z, 1.0 - tx[low], tx[low], z], axis=1)
            ry = np.clip(y0[:, None] + d[None, :], 0, ny - 1)
            rx = np.clip(x0[:, None] + d[None, :], 0, nx - 1)
            flat = s._cone_base[ci] + ry[:, :, None] * nx + rx[:, None, :]
            idx[sel] = flat.reshape(sel.size, m * m)
            w[sel] = (wy[:, :, None] * wx[:, None, :]).reshape(sel.size, m * m)
            c0 = m // 2 - 1
            cell[sel] = flat[:, c0 : c0 + 2, c0 : c0 + 2].reshape(sel.size, 4)
        self.idx, self.w, self._cell = idx, w, cell
        # X_given = jac X_read: through zeta (dzeta/dw at the point in the reading / given
        # cone chart)
        jac = np.ones(self.n, dtype=complex)
        read_cone = kk >= s.ncyl
        jac[read_cone] *= s._dzeta_dw(kk[read_cone], uu[read_cone] + 1j * vv[read_cone])
        given_cone = k0 >= s.ncyl
        wg = np.asarray(u, dtype=float).ravel() + 1j * np.asarray(v, dtype=float).ravel()
        same = given_cone & (kk == k0)
        conv = given_cone & ~same
        jac[conv] /= s._dzeta_dw(k0[conv], wg[conv])
        jac[same] = 1.0
        self.jac = jac

    def vector(self, coeffs1, coeffs2, covariant: bool = False):
        """A prepared tangent field (contravariant components) at the points, in the
        coordinate basis of each point's given chart (module docstring).

        Returns
        -------
        a, b : (n,) ndarray
        """
        if covariant:
            raise ValueError("ConeAtlasSampler reads contravariant components only")
        x = self.jac * (self.scalar(coeffs1) + 1j * self.scalar(coeffs2))
        return x.real.copy(), x.imag.copy()


class ConeAtlasSampler(LocatedReads):
    """Interpolation of fields of a ``"cylinders"`` atlas with cone charts at surface points
    ``(chart, u, v)`` (module docstring).

    Parameters
    ----------
    atlas : ChartAtlas
        A genus >= 2 atlas with cone charts (:func:`corticonf.grid.cone_charts.
        add_cone_charts`; ``gluing.cones`` not empty).
    order : {1, 3}, optional
        Bilinear, or 4 x 4 tensor cubic Lagrange (interpolating; no prefilter).
    switch : float, optional
        A cylinder point is read on a cone chart where its ``|zeta|`` (affine on its face) is
        under ``switch * r_convert``; default 1, the atlas's own rule for the cylinder cells
        it converts, in ``[0, 1]`` (0: on the cylinders wherever a point is given on them).
    """

    backend = "numpy"

    def __init__(self, atlas: ChartAtlas, order: int = 3, switch: float = 1.0) -> None:
        if not isinstance(atlas, ChartAtlas):
            raise ValueError(
                f"atlas must be a corticonf.grid.ChartAtlas, got {type(atlas).__name__}"
            )
        g = atlas.gluing
        if not atlas.topology.glued or not getattr(g, "cones", None):
            raise ValueError(
                "ConeAtlasSampler samples a 'cylinders' atlas with cone charts "
                "(corticonf.grid.cone_charts.add_cone_charts); use CylinderSampler without them"
            )
        if order not in (1, 3):
            raise ValueError(f"order must be 1 or 3, got {order!r}")
        if not 0.0 <= float(switch) <= 1.0:
            raise ValueError(f"switch must lie in [0, 1], got {switch!r}")
        self.atlas = atlas
        self.order = order
        self.cones = list(g.cones)
        self.ncyl = len(atlas.charts) - len(self.cones)
        self.cyl = CylinderSampler(g.base, order=order)
        Z = np.asarray(g.face_z, dtype=complex)
        lab = np.asarray(g.face_chart, dtype=np.int64)
        self._face_z = Z
        self._face_chart = lab
        # per cone: its developed faces' w triangles and cylinder frames, the read radius
        self._r_switch, self._k1 = [], []
        self._zero_z = []  # per cone: (chart, z0) of every place the zero sits in a frame
        for cc in self.cones:
            self._r_switch.append(switch * cc.r_convert)
            self._k1.append(cc.order + 1)
            zz = []
            for fi, f in enumerate(cc.faces.tolist()):
                corner = np.flatnonzero(np.abs(cc.face_w[fi]) == 0)
                if corner.size:
                    zz.append((int(lab[f]), complex(Z[f, int(corner[0])])))
            self._zero_z.append(sorted(set(zz), key=lambda t: (t[0], t[1].real, t[1].imag)))
        sizes = [c.lam.size for c in atlas.charts[self.ncyl :]]
        self._cone_base = self.cyl._size + np.cumsum([0] + sizes)[:-1].astype(np.int64)
        self._size = int(self.cyl._size + sum(sizes))

    # ----------------------------------------------------------------- maps

    def _dzeta_dw(self, chart: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``(k + 1) w^k`` of each point's cone chart."""
        k1 = np.array(self._k1)[np.asarray(chart) - self.ncyl]
        return k1 * w ** (k1 - 1)

    def _stencil_inside(self, ci: int, w: np.ndarray, size: int = 4) -> np.ndarray:
        """Whether the ``size x size`` stencil (4: cubic, 2: bilinear) of points ``w`` lies in
        cone chart ``ci``'s ``inside`` (its owned cells and the tied ghost ring)."""
        c = self.atlas.charts[self.ncyl + ci]
        ny, nx = c.shape
        lo = -1 if size == 4 else 0
        hi = lo + size - 1
        y0 = np.floor((w.imag - c.v0) / c.hy).astype(np.int64)
        x0 = np.floor((w.real - c.u0) / c.hx).astype(np.int64)
        ok = (y0 + lo >= 0) & (y0 + hi <= ny - 1) & (x0 + lo >= 0) & (x0 + hi <= nx - 1)
        y0, x0 = np.where(ok, y0, -lo), np.where(ok, x0, -lo)
        for dy in range(lo, hi + 1):
            for dx in range(lo, hi + 1):
                ok &= c.inside[y0 + dy, x0 + dx]
        return ok

    def _cone_to_cylinder(self, ci: int, w: np.ndarray):
        """Mesh points ``w`` of cone chart ``ci`` in their face's cylinder frame."""
        cc = self.cones[ci]
        b = barycentric(w[:, None], cc.face_w[None])
        f, bb = cc.locate(w, np.argmax(b.min(axis=-1), axis=1))
        z = np.sum(bb * self._face_z[f], axis=1)
        return self._face_chart[f], z

    def _cylinder_to_cone(self, ci: int, k: np.ndarray, p: np.ndarray):
        """``w`` of cylinder points ``(k, p)`` (canonical) near zero ``ci`` (NaN elsewhere)."""
        cc = self.cones[ci]
        out = np.full(p.size, np.nan + 0j)
        circ = self.cyl._circ
        r_read = self._r_switch[ci]
        fc = self._face_chart[cc.faces]
        for chart, z0 in self._zero_z[ci]:
            sel = np.flatnonzero(k == chart)
            if sel.size == 0:
                continue
            d = p[sel] - z0
            d = d - circ[chart] * np.round(d.real / circ[chart])
            near = np.abs(d) < 1.5 * r_read
            sel = sel[near]
            if sel.size == 0:
                continue
            faces = np.flatnonzero(fc == chart)
            tri = self._face_z[cc.faces[faces]]
            # the point in the frame of the faces next to this place of the zero
            q = z0 + d[near]
            b = barycentric(q[:, None], tri[None])
            mins = b.min(axis=-1)
            best = np.argmax(mins, axis=1)
            ok = mins[np.arange(sel.size), best] > -1e-9
            bb = b[np.arange(sel.size), best]
            fw = cc.face_w[faces[best]]
            # the atlas's own rule for the cells it converts: |zeta| affine on the face (the
            # corners' zeta = w^(k+1)) under r_convert, so an owned cell reads its own chart
            zc = np.sum(bb * fw ** self._k1[ci], axis=1)
            w = nearest_root(zc, self._k1[ci], np.sum(bb * fw, axis=1))
            keep = ok & (np.abs(zc) < self._r_switch[ci])
            out[sel[keep]] = w[keep]
        return out

    # ----------------------------------------------------------------- points

    def locate(self, k, u, v):
        """The chart that reads every point and its coordinates there (module docstring).

        Parameters
        ----------
        k : int or (n,) int array
            Chart of every point (cylinder or cone chart).
        u, v : (n,) float arrays
            Coordinates in chart ``k``.

        Returns
        -------
        k, u, v : (n,) ndarray
        """
        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        if u.size != v.size:
            raise ValueError(f"u and v must have one length, got {u.size} and {v.size}")
        k = np.broadcast_to(np.asarray(k, dtype=np.int64), u.shape).copy()
        nc = len(self.atlas.charts)
        if k.size and (k.min() < 0 or k.max() >= nc):
            raise ValueError(f"chart indices must lie in [0, {nc})")
        if not (np.isfinite(u).all() and np.isfinite(v).all()):
            raise ValueError("point coordinates must be finite")
        p = u + 1j * v
        stay = np.zeros(u.size, dtype=bool)
        for ci in range(len(self.cones)):
            sel = np.flatnonzero(k == self.ncyl + ci)
            if sel.size == 0:
                continue
            # on the cone chart while the point's bilinear cell is inside it (a cubic read
            # whose stencil leaves it falls back to bilinear: ConeSamplePoints)
            inner = self._stencil_inside(ci, p[sel], 2)
            stay[sel[inner]] = True
            out = sel[~inner]
            if out.size:
                k[out], p[out] = self._cone_to_cylinder(ci, p[out])
        cyl = np.flatnonzero(~stay)
        if cyl.size:
            kc, uc, vc = self.cyl.locate(k[cyl], p[cyl].real, p[cyl].imag)
            k[cyl], p[cyl] = kc, uc + 1j * vc
            for ci in range(len(self.cones)):
                w = self._cylinder_to_cone(ci, k[cyl], p[cyl])
                hit = np.isfinite(w)
                k[cyl[hit]] = self.ncyl + ci
                p[cyl[hit]] = w[hit]
        return k, p.real.copy(), p.imag.copy()

    # ----------------------------------------------------------------- fields

    def _flat(self, coeffs, name: str) -> np.ndarray:
        n = len(self.atlas.charts)
        if len(coeffs) != n:
            raise ValueError(f"{name} needs one array per chart ({n})")
        cyl = self.cyl._flat(coeffs[: self.ncyl], name)
        cones = [np.asarray(a, dtype=np.float64).ravel() for a in coeffs[self.ncyl :]]
        return np.concatenate([cyl, *cones])

    def prepare(self, fields: Sequence[np.ndarray], prefilter: bool = True) -> list[np.ndarray]:
        """Per-chart arrays for :meth:`at`: the cylinders' extended arrays
        (:meth:`CylinderSampler.prepare`, their first ghost rows as given) and the cone
        charts' grids. The fields must be exchanged (their ghost cells tied: the cone charts'
        rings, the converted cylinder cells, the cut rows): a scalar by
        :meth:`~corticonf.grid.ChartAtlas.exchange`, the components of a tangent field by
        :meth:`~corticonf.grid.ChartAtlas.exchange_vectors` (the Jacobian of the chart
        change; a scalar tie of each component would drop it). ``prefilter`` is accepted for
        the samplers' interface (Lagrange: no prefilter).

        Returns
        -------
        list of ndarray
            The cylinders' ``(ny + 2, nx)`` arrays, then the cone charts' ``(ny, nx)`` ones.
        """
        check_fields(self.atlas.charts, fields)
        tied = [np.asarray(f, dtype=np.float64) for f in fields]
        ext = self.cyl.prepare(tied[: self.ncyl])
        for e, t in zip(ext, tied[: self.ncyl], strict=True):
            # the first ghost rows as this atlas ties them (from the cone charts next to the
            # zeros), not the cylinders' own cut ties (extended row r is grid row r - 1)
            e[1] = t[0]
            e[-2] = t[-1]
        return ext + tied[self.ncyl :]

    def at(self, k, u, v) -> ConeSamplePoints:
        """Points ``(k, u, v)`` located once, to read several fields."""
        return ConeSamplePoints(self, k, u, v)
