"""Discrete differential geometry on triangle meshes: the intrinsic reference.

The cotangent Laplace-Beltrami operator, the lumped (Voronoi-barycentric) mass matrix, per-face
gradients, corner angles and normals. Conformal maps, curvature and the tests of the grid
operators all build on these; they live in one place.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def _corner_dot_cross(V: np.ndarray, F: np.ndarray):
    """Per corner ``k`` of every face: ``(k, a . b, |a x b|)`` of its two edge vectors ``a``,
    ``b`` (to the next and the previous corner), the cosine and sine of its angle times
    ``|a| |b|``; ``V`` may be (n, 2) or (n, 3)."""
    P = [V[F[:, k]] for k in range(3)]
    for k in range(3):
        a = P[(k + 1) % 3] - P[k]
        b = P[(k + 2) % 3] - P[k]
        dot = np.einsum("ij,ij->i", a, b)
        if V.shape[1] == 2:
            cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
        else:
            cross = np.linalg.norm(np.cross(a, b), axis=1)
        yield k, dot, cross


def corner_angles(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Interior angle at each corner, (m, 3), radians; column k is the angle at ``F[:, k]``.

    ``V`` may be (n, 2) or (n, 3).
    """
    out = np.empty((len(F), 3))
    for k, cos, sin in _corner_dot_cross(V, F):
        out[:, k] = np.arctan2(sin, cos)
    return out


def cotangent_weights(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """cot of the angle opposite each edge; column k belongs to edge (F[:, k+1], F[:, k+2])."""
    cot = np.empty((len(F), 3))
    for k, dot, cross in _corner_dot_cross(V, F):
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


def _side_twins(F: np.ndarray) -> np.ndarray:
    """Twin of each face side (m, 3): side k of face f is the edge ``(F[f, k+1], F[f, k+2])``;
    ``twin[f, k] = 3 g + l`` for the side of the other face on that edge, -1 on a boundary (or
    non-manifold) edge."""
    m = len(F)
    a = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    b = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    side = np.concatenate([3 * np.arange(m) + k for k in range(3)])
    n = int(F.max()) + 1 if m else 0
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key, side = key[order], side[order]
    same = key[1:] == key[:-1]
    twin = np.full(3 * m, -1, dtype=np.int64)
    # an edge shared by exactly two sides: pair them; three or more: leave unpaired
    pair = same.copy()
    pair[1:] &= ~same[:-1]
    pair[:-1] &= ~same[1:]
    i = np.flatnonzero(pair)
    twin[side[i]] = side[i + 1]
    twin[side[i + 1]] = side[i]
    return twin.reshape(m, 3)


def _corner_cot(ell: np.ndarray) -> np.ndarray:
    """Cotangent of each corner angle (m, 3) of triangles given by their side lengths
    (``ell[:, k]`` opposite corner k): ``cot_k = (l_{k+1}^2 + l_{k+2}^2 - l_k^2) / (4 A)``."""
    l2 = ell**2
    # Heron's formula in its numerically stable (Kahan) form, on sorted sides
    s = np.sort(ell, axis=1)[:, ::-1]
    x, y, z = s[:, 0], s[:, 1], s[:, 2]
    prod = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))
    area = 0.25 * np.sqrt(np.maximum(prod, 0.0))
    num = np.column_stack(
        [
            l2[:, 1] + l2[:, 2] - l2[:, 0],
            l2[:, 2] + l2[:, 0] - l2[:, 1],
            l2[:, 0] + l2[:, 1] - l2[:, 2],
        ]
    )
    return num / np.maximum(4.0 * area, 1e-300)[:, None]


