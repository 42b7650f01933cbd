"""The development of a disk round a zero of the form, for its cone chart.

``zeta`` is the integral of ``phi`` from the zero, single-valued on a disk around it (the form
is exact there): a walk over the faces, nearest first, adds each face's developed edge vectors
(frame-independent: the cylinders' frames differ by translations). The branch of ``w =
zeta^(1/(k+1))`` is continued over the walk, the argument ``theta`` of ``zeta`` accumulating the
angles the faces subtend at the zero (``2 pi (k + 1)`` once round it), so every vertex of the disk
gets one ``w``; each face is checked to close up in ``w`` (else the walk has come round onto
itself, the disk's radius is too large), its ``w`` triangle positively oriented. The charts built
on it: :mod:`corticonf.grid.cone_charts`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = [
    "barycentric",
    "cone_orders",
    "develop_disk",
    "develop_star",
    "face_neighbourhoods",
    "nearest_root",
    "raster_nowrap",
    "sheet_locate",
    "vertex_faces",
]


def cone_orders(F: np.ndarray, Z: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The cone vertices of the developed triangles and their orders ``k`` (flat angle sum
    ``2 pi (k + 1)``, ``k >= 1``)."""
    from corticonf.grid.kinds.cones import flat_angle_sums

    theta = flat_angle_sums(F, Z, n)
    cones = np.flatnonzero(theta > 3.0 * np.pi)
    return cones, np.rint(theta[cones] / (2 * np.pi)).astype(np.int64) - 1


def vertex_faces(F: np.ndarray, n: int) -> sp.csr_matrix:
    """The (n, m) vertex-face incidence matrix of faces ``F`` over ``n`` vertices."""
    m = len(F)
    return sp.csr_matrix(
        (np.ones(3 * m), (F.ravel(), np.repeat(np.arange(m), 3))), shape=(n, m)
    ).tocsr()


def develop_star(F, Z, vf, vertex: int, order: int, radius: float):
    """``zeta`` and ``w`` (K1) over the faces within flat distance ``radius`` of a zero.

    Parameters
    ----------
    F : (m, 3) int ndarray
    Z : (m, 3) complex ndarray
        Developed corners of every face in its own cylinder's frame.
    vf : scipy.sparse.csr_matrix
        (n, m) vertex-face incidence.
    vertex, order : int
        The zero and its order ``k``.
    radius : float
        Faces with a vertex closer than this (in ``|zeta|``) are developed.

    Returns
    -------
    dict or None
        ``verts``, ``zeta``, ``w``, ``faces``, ``face_w``; None when the development is not a
        disk (a vertex reached with two ``zeta`` or two ``w``, or a ``w`` triangle flipped).
    """
    if int(order) < 1 or not radius > 0:
        raise ValueError(f"a zero has order >= 1 and the radius is > 0; got {order}, {radius}")
    return develop_disk(F, Z, vf, vertex, int(order) + 1, radius)[0]


