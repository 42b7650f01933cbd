"""Discrete differential geometry on triangle meshes: the intrinsic reference.

The cotangent Laplace-Beltrami operator, the lumped (Voronoi-barycentric) mass matrix, per-face
gradients, corner angles and normals. Conformal maps, curvature and the tests of the grid
operators all build on these; they live in one place.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def corner_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Interior angle at each corner, (m, 3), radians; column k is the angle at ``F[:, k]``.

    ``V`` may be (n, 2) or (n, 3).
    """
    P = [V[F[:, k]] for k in range(3)]
    out = np.empty((len(F), 3))
    for k in range(3):
        a = P[(k + 1) % 3] - P[k]
        b = P[(k + 2) % 3] - P[k]
        cos = np.einsum("ij,ij->i", a, b)
        if V.shape[1] == 2:
            sin = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        else:
            sin = np.linalg.norm(np.cross(a, b), axis=1)
        out[:, k] = np.arctan2(sin, cos)
    return out


def cotangent_weights(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """cot of the angle opposite each edge; column k belongs to edge (F[:, k+1], F[:, k+2])."""
    P = [V[F[:, k]] for k in range(3)]
    cot = np.empty((len(F), 3))
    for k in range(3):
        a = P[(k + 1) % 3] - P[k]
        b = P[(k + 2) % 3] - P[k]
        dot = np.einsum("ij,ij->i", a, b)
        if V.shape[1] == 2:
            cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        else:
            cross = np.linalg.norm(np.cross(a, b), axis=1)
        cot[:, k] = dot / np.maximum(cross, 1e-300)
    return cot


def cotangent_laplacian(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Symmetric cotangent stiffness matrix L (n, n), positive semi-definite.

    ``L @ f`` is the weak (integrated) negative Laplacian: for the pointwise Laplace-Beltrami
    use ``-M^{-1} L f`` with :func:`mass_matrix`. Rows sum to zero.
    """
    n = V.shape[0]
    cot = cotangent_weights(V, F)
    i = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    w = 0.5 * np.concatenate([cot[:, 0], cot[:, 1], cot[:, 2]])
    W = sp.coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
    W = W + W.T
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Unsigned triangle areas (m,); ``V`` may be (n, 2) or (n, 3)."""
    a = V[F[:, 1]] - V[F[:, 0]]
    b = V[F[:, 2]] - V[F[:, 0]]
    if V.shape[1] == 2:
        return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    return 0.5 * np.linalg.norm(np.cross(a, b), axis=1)


def signed_areas_2d(UV: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed areas of triangles in the plane (positive = counter-clockwise)."""
    a = UV[F[:, 1]] - UV[F[:, 0]]
    b = UV[F[:, 2]] - UV[F[:, 0]]
    return 0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def mass_matrix(V: np.ndarray, F: np.ndarray) -> sp.dia_matrix:
    """Lumped (barycentric) mass matrix: a third of each incident face's area per vertex."""
    n = V.shape[0]
    A = face_areas(V, F) / 3.0
    m = np.bincount(F.ravel(), weights=np.repeat(A, 3), minlength=n)
    return sp.diags(m)


def face_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit length)."""
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # length = 2 * area
    out = np.zeros_like(V, dtype=np.float64)
    for k in range(3):
        np.add.at(out, F[:, k], N)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)


def face_gradient(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Sparse (3m, n) operator: per-face gradient of a piecewise-linear vertex function.

    Rows ``3*f + d`` hold component ``d`` of the gradient on face ``f`` (3D vectors in the
    face plane).
    """
    n, m = V.shape[0], len(F)
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    dblA = np.linalg.norm(N, axis=1)
    Nu = N / np.maximum(dblA, 1e-300)[:, None]
    rows, cols, vals = [], [], []
    for k in range(3):
        # gradient of the hat function of corner k is (N x e_k) / (2A), e_k the opposite edge
        e = V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]]
        g = np.cross(Nu, e) / np.maximum(dblA, 1e-300)[:, None]
        for d in range(3):
            rows.append(3 * np.arange(m) + d)
            cols.append(F[:, k])
            vals.append(g[:, d])
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * m, n)
    )


def vertex_adjacency(F: np.ndarray, n: int) -> sp.csr_matrix:
    """Binary symmetric vertex adjacency matrix."""
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    return A.tocsr()


def smooth_vertex_values(values: np.ndarray, F: np.ndarray, steps: int) -> np.ndarray:
    """``steps`` rounds of averaging each vertex with its one-ring neighbours (FreeSurfer style)."""
    values = np.asarray(values, dtype=np.float64)
    if steps <= 0:
        return values.copy()
    A = vertex_adjacency(F, values.shape[0])
    A = A + sp.identity(values.shape[0], format="csr")
    deg = np.asarray(A.sum(axis=1)).ravel()
    P = sp.diags(1.0 / deg) @ A
    out = values
    for _ in range(steps):
        out = P @ out
    return out