def _lengths_and_cot(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Side lengths ``ell[f, k]`` (opposite corner k) and corner cotangents (m, 3) of 3D
    triangles, with one cross product per face."""
    P0, P1, P2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e = (P2 - P1, P0 - P2, P1 - P0)  # e[k] is the side opposite corner k
    l2 = np.column_stack([np.einsum("ij,ij->i", x, x) for x in e])
    dbl = np.linalg.norm(np.cross(e[2], -e[1]), axis=1)  # twice the area
    num = np.column_stack(
        [
            l2[:, 1] + l2[:, 2] - l2[:, 0],
            l2[:, 2] + l2[:, 0] - l2[:, 1],
            l2[:, 0] + l2[:, 1] - l2[:, 2],
        ]
    )
    return np.sqrt(l2), num / np.maximum(2.0 * dbl, 1e-300)[:, None]


def intrinsic_delaunay(
    V: np.ndarray, F: np.ndarray, max_rounds: int = 10_000
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Intrinsic Delaunay triangulation of a mesh by edge flips (Bobenko & Springborn 2007).

    The surface's intrinsic (piecewise-flat) metric stays fixed; only the triangulation of the
    same vertex set changes: while an edge has opposite angles summing to more than ``pi``
    (``cot a + cot b < 0``), replace it by the other diagonal of its two triangles laid out in
    the plane. In each round a set of such edges that share no triangle is flipped at once
    (numpy-vectorised), worst first. Boundary and non-manifold edges are never flipped.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices.
    F : (m, 3) ndarray of int
        Faces.
    max_rounds : int
        Safety limit on the number of parallel flip rounds (>= 1).

    Returns
    -------
    Fi : (m, 3) ndarray of int
        Faces of the intrinsic triangulation (same vertices; may contain repeated edges).
    ell : (m, 3) ndarray
        Intrinsic side lengths, ``ell[f, k]`` opposite corner ``Fi[f, k]``.
    info : dict
        ``n_flips``, ``n_rounds`` and ``delaunay`` (True when a round found no non-Delaunay
        edge left; False when ``max_rounds`` stopped the flips first).

    Raises
    ------
    ValueError
        On bad shapes, face indices out of range or ``max_rounds < 1``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"V must be (n, 3) and F (m, 3); got {V.shape} and {F.shape}")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"face indices must lie in [0, {len(V)}), got [{F.min()}, {F.max()}]")
    if max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1, got {max_rounds}")
    Fi = np.array(F, dtype=np.int64, copy=True)
    m = len(Fi)
    ell, cot = _lengths_and_cot(V, Fi)
    twin = _side_twins(Fi).ravel()
    cot = cot.ravel()
    sides = np.arange(3 * m)
    n_flips = 0
    rounds = 0
    delaunay = False
    # only sides whose twin has a larger id are tested, so every edge appears once
    for rounds in range(1, max_rounds + 1):  # noqa: B007 - reported below
        s = sides[twin[sides] > sides]
        t = twin[s]
        w = cot[s] + cot[t]
        bad = w < -1e-12 * (np.abs(cot[s]) + np.abs(cot[t]))
        s, t, w = s[bad], t[bad], w[bad]
        if len(s) == 0:
            rounds -= 1
            delaunay = True
            break
        # independent set: an edge is flipped when it is the worst at both of its faces
        fs, ft = s // 3, t // 3
        key = -w
        best = np.full(m, -np.inf)
        np.maximum.at(best, fs, key)
        np.maximum.at(best, ft, key)
        ok = (best[fs] == key) & (best[ft] == key)
        # ties: keep the edge with the smallest side id at each face
        s, t, fs, ft = s[ok], t[ok], fs[ok], ft[ok]
        first = np.full(m, np.iinfo(np.int64).max)
        np.minimum.at(first, fs, s)
        np.minimum.at(first, ft, s)
        ok = (first[fs] == s) & (first[ft] == s)
        s, t, fs, ft = s[ok], t[ok], fs[ok], ft[ok]
        a, b = s % 3, t % 3
        a1, a2, b1, b2 = (a + 1) % 3, (a + 2) % 3, (b + 1) % 3, (b + 2) % 3
        # f = (p, u, v) with the flipped edge (u, v) opposite p; g = (q, v, u) opposite q
        p, u, v = Fi[fs, a], Fi[fs, a1], Fi[fs, a2]
        q = Fi[ft, b]
        l_pu, l_pv = ell[fs, a2], ell[fs, a1]  # sides of f opposite v and u
        l_qu, l_qv = ell[ft, b1], ell[ft, b2]  # sides of g: (u, q) opposite v, (q, v) opposite u
        # angle at u in f plus angle at u in g, from the law of cosines
        l_uv = ell[fs, a]
        cos_f = (l_pu**2 + l_uv**2 - l_pv**2) / (2 * l_pu * l_uv)
        cos_g = (l_qu**2 + l_uv**2 - l_qv**2) / (2 * l_qu * l_uv)
        ang = np.arccos(np.clip(cos_f, -1, 1)) + np.arccos(np.clip(cos_g, -1, 1))
        d = np.sqrt(np.maximum(l_pu**2 + l_qu**2 - 2 * l_pu * l_qu * np.cos(ang), 0.0))
        # outer sides before the flip (ids), in the order they take in the new faces
        o_pu, o_uq = 3 * fs + a2, 3 * ft + b1  # (p,u) in f: opposite v; (u,q) in g: opposite v
        o_qv, o_vp = 3 * ft + b2, 3 * fs + a1  # (q,v) in g: opposite u; (v,p) in f: opposite u
        tw = {k: twin[o] for k, o in (("pu", o_pu), ("uq", o_uq), ("qv", o_qv), ("vp", o_vp))}
        # new faces f' = (p, u, q), g' = (q, v, p): side 0 opposite the first corner
        Fi[fs] = np.column_stack([p, u, q])
        Fi[ft] = np.column_stack([q, v, p])
        ell[fs] = np.column_stack([l_qu, d, l_pu])
        ell[ft] = np.column_stack([l_pv, d, l_qv])
        # old side id -> new side id for the outer sides of the flipped pairs
        newpos = np.arange(3 * m)
        n_pu, n_uq, n_qv, n_vp = 3 * fs + 2, 3 * fs + 0, 3 * ft + 2, 3 * ft + 0
        newpos[o_pu], newpos[o_uq], newpos[o_qv], newpos[o_vp] = n_pu, n_uq, n_qv, n_vp
        # unflipped sides whose twin moved, and the moved sides themselves
        nt = twin.copy()
        moved_new = np.concatenate([n_pu, n_uq, n_qv, n_vp])
        moved_tw = np.concatenate([tw["pu"], tw["uq"], tw["qv"], tw["vp"]])
        nt[moved_new] = np.where(moved_tw >= 0, newpos[np.maximum(moved_tw, 0)], -1)
        keep = moved_tw >= 0
        nt[newpos[moved_tw[keep]]] = moved_new[keep]
        nt[3 * fs + 1] = 3 * ft + 1
        nt[3 * ft + 1] = 3 * fs + 1
        twin = nt
        touched = np.concatenate([fs, ft])
        c = cot.reshape(m, 3)
        c[touched] = _corner_cot(ell[touched])
        cot = c.ravel()
        n_flips += len(s)
        # only edges of the faces just rebuilt can have become non-Delaunay
        mark = np.zeros(3 * m, dtype=bool)
        sides = (3 * touched[:, None] + np.arange(3)).ravel()
        mark[sides] = True
        mark[twin[sides][twin[sides] >= 0]] = True
        sides = np.flatnonzero(mark)
    return Fi, ell, {"n_flips": int(n_flips), "n_rounds": int(rounds), "delaunay": delaunay}


def intrinsic_delaunay_laplacian(
    V: np.ndarray, F: np.ndarray, return_info: bool = False
) -> sp.csr_matrix | tuple[sp.csr_matrix, dict]:
    """Cotangent stiffness matrix of the intrinsic Delaunay triangulation (n, n).

    Same conventions as :func:`cotangent_laplacian` (symmetric, positive semi-definite, rows
    sum to zero, ``L @ f`` the integrated negative Laplacian) but with every off-diagonal entry
    of an interior edge ``<= 0`` (non-negative edge weights), so discrete harmonic functions
    obey the maximum principle on any closed mesh (Bobenko & Springborn 2007; Sharp & Crane
    2020). A boundary edge is never flipped and keeps its one cotangent weight, negative when
    its opposite angle is obtuse. On a mesh that is
    already Delaunay it equals :func:`cotangent_laplacian`. It is the Laplacian of the same
    piecewise-flat surface, so it converges where the plain one does, and it is unique even
    when the Delaunay triangulation is not (co-circular edges get weight 0).
    """
    n = V.shape[0]
    Fi, ell, info = intrinsic_delaunay(V, F)
    cot = _corner_cot(ell)
    i = np.concatenate([Fi[:, 1], Fi[:, 2], Fi[:, 0]])
    j = np.concatenate([Fi[:, 2], Fi[:, 0], Fi[:, 1]])
    w = 0.5 * np.concatenate([cot[:, 0], cot[:, 1], cot[:, 2]])
    keep = i != j
    i, j, w = i[keep], j[keep], w[keep]
    diag = np.bincount(i, weights=w, minlength=n) + np.bincount(j, weights=w, minlength=n)
    L = sp.csr_matrix(
        (
            np.concatenate([-w, -w, diag]),
            (np.concatenate([i, j, np.arange(n)]), np.concatenate([j, i, np.arange(n)])),
        ),
        shape=(n, n),
    )
    if return_info:
        return L, info
    return L