def develop_disk(F, Z, vf, vertex: int, k1: int, radius: float):
    """The walk of :func:`develop_star`, nearest faces first: ``(star or None, r)`` with ``r``
    the ``|zeta|`` at which the development stopped being a disk (``inf`` when it did not)."""
    import cmath
    import heapq

    ptr, ind = vf.indptr, vf.indices
    zeta = {int(vertex): 0j}
    theta: dict[int, float] = {}
    faces_done: set[int] = set()
    order_faces = []
    heap = [(0.0, int(f)) for f in ind[ptr[vertex] : ptr[vertex + 1]]]
    scale = float(np.abs(Z[ind[ptr[vertex] : ptr[vertex + 1]]]).max())
    tol = 1e-8 * max(scale, 1.0)
    Fl = F.tolist()
    Zl = Z.tolist()
    star_size = ptr[vertex + 1] - ptr[vertex]
    deferred: dict[int, int] = {}
    while heap:
        prio, f = heapq.heappop(heap)
        if f in faces_done:
            continue
        tri = Fl[f]
        known = [i for i in range(3) if tri[i] in zeta]
        if theta and not any(tri[i] in theta for i in known) and deferred.get(f, 0) < star_size:
            # a face of the zero's star that meets the faces done at the zero alone: its
            # corners' arguments would start on the principal branch, not continue round the
            # cone; take it after a neighbour (the star is a cycle round the zero)
            deferred[f] = deferred.get(f, 0) + 1
            heapq.heappush(heap, (prio + 1e-12 * max(scale, 1.0), f))
            continue
        faces_done.add(f)
        order_faces.append(f)
        # a known vertex other than the zero carries the argument (the zero has none)
        a = next((i for i in known if tri[i] in theta), known[0])
        za = zeta[tri[a]]
        zf = Zl[f]
        for i in range(3):
            v = tri[i]
            zv = za + (zf[i] - zf[a])
            if v in zeta:
                if abs(zeta[v] - zv) > tol:
                    return None, prio
                continue
            zeta[v] = zv
        for i in range(3):
            v = tri[i]
            if v == vertex or v in theta:
                continue
            ref = next((u for u in tri if u in theta), None)
            if ref is None:
                theta[v] = cmath.phase(zeta[v])
            else:
                theta[v] = theta[ref] + cmath.phase(zeta[v] / zeta[ref])
        # the face closes up in w: its corners' arguments differ as their zeta do (mod
        # 2 pi (k + 1)); else the walk came round the zero onto itself (not a disk)
        nz = [v for v in tri if v != vertex]
        for a_, b_ in zip(nz, nz[1:], strict=False):
            d = theta[b_] - theta[a_] - cmath.phase(zeta[b_] / zeta[a_])
            if abs((d + np.pi * k1) % (2 * np.pi * k1) - np.pi * k1) > 1e-6:
                return None, prio
        near = min(abs(zeta[v]) for v in tri)
        if near < radius:
            for v in tri:
                for g in ind[ptr[v] : ptr[v + 1]].tolist():
                    if g not in faces_done:
                        heapq.heappush(heap, (near, g))
    verts = np.array(sorted(zeta), dtype=np.int64)
    zv = np.array([zeta[int(v)] for v in verts])
    th = np.array([theta.get(int(v), 0.0) for v in verts])
    w = np.abs(zv) ** (1.0 / k1) * np.exp(1j * th / k1)
    faces = np.array(order_faces, dtype=np.int64)
    pos = np.searchsorted(verts, F[faces])
    fw = w[pos]
    # the walk closed up: each face's w corners agree with (K1) up to a branch (the angle
    # differences at the zero are those of its zeta corners) and are positively oriented
    thf = th[pos]
    zf = zv[pos]
    for i in range(3):
        j = (i + 1) % 3
        both = (np.abs(zf[:, i]) > 0) & (np.abs(zf[:, j]) > 0)
        d = thf[both, j] - thf[both, i] - np.angle(zf[both, j] / zf[both, i])
        d = (d + np.pi * k1) % (2 * np.pi * k1) - np.pi * k1  # theta lives mod 2 pi (k + 1)
        if np.any(np.abs(d) > 1e-6):
            return None, float("nan")
    area = np.imag(np.conj(fw[:, 1] - fw[:, 0]) * (fw[:, 2] - fw[:, 0]))
    if np.any(area <= 0):
        return None, float("nan")
    # once round the zero: the angles at it sum to 2 pi (k + 1)
    at0 = np.any(F[faces] == vertex, axis=1)
    zs = zf[at0]
    corner = np.argmax(F[faces[at0]] == vertex, axis=1)
    b, c = (
        zs[np.arange(zs.shape[0]), (corner + 1) % 3],
        zs[np.arange(zs.shape[0]), (corner + 2) % 3],
    )
    if abs(np.sum(np.angle(c / b)) - 2 * np.pi * k1) > 1e-6:
        return None, float("nan")
    return {"verts": verts, "zeta": zv, "w": w, "faces": faces, "face_w": fw}, np.inf


def raster_nowrap(Zw, u0, h, nx, ny):
    """:func:`~corticonf.grid.cylinder_raster.rasterise` on a non-periodic square grid (hits
    past the array dropped)."""
    from corticonf.grid.cylinder_raster import rasterise

    big = 1 << 40
    k, iy, ix, bc = rasterise(Zw, u0, u0, h, h, big, ny)
    keep = ix < nx
    return k[keep], iy[keep], ix[keep], bc[keep]


def nearest_root(zeta: np.ndarray, k1: int, near: np.ndarray) -> np.ndarray:
    """The ``k1``-th root ``w`` of ``zeta`` (``w^k1 = zeta``, eq. K1) on the branch nearest
    ``near`` (an estimate of ``w``, e.g. affine on a face in ``w``)."""
    zeta = np.asarray(zeta, dtype=complex)
    near = np.asarray(near, dtype=complex)
    base = np.abs(zeta) ** (1.0 / k1) * np.exp(1j * np.angle(zeta) / k1)
    turns = np.exp(2j * np.pi * np.arange(k1) / k1)
    cand = base[..., None] * turns
    j = np.argmin(np.abs(cand - near[..., None]), axis=-1)
    return np.take_along_axis(cand, j[..., None], axis=-1)[..., 0]


