"""Quadrature and atlas-level application of the one-chart operators.

Integrals use the atlas's one quadrature (:mod:`corticonf.grid.quadrature`: a smooth partition
of unity on the sphere, the owned cells elsewhere), carried by every chart as
``chart.quad_weight``; overlap values come from the atlas's one exchange
(:meth:`corticonf.grid.ChartAtlas.exchange`). Nothing here re-implements either.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from corticonf.grid import ChartAtlas, ChartGrid, partition_of_unity
from corticonf.operators.calculus import dirac, gradient
from corticonf.operators.stencils import check_field as _check_field

__all__ = [
    "exchange",
    "integrate",
    "level_set_length",
    "on_atlas",
    "partition_of_unity",
    "surface_integral",
]


def surface_integral(f: np.ndarray, chart: ChartGrid, weight: np.ndarray | None = None) -> float:
    """Surface integral ``int f dS = sum w f lam hx hy`` over this chart (``dS = lam dx dy``).

    ``w`` is the chart's quadrature weight (``chart.quad_weight``: its share of the atlas's
    partition of unity), so the sum over the charts of an atlas is :meth:`ChartAtlas.integrate`.
    ``weight`` overrides it (e.g. ``chart.owned`` for the sharp cut).

    Parameters
    ----------
    f : (ny, nx) ndarray
    chart : ChartGrid
    weight : (ny, nx) ndarray, optional
        Quadrature weights in [0, 1].

    Returns
    -------
    float
    """
    f = _check_field(f, chart)
    w = chart.quad_weight if weight is None else _check_field(weight, chart, "weight")
    sel = w != 0
    return float(np.sum((w * f * chart.lam)[sel]) * chart.hx * chart.hy)


def level_set_length(
    psi: np.ndarray, chart: ChartGrid, width: float, weight: np.ndarray | None = None
) -> float:
    """Length of ``{psi = 0}`` on this chart by the co-area formula (eq. 3).

    ``L = int_M delta(psi) |grad_M psi|_M dS = int sqrt(lam) delta_width(psi) |grad psi| dx dy``
    with the smoothed delta :func:`~corticonf.operators.dirac` and central-difference
    ``grad psi``, integrated with the chart's quadrature weight. Sum over the charts of an atlas
    for the total length.

    Parameters
    ----------
    psi : (ny, nx) ndarray
        Level-set function (need not be a distance function).
    chart : ChartGrid
    width : float
        Half-width of the smoothed delta in units of ``psi``; choose it so that it spans
        about 2-3 cells, i.e. ``width ~ 2.5 h |grad psi|``.
    weight : (ny, nx) ndarray, optional
        Quadrature weights (see :func:`surface_integral`); default: the chart's.

    Returns
    -------
    float
        Length in surface units (mm on a cortex).
    """
    psi = _check_field(psi, chart, "psi")
    fx, fy = gradient(psi, chart)
    # int delta |grad_M psi|_M dS with |grad_M psi|_M dS = sqrt(lam) |grad psi| dx dy
    density = dirac(psi, width) * np.hypot(fx, fy) / np.sqrt(chart.lam)
    return surface_integral(density, chart, weight)


def integrate(atlas: ChartAtlas, fields: Sequence[np.ndarray]) -> float:
    """Surface integral ``int_M f dS`` over a whole atlas: :meth:`ChartAtlas.integrate`."""
    return atlas.integrate(fields)


def exchange(
    atlas: ChartAtlas, fields: Sequence[np.ndarray], order: int = 3, ring: str = "full"
) -> list[np.ndarray]:
    """The atlas's exchange with the options for one-shot evaluation: cubic, whole ring.

    ``atlas.exchange(fields, order=order, ring=ring)`` (:mod:`corticonf.grid.exchange`): a field
    valid on each chart's owned cells becomes valid on the whole ``inside`` region, so that
    second-order operators stay second order next to the seam.
    """
    if len(fields) != len(atlas.charts):
        raise ValueError(f"atlas has {len(atlas.charts)} charts but got {len(fields)} fields")
    checked = [
        _check_field(f, c, f"fields[{k}]")
        for k, (f, c) in enumerate(zip(fields, atlas.charts, strict=True))
    ]
    return atlas.exchange(checked, order=order, ring=ring)


def on_atlas(
    op: Callable[..., np.ndarray],
    atlas: ChartAtlas,
    fields: Sequence[np.ndarray],
    **kwargs,
) -> list[np.ndarray]:
    """Exchange the overlap of a multi-chart atlas (:func:`exchange`), then apply ``op`` per chart.

    Parameters
    ----------
    op : callable
        ``op(f, chart, **kwargs) -> (ny, nx) ndarray``, e.g. :func:`laplace_beltrami`.
    atlas : ChartAtlas
    fields : list of (ny, nx) ndarray
        One field per chart of ``atlas``.
    **kwargs
        Passed to ``op``.

    Returns
    -------
    list of (ny, nx) ndarray
    """
    if len(fields) != len(atlas.charts):
        raise ValueError(f"atlas has {len(atlas.charts)} charts but got {len(fields)} fields")
    fields = exchange(atlas, fields)
    return [op(f, c, **kwargs) for f, c in zip(fields, atlas.charts, strict=True)]
