"""Locating chart points on the developed mesh of a cylinder atlas by a straight-line walk.

A cylinder chart's cell takes the mesh triangle that holds its centre. Rasterising the
chart's own faces and the ring of faces across its cut sides
(:func:`~corticonf.grid.cylinder_raster.rasterise`) leaves some owned cells next to the
edges with none: the mesh cut zig-zags about the critical level, and the part of the band
between the level and the cut can lie in faces that touch the chart only at a vertex, or
further away where two critical levels lie closer than the faces are tall (the chart's band
then spans a thin band whose faces went to other cylinders,
:func:`~corticonf.grid.cylinder_gluing.cut_bands`). :func:`walk_to` finds the triangle of
such a point by walking from a point whose triangle is known along the straight segment to
it, face to face across the mesh's sides: the flat coordinates ``z = int phi`` of two faces
sharing a side differ by a translation (``dz`` is the same 1-form on both), so the walk
continues the development across every side, cut sides included. A vertical segment from
inside the band crosses a critical leaf as :func:`~corticonf.grid.cylinder_gluing.cross_cut`
does (the vertical crossing).
"""

from __future__ import annotations

import numpy as np

from corticonf.conformal.genus.develop import corner_of

__all__ = ["FaceSteps", "face_steps", "walk_to"]


class FaceSteps:
    """Per face and side, the face across it and the translation into this face's frame.

    Attributes
    ----------
    across : (m, 3) int ndarray
        ``across[f, k]``: the face sharing side ``(F[f, k], F[f, (k + 1) % 3])`` with ``f``.
    shift : (m, 3) complex ndarray
        ``face_z[across[f, k]] + shift[f, k]`` is that face in ``f``'s frame.
    """

    def __init__(self, across: np.ndarray, shift: np.ndarray) -> None:
        self.across = across
        self.shift = shift


def face_steps(F: np.ndarray, hom, face_z: np.ndarray) -> FaceSteps:
    """The :class:`FaceSteps` of a closed developed mesh.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Faces.
    hom : object
        ``edges`` (ne, 2) and ``edge_faces`` (ne, 2)
        (:func:`corticonf.grid.cylinders.edge_topology`).
    face_z : (m, 3) complex ndarray
        Per-corner flat coordinates of every face in its own frame.

    Returns
    -------
    FaceSteps
    """
    F = np.asarray(F, dtype=np.int64)
    Z = np.asarray(face_z, dtype=complex)
    if Z.shape != F.shape:
        raise ValueError(f"face_z must be {F.shape} like F, got {Z.shape}")
    m = len(F)
    across = -np.ones((m, 3), dtype=np.int64)
    shift = np.zeros((m, 3), dtype=complex)
    edges = np.asarray(hom.edges, dtype=np.int64)
    ef = np.asarray(hom.edge_faces, dtype=np.int64)
    for k in range(3):
        a, b = F[:, k], F[:, (k + 1) % 3]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * (int(F.max()) + 1) + hi
        ekey = edges[:, 0] * (int(F.max()) + 1) + edges[:, 1]
        order = np.argsort(ekey)
        e = order[np.searchsorted(ekey[order], key)]
        f = np.arange(m)
        other = np.where(ef[e, 0] == f, ef[e, 1], ef[e, 0])
        across[:, k] = other
        shift[:, k] = Z[f, k] - Z[other, corner_of(F, other, a)]
    return FaceSteps(across, shift)


def _cross(o: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.imag(np.conj(q - o) * (r - o))


def walk_to(
    steps: FaceSteps,
    face_z: np.ndarray,
    face: np.ndarray,
    shift: np.ndarray,
    start: np.ndarray,
    target: np.ndarray,
    max_steps: int = 256,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The triangles holding ``target`` points, walking from ``start`` points along the segment.

    Each walk starts in ``face`` (given in the frame ``face_z[face] + shift``, the frame of
    ``start`` and ``target``), and leaves every triangle through the side the segment
    ``start -> target`` crosses on its way out (straight-line walk; a segment through a
    vertex leaves by one of its two sides), adding that side's translation, until the
    triangle holds ``target``.

    Parameters
    ----------
    steps : FaceSteps
        :func:`face_steps` of the mesh.
    face_z : (m, 3) complex ndarray
        Per-corner flat coordinates of every face in its own frame.
    face : (k,) int array_like
        Triangle holding each start point.
    shift : (k,) complex array_like
        Translation of that triangle into the points' frame.
    start, target : (k,) complex array_like
        Segment ends, in the points' frame.
    max_steps : int
        Most triangles crossed per walk.

    Returns
    -------
    face : (k,) int ndarray
        The triangle holding each target (the last one reached where a walk did not end).
    shift : (k,) complex ndarray
        Its translation into the points' frame.
    bary : (k, 3) ndarray
        The target's barycentric coordinates in it.
    found : (k,) bool ndarray
        Whether the walk ended in a triangle holding the target within ``max_steps``.
    """
    Zall = np.asarray(face_z, dtype=complex)
    f = np.asarray(face, dtype=np.int64).copy()
    S = np.asarray(shift, dtype=complex).copy()
    p0 = np.asarray(start, dtype=complex).ravel()
    p = np.asarray(target, dtype=complex).ravel()
    if not (f.shape == S.shape == p0.shape == p.shape):
        raise ValueError("face, shift, start and target must have one entry per point")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    k = f.size
    bary = np.zeros((k, 3))
    found = np.zeros(k, dtype=bool)
    came = -np.ones(k, dtype=np.int64)  # the face a walk came from (not crossed back)
    active = np.arange(k)
    tol = -1e-12
    for _ in range(int(max_steps)):
        if active.size == 0:
            break
        A = Zall[f[active]] + S[active, None]
        q, q0 = p[active], p0[active]
        area = _cross(A[:, 0], A[:, 1], A[:, 2])
        lam = np.column_stack(
            [
                _cross(q, A[:, 1], A[:, 2]) / area,
                _cross(A[:, 0], q, A[:, 2]) / area,
                _cross(A[:, 0], A[:, 1], q) / area,
            ]
        )
        inside = np.all(lam >= tol, axis=1)
        bary[active[inside]] = lam[inside]
        found[active[inside]] = True
        go = ~inside
        act, A, q, q0, lam = active[go], A[go], q[go], q0[go], lam[go]
        if act.size == 0:
            active = act
            break
        # side k joins corners k and k + 1; the target lies beyond it when the barycentric
        # of the opposite corner is negative, and the segment leaves through it when its two
        # corners lie on either side of the segment's line
        side = np.array([_cross(q0, q, A[:, c]) >= 0 for c in range(3)]).T
        score = np.full((act.size, 3), np.inf)
        for s in range(3):
            beyond = lam[:, (s + 2) % 3] < 0
            splits = side[:, s] != side[:, (s + 1) % 3]
            back = steps.across[f[act], s] == came[act]
            ok = beyond & splits & ~back
            score[:, s] = np.where(ok, lam[:, (s + 2) % 3], np.inf)
        best = np.argmin(score, axis=1)
        stuck = ~np.isfinite(score[np.arange(act.size), best])
        # no side the segment leaves by (round-off at a vertex): the most violated side
        best = np.where(stuck, np.argmin(np.roll(lam, -2, axis=1), axis=1), best)
        came[act] = f[act]
        S[act] = S[act] + steps.shift[f[act], best]
        f[act] = steps.across[f[act], best]
        active = act
    return f, S, bary, found