def face_neighbourhoods(local_faces: np.ndarray) -> np.ndarray:
    """For each face of a developed disk (its corners as local vertex indices, (f, 3)), the
    faces sharing a vertex with it, itself included, padded with -1: (f, m)."""
    local_faces = np.asarray(local_faces, dtype=np.int64)
    f = local_faces.shape[0]
    nv = int(local_faces.max()) + 1 if f else 0
    vf = sp.csr_matrix(
        (np.ones(3 * f), (local_faces.ravel(), np.repeat(np.arange(f), 3))), shape=(nv, f)
    )
    adj = (vf.T @ vf).tocsr()
    width = int(np.diff(adj.indptr).max()) if f else 0
    out = -np.ones((f, width), dtype=np.int64)
    for i in range(f):
        row = adj.indices[adj.indptr[i] : adj.indptr[i + 1]]
        out[i, : row.size] = row
    return out


def barycentric(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (..., 3) of complex points ``p`` (...) in triangles ``tri``
    (..., 3) complex (leading shapes broadcast)."""
    a, b, c = tri[..., 0], tri[..., 1], tri[..., 2]
    den = np.imag(np.conj(b - a) * (c - a))
    den = np.where(den == 0, np.finfo(float).tiny, den)
    d = p - a
    l1 = np.imag(np.conj(d) * (c - a)) / den
    l2 = np.imag(np.conj(b - a) * d) / den
    return np.stack([1.0 - l1 - l2, l1, l2], axis=-1)


def sheet_locate(
    face_w: np.ndarray, k1: int, w: np.ndarray, hint: np.ndarray, nbrs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The developed face holding the point ``zeta = w^k1`` (eq. K1) on the sheet of ``w``, and
    its barycentric coordinates in that face's ``zeta`` triangle.

    The cone chart and the cylinders are tied by the holomorphic map (K1) itself, not by each
    face's affine maps in ``z`` and in ``w`` (which differ by the face's non-conformal part):
    then the metric ``lam |dzeta|^2`` of the cylinders pulls back to exactly ``lam |(k + 1)
    w^k|^2 |dw|^2`` and a field has one value at a point of both charts. ``zeta`` lies in
    ``k + 1`` faces' ``zeta`` triangles, one per sheet; the candidates are the faces sharing a
    vertex with ``hint`` (the face whose ``w`` triangle holds ``w``), and of those holding
    ``zeta`` the one whose ``w`` triangle is nearest ``w`` wins (none holding it, next to the
    disk's rim: the nearest).

    Parameters
    ----------
    face_w : (f, 3) complex ndarray
        The disk's faces' corners in ``w``.
    k1 : int
        ``k + 1``.
    w : (p,) complex ndarray
        Points.
    hint : (p,) int ndarray
        Local face index whose ``w`` triangle holds (or is nearest) each point.
    nbrs : (f, m) int ndarray
        :func:`face_neighbourhoods` of the disk.

    Returns
    -------
    face : (p,) int ndarray
        Local face index.
    bary : (p, 3) ndarray
        Barycentric coordinates of ``w^k1`` in that face's ``zeta`` triangle.
    """
    w = np.asarray(w, dtype=complex).ravel()
    hint = np.asarray(hint, dtype=np.int64).ravel()
    if w.size != hint.size:
        raise ValueError(f"one hint per point: {w.size} points, {hint.size} hints")
    cand = nbrs[hint]  # (p, m)
    valid = cand >= 0
    cz = np.where(valid, cand, 0)
    tri_w = face_w[cz]  # (p, m, 3)
    bz = barycentric((w**k1)[:, None], tri_w**k1)
    bw = barycentric(w[:, None], tri_w)
    inz = bz.min(axis=-1)
    holds = valid & (inz >= -1e-9)
    score = np.where(holds, bw.min(axis=-1), -np.inf)
    none = ~holds.any(axis=1)
    score[none] = np.where(valid[none], inz[none], -np.inf)
    j = np.argmax(score, axis=1)
    p = np.arange(w.size)
    return cand[p, j], bz[p, j]
