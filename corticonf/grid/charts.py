"""Charts as regular grids: conformal factor, masks, the atlas (paper section 3).

A :class:`ChartGrid` is one conformal chart sampled on a regular cell-centred grid; on it the
surface metric is ``ds^2 = lam(x, y) (dx^2 + dy^2)``. A :class:`ChartAtlas` is the set of
charts that covers a surface with the fewest charts its topology allows:

``disk``
    one chart with an ``inside`` mask (Neumann boundary at the mask's edge);
``sphere``
    two stereographic charts: ``north`` uses ``z = (X + iY) / (1 + Z)``, ``south`` uses
    ``w = (X - iY) / (1 - Z) = 1 / z``. Each covers ``|z| <= overlap`` (past the equator) and
    *owns* ``|z| <= 1``; :meth:`ChartAtlas.exchange` fills the overlap ring of each chart from
    the other chart (:mod:`corticonf.grid.exchange`: scalars and tangent vectors, bilinear or
    cubic, outer or full ring); integrals use the smooth partition of unity of
    :mod:`corticonf.grid.quadrature`;
``torus``
    one chart periodic in both axes, spanning exactly one period each way;
``flat``
    one chart with ``lam == 1`` (the plane; every operator must reduce to its 2D form).

Grid conventions: arrays are indexed ``[iy, ix]``; the centre of cell ``[iy, ix]`` is at
``(u, v) = (u0 + ix * hx, v0 + iy * hy)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from corticonf.grid import exchange as _exchange
from corticonf.grid import quadrature as _quadrature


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
    weight : (ny, nx) ndarray, optional
        Quadrature weight of every cell in [0, 1] (:mod:`corticonf.grid.quadrature`); ``None``
        until the chart joins an atlas, which sets it (a sphere: its partition of unity; one
        chart: ``owned``). Read it as :attr:`quad_weight`.

    The arrays are treated as immutable once the chart is made: operators cache derived masks
    on the chart (make a new chart, e.g. with :func:`dataclasses.replace`, to change them).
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
    weight: np.ndarray | None = field(default=None, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.lam.shape

    @property
    def quad_weight(self) -> np.ndarray:
        """Quadrature weight per cell: :attr:`weight`, or ``owned`` for a chart of no atlas."""
        if self.weight is not None:
            return self.weight
        if "owned_weight" not in self._cache:
            self._cache["owned_weight"] = self.owned.astype(np.float64)
        return self._cache["owned_weight"]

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

    ``kind`` is ``"disk"``, ``"rectangle"``, ``"sphere"``, ``"torus"`` or ``"flat"``. For
    ``"sphere"``,
    ``charts[0]`` is ``north`` and ``charts[1]`` is ``south``.
    """

    kind: str
    charts: list[ChartGrid]
    _plans: dict = field(default_factory=dict, repr=False, compare=False)
    #: grid specification of an atlas built from a mesh (:func:`corticonf.transfer.build_atlas`)
    spec: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in ("disk", "rectangle", "sphere", "torus", "flat"):
            raise ValueError(f"unknown atlas kind {self.kind!r}")
        if self.kind == "sphere" and [c.name for c in self.charts] != ["north", "south"]:
            raise ValueError("a sphere atlas needs charts ['north', 'south']")
        if any(c.weight is None for c in self.charts):
            for c, w in zip(self.charts, _quadrature.partition_of_unity(self), strict=True):
                if c.weight is None:
                    c.weight = w

    def refreshed_cells(self, index: int, ring: str = "outer") -> np.ndarray:
        """Cells of chart ``index`` that :meth:`exchange` with ``ring`` overwrites (sphere only).

        ``"outer"`` (the default of :meth:`exchange`): the overlap cells with ``|z| > 1 + 2h``.
        Their images ``|w| < 1/(1 + 2h)`` in the other chart lie, with the whole bilinear
        stencil, in cells that chart owns, so a single exchange pass makes both charts
        consistent. The thin band ``1 < |z| <= 1 + 2h`` is evolved by both charts.
        """
        return _exchange.exchange_cells(self, index, ring)

    def exchange(
        self,
        fields: Sequence[np.ndarray],
        cells: Sequence[np.ndarray] | None = None,
        *,
        order: int = 1,
        ring: str = "outer",
    ) -> list[np.ndarray]:
        """Refresh each chart's overlap ring from the other chart (sphere); else copies.

        The one exchange of scalars (:func:`corticonf.grid.exchange.exchange_scalars`): the
        ring cells at ``z`` take the other chart's field at ``w = 1/z``. Defaults (bilinear,
        ``ring='outer'``) suit time-stepping solvers; ``order=3, ring='full'`` suits one-shot
        evaluation of a field valid only on owned cells (:func:`corticonf.operators.on_atlas`).
        ``cells`` (one bool array per chart) restricts the refresh to those cells of the ring,
        for a solver that only evolves a small region. Interpolation weights are computed once
        per ``(order, ring)`` and kept on the atlas.
        """
        return _exchange.exchange_scalars(self, fields, order=order, ring=ring, cells=cells)

    def exchange_vectors(
        self,
        fields: Sequence[tuple[np.ndarray, np.ndarray]],
        cells: Sequence[np.ndarray] | None = None,
        *,
        order: int = 1,
        ring: str = "outer",
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`exchange` for tangent vector fields ``(X^1, X^2)`` per chart: components
        interpolated and pushed forward by the Jacobian of ``w = 1/z``
        (:func:`corticonf.grid.exchange.exchange_vectors`)."""
        return _exchange.exchange_vectors(self, fields, order=order, ring=ring, cells=cells)

    def cell_weights(self) -> list[np.ndarray]:
        """Quadrature weight ``w lam hx hy`` of every cell, per chart (the one quadrature,
        :mod:`corticonf.grid.quadrature`); computed once and kept."""
        if "cell_weights" not in self._plans:
            self._plans["cell_weights"] = [_quadrature.cell_weights(c) for c in self.charts]
        return self._plans["cell_weights"]

    def integrate(self, fields: Sequence[np.ndarray]) -> float:
        """Surface integral ``sum over charts of sum w f lam hx hy`` (the partition of unity
        of :mod:`corticonf.grid.quadrature`)."""
        return _quadrature.integrate(self, fields)


def nearest_inside_index(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(iy, ix)``, the nearest ``inside`` cell of every cell (itself where inside): the
    nearest-inside extension of a field, ``f[iy, ix]``, used by :func:`fill_outside`, the
    exchange's cubic prefilter and :class:`~corticonf.grid.AtlasSampler`."""
    _, (iy, ix) = ndimage.distance_transform_edt(~np.asarray(inside, bool), return_indices=True)
    return iy, ix


def fill_outside(lam: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Copy the nearest inside value into every outside cell (keeps divisions by lam finite)."""
    if inside.all():
        return lam
    iy, ix = nearest_inside_index(inside)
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
