"""Fields on an atlas at arbitrary surface points: sampling scalars and tangent vectors across
chart seams, stream-function velocities, harmonic fields, curl and divergence.

A surface point is ``(chart, u, v)``: a chart index and parameter coordinates in it. On the
sphere a point of chart ``k`` with ``|z| > 1`` (``z = u + i v``) is read from the other chart
at ``w = 1/z`` (every stencil then lies in cells that chart owns); a tangent vector read there,
``eta = X^1 + i X^2`` in the other chart, is ``xi = (dz/dw) eta = -z^2 eta`` in chart ``k``
(the Jacobian of ``w = 1/z``, :func:`corticonf.grid.chart_change_derivative`). Covariant
components (a 1-form, ``alpha = alpha_1 + i alpha_2``) transform with the transposed Jacobian,
``alpha_k = conj(dw/dz) alpha_other``. Periodic charts wrap; a walled chart clamps.

Velocity from a stream function (vorticity form, conformal metric ``lam (du^2 + dv^2)``)::

    u^1 = (-psi_v + a) / lam,   u^2 = (psi_u + b) / lam,   omega = Delta_M psi = (1/lam) L psi

(``a du + b dv`` is the harmonic 1-form of a torus: the flow through its two cycles, which a
stream function misses). ``div_M u = (1/lam) (d_u(lam u^1) + d_v(lam u^2))`` (eq. 7) vanishes
identically, and with central differences exactly, because the differences commute.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from corticonf.grid import ChartAtlas

__all__ = [
    "AtlasSampler",
    "curl",
    "divergence",
    "stream_velocity",
]


def _central(f: np.ndarray, chart) -> tuple[np.ndarray, np.ndarray]:
    """Central differences ``(f_u, f_v)`` of a field valid on the whole array (edges one-sided
    copies; wraps on a periodic chart)."""
    if chart.periodic:
        fu = (np.roll(f, -1, 1) - np.roll(f, 1, 1)) / (2 * chart.hx)
        fv = (np.roll(f, -1, 0) - np.roll(f, 1, 0)) / (2 * chart.hy)
        return fu, fv
    p = np.pad(f, 1, mode="constant")
    fu = (p[1:-1, 2:] - p[1:-1, :-2]) / (2 * chart.hx)
    fv = (p[2:, 1:-1] - p[:-2, 1:-1]) / (2 * chart.hy)
    return fu, fv


def stream_velocity(
    psi: np.ndarray, chart, harmonic: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Chart velocity ``(u^1, u^2) = ((-psi_v + a)/lam, (psi_u + b)/lam)`` (module docstring).

    Parameters
    ----------
    psi : (ny, nx) ndarray
        Stream function, valid on ``inside`` (zero ghosts outside: a wall).
    chart : ChartGrid
    harmonic : (a, b), optional
        Harmonic 1-form ``a du + b dv`` (torus).

    Returns
    -------
    u1, u2 : (ny, nx) ndarray
        Contravariant (coordinate-basis) components: ``du/dt``, ``dv/dt`` of a particle.
    """
    pu, pv = _central(np.asarray(psi, dtype=np.float64), chart)
    return (-pv + harmonic[0]) / chart.lam, (pu + harmonic[1]) / chart.lam


def divergence(u1: np.ndarray, u2: np.ndarray, chart) -> np.ndarray:
    """Surface divergence ``(1/lam)(d_u(lam u^1) + d_v(lam u^2))`` (eq. 7), central differences."""
    a, _ = _central(chart.lam * u1, chart)
    _, b = _central(chart.lam * u2, chart)
    return (a + b) / chart.lam


def curl(u1: np.ndarray, u2: np.ndarray, chart) -> np.ndarray:
    """Scalar curl ``omega = (1/lam)(d_u(lam u^2) - d_v(lam u^1))`` of a tangent field
    (contravariant components), central differences."""
    a, _ = _central(chart.lam * u2, chart)
    _, b = _central(chart.lam * u1, chart)
    return (a - b) / chart.lam


