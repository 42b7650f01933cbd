"""Fluid fields back on the mesh vertices, and tangent vectors between the mesh and the charts.

A vertex lives in one chart (:class:`corticonf.transfer.MeshGridTransfer`: ``vertex_chart``,
``vertex_uv``). The chart's frame at a vertex, ``J = dX/d(u, v)`` (3 x 2), is the area-weighted
mean over the vertex's faces of each face's linear map from its chart triangle to its 3D
triangle, the face's corners written in the vertex's chart (on the sphere a corner stored in
the other chart is moved by ``w = 1/z``, so faces across the seam count too). Then a tangent
vector with chart components ``(X^1, X^2)`` is ``J X`` in 3D, and a 3D vector ``T`` has chart
components ``(J^T J)^{-1} J^T T`` (its tangential part).
"""

from __future__ import annotations

import numpy as np

from corticonf.fluid.fields import AtlasSampler

__all__ = ["vertex_frames", "vertex_scalars", "vertex_vectors", "vectors_to_chart"]


def vertex_frames(transfer, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(n, 3, 2) chart frame ``dX/d(u, v)`` at every vertex (module docstring); NaN for a
    vertex outside every chart."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] != transfer.n_vertices:
        raise ValueError(f"V must be ({transfer.n_vertices}, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"F must be (m, 3), got {F.shape}")
    sphere = transfer.atlas.kind == "sphere"
    chart = transfer.vertex_chart
    z = transfer.vertex_uv[:, 0] + 1j * transfer.vertex_uv[:, 1]
    acc = np.zeros((V.shape[0], 3, 2))
    wsum = np.zeros(V.shape[0])
    E1 = V[F[:, 1]] - V[F[:, 0]]
    E2 = V[F[:, 2]] - V[F[:, 0]]
    area = 0.5 * np.linalg.norm(np.cross(E1, E2), axis=1)
    E = np.stack([E1, E2], axis=2)  # (m, 3, 2)
    for corner in range(3):
        home = chart[F[:, corner]]
        q = []
        for j in range(3):
            zj = z[F[:, j]]
            if sphere:
                other = chart[F[:, j]] != home
                zj = np.where(other, 1.0 / np.where(zj == 0, 1.0, zj), zj)
            q.append(zj)
        d1, d2 = q[1] - q[0], q[2] - q[0]
        Q = np.stack([np.stack([d1.real, d2.real], 1), np.stack([d1.imag, d2.imag], 1)], 1)
        det = Q[:, 0, 0] * Q[:, 1, 1] - Q[:, 0, 1] * Q[:, 1, 0]
        ok = (home >= 0) & (np.abs(det) > 1e-300)
        Qi = np.zeros_like(Q)
        Qi[ok, 0, 0] = Q[ok, 1, 1] / det[ok]
        Qi[ok, 1, 1] = Q[ok, 0, 0] / det[ok]
        Qi[ok, 0, 1] = -Q[ok, 0, 1] / det[ok]
        Qi[ok, 1, 0] = -Q[ok, 1, 0] / det[ok]
        J = E @ Qi  # (m, 3, 2): d X / d(u, v) of the face in the corner's chart
        w = np.where(ok, area, 0.0)
        np.add.at(acc, F[:, corner], J * w[:, None, None])
        np.add.at(wsum, F[:, corner], w)
    out = np.full_like(acc, np.nan)
    good = wsum > 0
    out[good] = acc[good] / wsum[good, None, None]
    return out


def vertex_scalars(transfer, fields) -> np.ndarray:
    """A per-chart scalar (vorticity, dye, stream function) at every vertex (bilinear)."""
    return transfer.to_mesh(list(fields))


def vertex_vectors(transfer, frames: np.ndarray, velocity) -> np.ndarray:
    """(n, 3) 3D tangent vectors at the vertices of a per-chart tangent field (contravariant
    components per chart, e.g. :attr:`SurfaceFluid.velocity`), read bilinearly in each vertex's
    own chart and mapped by :func:`vertex_frames`."""
    s = AtlasSampler(transfer.atlas, order=1)
    c1 = s.prepare([np.asarray(a) for a, _ in velocity])
    c2 = s.prepare([np.asarray(b) for _, b in velocity])
    k = np.maximum(transfer.vertex_chart, 0)
    # in the vertex's own chart's basis (read across the seam where |z| > 1, pushed forward)
    a, b = s.at(k, transfer.vertex_uv[:, 0], transfer.vertex_uv[:, 1]).vector(c1, c2)
    out = frames[:, :, 0] * a[:, None] + frames[:, :, 1] * b[:, None]
    out[transfer.vertex_chart < 0] = np.nan
    return out


def vectors_to_chart(frames: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(n, 2) chart components ``(J^T J)^{-1} J^T T`` of 3D vectors ``T`` (n, 3) at the
    vertices (the tangential part; the normal part is dropped)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != frames.shape[:2]:
        raise ValueError(f"T must have shape {frames.shape[:2]}, got {T.shape}")
    JtJ = np.einsum("nki,nkj->nij", frames, frames)
    JtT = np.einsum("nki,nk->ni", frames, T)
    return np.linalg.solve(JtJ, JtT[..., None])[..., 0]
