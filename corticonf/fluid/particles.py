"""Passive particles on an atlas: positions ``(chart, u, v)`` moved by the surface velocity.

Each step moves a particle by Heun's rule with the velocity at the start and at the end of
the step, ``x* = x + dt u^n(x)``, ``x_new = x + dt (u^n(x) + u^{n+1}(x*)) / 2``, both read
across seams by :class:`~corticonf.fluid.fields.AtlasSampler` (bilinear; vectors pushed
through the chart change). After the move a particle re-enters its canonical chart: on the
sphere it changes chart when ``|z| > 1`` (``w = 1/z``), on a torus it wraps, at a wall it
stops at the last cell centre. The paper's step 5 is the forward-Euler version of this.

An optional drift (:meth:`Particles.set_drift`, a tangent field held in time) is added to the
flow for the particles only, as :meth:`SurfaceFluid.set_dye` does for the dye: snow settling
down the surface moves with ``u + drift``.
"""

from __future__ import annotations

import numpy as np

from corticonf.fluid.fields import AtlasSampler

__all__ = ["Particles", "sphere_positions"]


class Particles:
    """A set of passive particles.

    Parameters
    ----------
    sampler : AtlasSampler
    chart : (n,) int array
        Chart index of every particle.
    u, v : (n,) float arrays
        Parameter coordinates in that chart.
    """

    def __init__(self, sampler: AtlasSampler, chart, u, v) -> None:
        chart = np.atleast_1d(np.asarray(chart, dtype=np.int64))
        u = np.atleast_1d(np.asarray(u, dtype=np.float64))
        v = np.atleast_1d(np.asarray(v, dtype=np.float64))
        if not (chart.shape == u.shape == v.shape) or chart.ndim != 1:
            raise ValueError("chart, u and v must be 1D arrays of one length")
        if np.any((chart < 0) | (chart >= len(sampler.atlas.charts))):
            raise ValueError(f"chart indices must lie in [0, {len(sampler.atlas.charts)})")
        if not (np.isfinite(u).all() and np.isfinite(v).all()):
            raise ValueError("particle coordinates must be finite")
        self.sampler = sampler
        self.chart, self.u, self.v = sampler.locate(chart, u, v)
        self._drift = None

    def set_drift(self, drift) -> None:
        """A velocity of the particles relative to the fluid (contravariant components per
        chart, e.g. :attr:`SurfaceFluid.dye_drift`), added at every :meth:`advance`; ``None``
        removes it."""
        if drift is None:
            self._drift = None
            return
        charts = self.sampler.atlas.charts
        if len(drift) != len(charts):
            raise ValueError(f"drift needs one (X^1, X^2) pair per chart ({len(charts)})")
        for (a, b), c in zip(drift, charts, strict=True):
            if np.shape(a) != c.shape or np.shape(b) != c.shape:
                raise ValueError(f"drift components of chart {c.name!r} must have shape {c.shape}")
            if not (np.isfinite(a[c.inside]).all() and np.isfinite(b[c.inside]).all()):
                raise ValueError(f"drift has NaN or infinite values inside chart {c.name!r}")
        s = self.sampler
        self._drift = (s.prepare([np.asarray(a) for a, _ in drift]),
                       s.prepare([np.asarray(b) for _, b in drift]))  # fmt: skip

    def __len__(self) -> int:
        return self.chart.size

    def _velocity(self, vel, k, u, v):
        s = self.sampler
        c1 = s.prepare([a for a, _ in vel])
        c2 = s.prepare([b for _, b in vel])
        pts = s.at(k, u, v)
        a, b = pts.vector(c1, c2)
        if self._drift is not None:
            da, db = pts.vector(*self._drift)
            a, b = a + da, b + db
        return a, b

    def advance(self, vel_old, vel_new, dt: float) -> None:
        """Move every particle over one step of length ``dt`` (module docstring)."""
        k, u, v = self.chart, self.u, self.v
        a0, b0 = self._velocity(vel_old, k, u, v)
        a1, b1 = self._velocity(vel_new, k, u + dt * a0, v + dt * b0)
        self.chart, self.u, self.v = self.sampler.locate(
            k, u + 0.5 * dt * (a0 + a1), v + 0.5 * dt * (b0 + b1)
        )


def sphere_positions(chart, u, v, radius: float = 1.0) -> np.ndarray:
    """(n, 3) points of a sphere of ``radius`` for positions on its two stereographic charts
    (0 north, 1 south; :mod:`corticonf.grid.embedding`)."""
    chart = np.asarray(chart)
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    d = 1.0 + u * u + v * v
    P = np.stack([2 * u / d, 2 * v / d, (2.0 - d) / d], axis=1) * radius
    south = chart == 1
    P[south, 1:] *= -1.0
    return P
