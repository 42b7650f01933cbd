"""Charts as regular grids: conformal factor, masks, chart exchange (paper section 3).

A :class:`ChartGrid` is one conformal chart sampled on a regular cell-centred grid; on it the
surface metric is ``ds^2 = lam(x, y) (dx^2 + dy^2)``. A :class:`ChartAtlas` is the set of
charts that covers a surface with the fewest charts its topology allows:

``disk``
    one chart with an ``inside`` mask (Neumann boundary at the mask's edge);
``sphere``
    two stereographic charts: ``north`` uses ``z = (X + iY) / (1 + Z)``, ``south`` uses
    ``w = (X - iY) / (1 - Z) = 1 / z``. Each covers ``|z| <= overlap`` (past the equator) and
    *owns* ``|z| <= 1``; :meth:`ChartAtlas.exchange` fills the overlap ring of each chart from
    the other chart's owned cells;
``torus``
    one chart periodic in both axes, spanning exactly one period each way;
``flat``
    one chart with ``lam == 1`` (the plane; every operator must reduce to its 2D form).

Grid conventions: arrays are indexed ``[iy, ix]``; the centre of cell ``[iy, ix]`` is at
``(u, v) = (u0 + ix * hx, v0 + iy * hy)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage


@dataclass
class ChartGrid:
    """One conformal chart sampled on a regular grid.

    Attributes
    ----------
    name : str
        ``"disk"``, ``"north"``, ``"south"``, ``"torus"`` or ``"flat"``.
    lam : (ny, nx) ndarray
        Conformal factor ``lam = |dX|^2 / |du|^2`` at cell centres (mm^2 per unit^2 of
        parameter area). Positive everywhere (cells outside ``inside`` hold a copy of the
        nearest inside value, so operators never divide by zero).
    inside : (ny, nx) bool ndarray
        Cells where the field lives and PDEs are solved.
    owned : (ny, nx) bool ndarray
        Cells this chart is authoritative for (sphere: ``|z| <= 1``); ``inside & ~owned`` is the
        overlap that :meth:`ChartAtlas.exchange` refreshes. Equal to ``inside`` for one chart.
    hx, hy : float
        Grid spacing along ``u`` (axis 1) and ``v`` (axis 0).
    u0, v0 : float
        Parameter coordinates of the centre of cell ``[0, 0]``.
    periodic : bool
        Wrap both axes (torus); then the grid spans exactly one period each way.
    """

    name: str
    lam: np.ndarray
    inside: np.ndarray
    owned: np.ndarray
    hx: float
    hy: float
    u0: float
    v0: float
    periodic: bool = False

    @property
    def shape(self) -> tuple[int, int]:
        return self.lam.shape

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Parameter coordinates ``(U, V)`` of every cell centre, each (ny, nx)."""
        ny, nx = self.shape
        u = self.u0 + self.hx * np.arange(nx)
        v = self.v0 + self.hy * np.arange(ny)
        return np.meshgrid(u, v)

    def fractional_index(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(2, k) fractional ``[iy, ix]`` indices of parameter points, for ndimage sampling."""
        return np.vstack([(np.asarray(v) - self.v0) / self.hy, (np.asarray(u) - self.u0) / self.hx])

    def sample(self, field: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of a grid ``field`` at parameter points ``(u, v)``."""
        mode = "grid-wrap" if self.periodic else "nearest"
        return ndimage.map_coordinates(
            field, self.fractional_index(u, v), order=1, mode=mode, prefilter=False
        )


@dataclass
class ChartAtlas:
    """The charts covering one surface, and how values pass between them.

    ``kind`` is ``"disk"``, ``"sphere"``, ``"torus"`` or ``"flat"``. For ``"sphere"``,
    ``charts[0]`` is ``north`` and ``charts[1]`` is ``south``.
    """

    kind: str
    charts: list[ChartGrid]
    _exchange_plan: list | None = field(default=None, repr=False)
    #: grid specification of an atlas built from a mesh (:func:`corticonf.transfer.build_atlas`)
    spec: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in ("disk", "sphere", "torus", "flat"):
            raise ValueError(f"unknown atlas kind {self.kind!r}")
        if self.kind == "sphere" and [c.name for c in self.charts] != ["north", "south"]:
            raise ValueError("a sphere atlas needs charts ['north', 'south']")

    def refreshed_cells(self, index: int) -> np.ndarray:
        """Cells of chart ``index`` that :meth:`exchange` overwrites (sphere only).

        These are the overlap cells with ``|z| > 1 + 2h``. Their images ``|w| < 1/(1 + 2h)``
        in the other chart lie, with the whole bilinear stencil, in cells that chart owns, so a
        single exchange pass makes both charts consistent. The thin band
        ``1 < |z| <= 1 + 2h`` is evolved by both charts and integrated by neither.
        """
        c = self.charts[index]
        U, V = c.centres()
        margin = 1.0 + 2.0 * max(c.hx, c.hy)
        return c.inside & ~c.owned & (U**2 + V**2 > margin**2)

    def exchange(
        self, fields: list[np.ndarray], cells: list[np.ndarray] | None = None
    ) -> list[np.ndarray]:
        """Refresh each chart's overlap ring from the other chart (sphere); else a no-op.

        The ring of the north chart (``1 + 2h < |z| <= overlap``) maps by ``w = 1/z`` into the
        south chart's owned disk, and vice versa; values come by bilinear interpolation.
        ``cells`` (one bool array per chart) restricts the refresh to those cells of the ring,
        for a solver that only evolves a small region.
        """
        if self.kind != "sphere":
            return fields
        if self._exchange_plan is None:
            plan = []
            for me, other in ((0, 1), (1, 0)):
                ring = self.refreshed_cells(me)
                U, V = self.charts[me].centres()
                w = 1.0 / (U[ring] + 1j * V[ring])
                plan.append((ring, self.charts[other].fractional_index(w.real, w.imag), other))
            self._exchange_plan = plan
        out = [f.copy() for f in fields]
        for me, (ring, index, other) in enumerate(self._exchange_plan):
            if cells is None:
                out[me][ring] = ndimage.map_coordinates(
                    fields[other], index, order=1, mode="nearest", prefilter=False
                )
                continue
            chosen = np.asarray(cells[me], dtype=bool)[ring]
            if chosen.any():
                values = out[me][ring]
                values[chosen] = ndimage.map_coordinates(
                    fields[other], index[:, chosen], order=1, mode="nearest", prefilter=False
                )
                out[me][ring] = values
        return out

    def integrate(self, fields: list[np.ndarray]) -> float:
        """Surface integral ``sum over charts of the integral of f lam du dv`` over owned cells."""
        total = 0.0
        for c, f in zip(self.charts, fields, strict=True):
            total += float(np.sum(f[c.owned] * c.lam[c.owned]) * c.hx * c.hy)
        return total


def fill_outside(lam: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Copy the nearest inside value into every outside cell (keeps divisions by lam finite)."""
    if inside.all():
        return lam
    _, (iy, ix) = ndimage.distance_transform_edt(~inside, return_indices=True)
    return lam[iy, ix]


def flat_atlas(ny: int, nx: int, h: float = 1.0) -> ChartAtlas:
    """One chart of the plane, ``lam == 1``, all cells inside (the 2D reference case)."""
    ones = np.ones((ny, nx), dtype=bool)
    chart = ChartGrid("flat", np.ones((ny, nx)), ones, ones.copy(), h, h, 0.0, 0.0)
    return ChartAtlas("flat", [chart])


def stereographic_factor(U: np.ndarray, V: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Conformal factor of the stereographic chart of a sphere: ``4 r^2 / (1 + |z|^2)^2``."""
    return 4.0 * radius**2 / (1.0 + U**2 + V**2) ** 2


def sphere_grid_layout(
    n: int, overlap: float = 1.25, margin_cells: int = 2
) -> tuple[float, float, int]:
    """Spacing, origin and size of the square grid covering ``|z| <= overlap`` with ``n`` cells
    across the unit disk (the equator)."""
    h = 2.0 / n
    half = int(np.ceil(overlap / h)) + margin_cells
    size = 2 * half
    origin = -(half - 0.5) * h
    return h, origin, size


def analytic_sphere_atlas(n: int = 128, radius: float = 1.0, overlap: float = 1.25) -> ChartAtlas:
    """Two stereographic charts of the exact sphere of ``radius`` (``n`` cells per diameter of
    the unit disk). The test bed for operators and models on a curved closed surface."""
    h, origin, size = sphere_grid_layout(n, overlap)
    charts = []
    for name in ("north", "south"):
        u = origin + h * np.arange(size)
        U, V = np.meshgrid(u, u)
        r2 = U**2 + V**2
        inside = r2 <= overlap**2
        owned = r2 <= 1.0
        lam = stereographic_factor(U, V, radius)
        charts.append(ChartGrid(name, lam, inside, owned, h, h, origin, origin))
    return ChartAtlas("sphere", charts)


def ring_torus_conformal_v(theta: np.ndarray, R: float, r: float) -> np.ndarray:
    """Conformal coordinate ``v(theta) = int_0^theta r / (R + r cos t) dt`` of a ring torus,
    continuous on ``(-pi, pi)``."""
    s = np.sqrt(R**2 - r**2)
    return 2.0 * r / s * np.arctan(np.sqrt((R - r) / (R + r)) * np.tan(theta / 2.0))


def ring_torus_theta(v: np.ndarray, R: float, r: float) -> np.ndarray:
    """Inverse of :func:`ring_torus_conformal_v`."""
    s = np.sqrt(R**2 - r**2)
    return 2.0 * np.arctan(np.sqrt((R + r) / (R - r)) * np.tan(v * s / (2.0 * r)))


def analytic_torus_atlas(R: float = 2.0, r: float = 1.0, nu: int = 128) -> ChartAtlas:
    """The periodic conformal chart of the ring torus
    ``X = ((R + r cos t) cos p, (R + r cos t) sin p, r sin t)``: ``u = p`` (period 2 pi),
    ``v = v(t)`` (period ``2 pi r / sqrt(R^2 - r^2)``), ``lam = (R + r cos t)^2``."""
    if not R > r > 0:
        raise ValueError(f"a ring torus needs R > r > 0, got R={R}, r={r}")
    period_v = 2.0 * np.pi * r / np.sqrt(R**2 - r**2)
    hx = 2.0 * np.pi / nu
    nv = max(4, int(round(period_v / hx)))
    hy = period_v / nv
    u0, v0 = -np.pi + hx / 2, -period_v / 2 + hy / 2
    U, V = np.meshgrid(u0 + hx * np.arange(nu), v0 + hy * np.arange(nv))
    lam = (R + r * np.cos(ring_torus_theta(V, R, r))) ** 2
    ones = np.ones_like(lam, dtype=bool)
    chart = ChartGrid("torus", lam, ones, ones.copy(), hx, hy, u0, v0, periodic=True)
    return ChartAtlas("torus", [chart])
