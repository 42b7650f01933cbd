"""Which vertices of a per-vertex map not to trust, so CDD inpainting can refill them."""

from __future__ import annotations

import numpy as np

from corticonf.stats import robust_z

__all__ = ["robust_z", "untrusted_vertices"]


def untrusted_vertices(
    values: np.ndarray, dropped: np.ndarray | None = None, z_threshold: float = 6.0
) -> np.ndarray:
    """Vertices whose value is a spike (``|robust z| > z_threshold``) or that cleaning dropped.

    Parameters
    ----------
    values : (n,) array
        A per-vertex map in input order, e.g. mean curvature.
    dropped : (n,) bool array, optional
        ``VertexMap.dropped``: input vertices merged or removed by cleaning, whose value was
        copied from a neighbour rather than measured.
    z_threshold : float
        Robust z-score above which a value is a spike. 6 keeps real sulcal fundi (a few
        MADs out) and catches single-vertex defects.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"values must be 1-D, got shape {values.shape}")
    if z_threshold <= 0:
        raise ValueError(f"z_threshold must be positive, got {z_threshold}")
    mask = np.abs(robust_z(values)) > z_threshold
    if dropped is not None:
        dropped = np.asarray(dropped, dtype=bool)
        if dropped.shape != values.shape:
            raise ValueError(f"dropped has shape {dropped.shape}, values {values.shape}")
        mask |= dropped
    return mask
