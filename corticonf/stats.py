"""Small statistics shared by the stages and QC: one robust z-score, one Dice coefficient."""

from __future__ import annotations

import numpy as np

#: MAD -> standard deviation of a normal distribution is MAD / 0.6745 (Iglewicz & Hoaglin 1993)
MAD_Z = 0.6745
#: mean absolute deviation -> standard deviation of a normal distribution (sqrt(pi / 2))
MEAN_AD_SCALE = 1.2533


def robust_z(x: np.ndarray) -> np.ndarray:
    """Modified z-score ``0.6745 (x - median) / MAD`` (Iglewicz & Hoaglin 1993).

    A few wild values cannot inflate it. NaN entries stay NaN and are left out of the median
    and MAD. When the MAD is 0 (more than half the values equal) the mean absolute deviation
    times 1.2533 stands in for ``MAD / 0.6745``; when that is 0 too every z is 0.

    Parameters
    ----------
    x : (n,) array of float

    Returns
    -------
    (n,) ndarray of float
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {x.shape}")
    z = np.full(x.shape, np.nan)
    ok = np.isfinite(x)
    if not ok.any():
        return z
    v = x[ok]
    med = np.median(v)
    mad = np.median(np.abs(v - med))
    if mad > 0:
        z[ok] = MAD_Z * (v - med) / mad
    else:
        mean_ad = np.mean(np.abs(v - med))
        z[ok] = (v - med) / (MEAN_AD_SCALE * mean_ad) if mean_ad > 0 else 0.0
    return z


def dice(a: np.ndarray, b: np.ndarray) -> float:
    """Dice coefficient ``2 |A & B| / (|A| + |B|)`` of two boolean masks of the same shape.

    NaN when both masks are empty (the overlap of two empty sets is undefined).
    """
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise ValueError(f"masks differ in shape: {a.shape} and {b.shape}")
    s = int(a.sum()) + int(b.sum())
    return float(2 * np.logical_and(a, b).sum() / s) if s else float("nan")
