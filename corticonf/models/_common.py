"""Shared plumbing of the surface image models: results, input checks, atlas-wide sums.

Stencils live in :mod:`corticonf.operators`, the quadrature in :mod:`corticonf.grid`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from corticonf.grid import ChartAtlas


@dataclass
class ModelResult:
    """Output of an atlas-level model.

    Attributes
    ----------
    fields : list of (ny, nx) ndarray
        One result field per chart (Chan-Vese: the level set; ROF: the denoised map; CDD: the
        inpainted map). Charts of a sphere atlas agree on their overlap (exchanged).
    energy : list of float
        The model's discrete energy before the first and after every iteration.
    n_iter : int
        Iterations run.
    converged : bool
        Whether the stopping tolerance was met before ``max_num_iter``.
    info : dict
        Model-specific extras (Chan-Vese region means ``c1``, ``c2``; step sizes; ...).
    """

    fields: list[np.ndarray]
    energy: list[float]
    n_iter: int
    converged: bool
    info: dict = field(default_factory=dict)


def check_atlas(atlas: ChartAtlas) -> ChartAtlas:
    if not isinstance(atlas, ChartAtlas):
        raise ValueError(f"atlas must be a corticonf.grid.ChartAtlas, got {type(atlas).__name__}")
    return atlas


def check_fields(atlas: ChartAtlas, fields, name: str) -> list[np.ndarray]:
    """One finite real (ny, nx) float64 array per chart (a bare array is accepted for 1 chart)."""
    if isinstance(fields, np.ndarray) and len(atlas.charts) == 1 and fields.ndim == 2:
        fields = [fields]
    if not isinstance(fields, Sequence | np.ndarray) or len(fields) != len(atlas.charts):
        raise ValueError(
            f"{name} must be a list of one grid field per chart ({len(atlas.charts)} charts)"
        )
    out = []
    for f, c in zip(fields, atlas.charts, strict=True):
        f = np.asarray(f)
        if f.shape != c.shape:
            raise ValueError(f"{name} for chart {c.name!r} has shape {f.shape}, expected {c.shape}")
        if np.iscomplexobj(f) or not (np.issubdtype(f.dtype, np.number) or f.dtype == bool):
            raise ValueError(f"{name} must be real numeric, got dtype {f.dtype}")
        f = f.astype(np.float64)
        if not np.isfinite(f[c.inside]).all():
            raise ValueError(f"{name} has NaN or infinite values inside chart {c.name!r}")
        out.append(f)
    return out


def check_positive(**kw: float) -> None:
    for k, v in kw.items():
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{k} must be a positive number, got {v}")


def check_nonnegative(**kw: float) -> None:
    for k, v in kw.items():
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{k} must be a non-negative number, got {v}")


def check_iter(max_num_iter: int) -> int:
    if int(max_num_iter) != max_num_iter or max_num_iter < 0:
        raise ValueError(f"max_num_iter must be a non-negative integer, got {max_num_iter}")
    return int(max_num_iter)


def cell_areas(atlas: ChartAtlas) -> list[np.ndarray]:
    """Quadrature weight ``w lam hx hy`` of every cell per chart: the atlas's one quadrature
    (:mod:`corticonf.grid.quadrature`; on a sphere a smooth partition of unity, so no point is
    counted twice; on one chart the owned cells)."""
    return atlas.cell_weights()


def atlas_sum(atlas: ChartAtlas, fields: Sequence[np.ndarray], weights=None) -> float:
    """``sum f * weight`` over all charts (weights default to :func:`cell_areas`)."""
    if weights is None:
        weights = cell_areas(atlas)
    return float(sum(np.sum(f * w) for f, w in zip(fields, weights, strict=True)))
