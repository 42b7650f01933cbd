"""Shared plumbing of the surface image models: results, input checks, atlas-wide reductions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from corticonf.grid import ChartAtlas, ChartGrid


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


def cell_area(c: ChartGrid) -> np.ndarray:
    """Surface area ``lam hx hy`` of every cell, zero off the owned cells (no double counting)."""
    return np.where(c.owned, c.lam * (c.hx * c.hy), 0.0)


def atlas_sum(atlas: ChartAtlas, fields: Sequence[np.ndarray], weights=None) -> float:
    """Sum of ``f * weight`` over owned cells of all charts (weights default to the cell area)."""
    if weights is None:
        weights = [cell_area(c) for c in atlas.charts]
    return float(sum(np.sum(f * w) for f, w in zip(fields, weights, strict=True)))


def face_masks(c: ChartGrid) -> tuple[np.ndarray, np.ndarray]:
    """Open forward faces: ``mx[iy, ix]`` for the face to ``[iy, ix+1]``, ``my`` to ``[iy+1, ix]``.

    A face is open when both cells are inside; on a non-periodic chart the last column/row has
    no forward face. Closed faces carry no flux: the zero-flux (Neumann) condition.
    """
    ins = c.inside
    if c.periodic:
        mx = ins & np.roll(ins, -1, axis=1)
        my = ins & np.roll(ins, -1, axis=0)
    else:
        mx = np.zeros_like(ins)
        my = np.zeros_like(ins)
        mx[:, :-1] = ins[:, :-1] & ins[:, 1:]
        my[:-1, :] = ins[:-1, :] & ins[1:, :]
    return mx, my


def forward(f: np.ndarray, axis: int, periodic: bool) -> np.ndarray:
    """``f[i+1] - f[i]`` along ``axis`` (zero at the last index unless periodic)."""
    if periodic:
        return np.roll(f, -1, axis=axis) - f
    d = np.zeros_like(f)
    if axis == 1:
        d[:, :-1] = f[:, 1:] - f[:, :-1]
    else:
        d[:-1, :] = f[1:, :] - f[:-1, :]
    return d


def backward_shift(f: np.ndarray, axis: int, periodic: bool) -> np.ndarray:
    """``f[i-1]`` along ``axis`` (zero at index 0 unless periodic)."""
    if periodic:
        return np.roll(f, 1, axis=axis)
    s = np.zeros_like(f)
    if axis == 1:
        s[:, 1:] = f[:, :-1]
    else:
        s[1:, :] = f[:-1, :]
    return s
