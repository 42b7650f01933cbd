"""The sphere charts as maps into R^3: points, coordinate frames, tangent vectors in 3D.

``north``: ``P(u, v) = r (2u, 2v, 1 - |z|^2) / (1 + |z|^2)`` (inverse of ``z = (X + iY)/(1 + Z)``);
``south``: the same with ``(X, Y, Z) -> (X, -Y, -Z)`` (inverse of ``w = (X - iY)/(1 - Z)``).
The frame ``(dP/du, dP/dv)`` is orthogonal with ``|dP/du|^2 = |dP/dv|^2 = lam`` (conformal), so
a coordinate-basis vector ``(X^1, X^2)`` is the 3D vector ``X^1 dP/du + X^2 dP/dv`` and back
``X^i = <T, dP/du_i> / lam``. For an atlas built from a mesh these are points and vectors on the
parameter sphere (the conformal map's image), not on the cortex.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sphere_frame", "sphere_points", "vectors_from_3d", "vectors_to_3d"]


def _sign(chart) -> np.ndarray:
    if chart.name == "north":
        return np.array([1.0, 1.0, 1.0])
    if chart.name == "south":
        return np.array([1.0, -1.0, -1.0])
    raise ValueError(f"not a sphere chart: {chart.name!r}")


def sphere_frame(chart, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points ``P`` and frame vectors ``dP/du``, ``dP/dv`` at every cell centre, each
    (3, ny, nx)."""
    U, V = chart.centres()
    d = 1.0 + U**2 + V**2
    s = _sign(chart)[:, None, None] * radius
    P = np.stack([2 * U / d, 2 * V / d, (2.0 - d) / d]) * s
    d2 = d * d
    Pu = np.stack([2 / d - 4 * U**2 / d2, -4 * U * V / d2, -4 * U / d2]) * s
    Pv = np.stack([-4 * U * V / d2, 2 / d - 4 * V**2 / d2, -4 * V / d2]) * s
    return P, Pu, Pv


def sphere_points(chart, radius: float = 1.0) -> np.ndarray:
    """(3, ny, nx) points of the sphere of ``radius`` at every cell centre of a sphere chart."""
    return sphere_frame(chart, radius)[0]


def vectors_to_3d(chart, X1: np.ndarray, X2: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """3D tangent vectors ``X^1 dP/du + X^2 dP/dv``, (3, ny, nx), of coordinate components."""
    _, Pu, Pv = sphere_frame(chart, radius)
    return Pu * np.asarray(X1) + Pv * np.asarray(X2)


def vectors_from_3d(chart, T: np.ndarray, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Coordinate components ``(X^1, X^2)`` of 3D vectors ``T`` (3, ny, nx): the tangential
    part, ``X^i = <T, dP/du_i> / |dP/du_i|^2`` (a normal part is dropped)."""
    _, Pu, Pv = sphere_frame(chart, radius)
    T = np.asarray(T, dtype=np.float64)
    lam = np.sum(Pu * Pu, axis=0)
    return np.sum(T * Pu, axis=0) / lam, np.sum(T * Pv, axis=0) / lam