class AtlasSampler:
    """Interpolation of atlas fields at surface points ``(chart, u, v)``, across seams.

    Parameters
    ----------
    atlas : ChartAtlas
    order : {1, 3}, optional
        Bilinear, or cubic B-spline (with the spline prefilter of each chart's field, the
        field first extended from ``inside`` by nearest-inside copies; a wall's outside is 0).
    """

    def __init__(self, atlas: ChartAtlas, order: int = 3) -> None:
        if order not in (1, 3):
            raise ValueError(f"order must be 1 or 3, got {order!r}")
        self.atlas = atlas
        self.order = order
        self.sphere = atlas.kind == "sphere"
        self._fill = []
        for c in atlas.charts:
            if c.inside.all() or not self.sphere:
                self._fill.append(None)
            else:
                _, (iy, ix) = ndimage.distance_transform_edt(~c.inside, return_indices=True)
                self._fill.append((iy, ix))

    # ----------------------------------------------------------------- points

    def locate(self, k: np.ndarray, u: np.ndarray, v: np.ndarray):
        """Canonical ``(chart, u, v)`` of points: sphere points with ``|z| > 1`` move to the
        other chart (``w = 1/z``); periodic charts wrap into one period; walled charts clamp
        into the chart's array."""
        k = np.asarray(k, dtype=np.int64).copy()
        u = np.asarray(u, dtype=np.float64).copy()
        v = np.asarray(v, dtype=np.float64).copy()
        if self.sphere:
            z = u + 1j * v
            out = np.abs(z) > 1.0
            if np.any(out):
                w = 1.0 / z[out]
                u[out], v[out] = w.real, w.imag
                k[out] = 1 - k[out]
            return k, u, v
        c = self.atlas.charts[0]
        ny, nx = c.shape
        if c.periodic:
            u = c.u0 - 0.5 * c.hx + np.mod(u - c.u0 + 0.5 * c.hx, nx * c.hx)
            v = c.v0 - 0.5 * c.hy + np.mod(v - c.v0 + 0.5 * c.hy, ny * c.hy)
        else:
            u = np.clip(u, c.u0, c.u0 + (nx - 1) * c.hx)
            v = np.clip(v, c.v0, c.v0 + (ny - 1) * c.hy)
        return k, u, v

    # ----------------------------------------------------------------- fields

    def prepare(self, fields: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Per-chart coefficient arrays for :meth:`sample` (spline prefilter once per field)."""
        out = []
        for f, c, fill in zip(fields, self.atlas.charts, self._fill, strict=True):
            f = np.asarray(f, dtype=np.float64)
            if fill is not None:
                f = f[fill]
            if self.order == 3:
                mode = "grid-wrap" if c.periodic else ("nearest" if self.sphere else "constant")
                f = ndimage.spline_filter(f, 3, output=np.float64, mode=mode)
            out.append(f)
        return out

    def _at(self, coeffs, k, u, v) -> np.ndarray:
        out = np.empty(u.shape)
        for j, (cf, c) in enumerate(zip(coeffs, self.atlas.charts, strict=True)):
            sel = k == j
            if not np.any(sel):
                continue
            if c.periodic:
                mode = "grid-wrap"
            else:
                mode = "nearest" if self.sphere else "constant"
            out[sel] = ndimage.map_coordinates(
                cf,
                c.fractional_index(u[sel], v[sel]),
                order=self.order,
                mode=mode,
                prefilter=False,
            )
        return out

    def sample(self, coeffs, k, u, v) -> np.ndarray:
        """Scalar field (coefficients from :meth:`prepare`) at points ``(k, u, v)``."""
        kk, uu, vv = self.locate(k, u, v)
        return self._at(coeffs, kk, uu, vv)

    def sample_vector(self, coeffs1, coeffs2, k, u, v, covariant: bool = False):
        """Tangent field (components prepared per chart) at points ``(k, u, v)``, returned in
        chart ``k``'s coordinate basis (pushed through the chart change where the point was read
        from the other chart)."""
        kk, uu, vv = self.locate(k, u, v)
        a = self._at(coeffs1, kk, uu, vv)
        b = self._at(coeffs2, kk, uu, vv)
        moved = kk != np.asarray(k)
        if np.any(moved):
            w = uu[moved] + 1j * vv[moved]  # coordinate in the chart it was read from
            eta = a[moved] + 1j * b[moved]
            # dz/dw = -1/w^2 (contravariant); covariant: conj(dw/dz) = conj(-1/z^2) = -conj(w^2)
            xi = -np.conj(w * w) * eta if covariant else -eta / (w * w)
            a[moved], b[moved] = xi.real, xi.imag
        return a, b
