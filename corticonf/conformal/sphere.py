"""Spherical conformal map of a closed genus-0 mesh (the two stereographic charts are
:mod:`corticonf.conformal.sphere_projection`).

Lui, Wang & Chan (2005) section 3.1: a closed genus-0 surface needs two charts, the north and
south stereographic disks of a conformal map onto the unit sphere. The default map
(:func:`sphere_map`, ``algorithm="dipole"``) is built to survive native FreeSurfer meshes
(120-170k vertices, a third of the triangles obtuse, slivers):

1. *Intrinsic Delaunay Laplacian.* The plain cotangent Laplacian has negative weights on
   non-Delaunay edges, so its harmonic maps break the maximum principle and fold obtuse
   triangles. We flip edges of the intrinsic (piecewise-flat) metric until it is Delaunay
   (Bobenko & Springborn 2007; :func:`corticonf.mesh.ops.intrinsic_delaunay_laplacian`, which
   equals ``robust_laplacian.mesh_laplacian(V, F, mollify_factor=0)`` of Sharp & Crane 2020 on
   closed manifold meshes): same vertices, same surface, non-negative weights.
2. *Smooth-dipole Poisson solve* (the discrete form of Angenent, Haker, Tannenbaum & Kikinis
   1999, ``Delta z = (d_u - i d_v) delta_p``): one sparse Cholesky solve ``L z = b`` with one
   vertex pinned, whose solution maps the sphere conformally onto the plane with the pole ``p``
   at infinity. The source ``b`` is the derivative of a smooth bump in local conformal (LSCM)
   coordinates of a patch around ``p`` rather than a single triangle: a point source on one
   irregular triangle (and likewise Choi et al.'s pinned triangle) has an anisotropic discrete
   dipole, which shows as a *global* quasi-conformal error that refinement does not remove.
3. *Pole-cap re-solve.* Near the source ``z`` is not conformal: the geodesic cap holding
   ``cap_fraction`` of the area is re-solved as the harmonic extension of ``w = 1/z`` from its
   rim (a small system), in the chart where the pole is ``w = 0`` (the role of Choi et al.'s
   south-pole step).
4. *Moebius normalisation.* Conformal maps of the sphere are unique up to Moebius
   transformations; apply the ball automorphisms ``x -> T_c(x)`` until the mesh-area-weighted
   centroid of the image is the origin (the area is balanced over the sphere), then the rotation
   that best aligns the image with the centred mesh (so the ``north`` chart looks at +Z).
5. *Local flip repair* (:func:`~corticonf.conformal.sphere_repair.repair_flips`). The
   non-negative weights make the map an embedding of the intrinsic triangulation, not of the
   mesh's own triangles; any chord triangle still flipped or collapsed is re-solved in a small
   patch (2 rings, grown to at most 16) with positive weights (the mesh's cotangent weights
   where they are all positive, Floater's mean value weights on the vertices with a
   non-Delaunay edge), which unfolds it, then Gauss-Newton steps on the corner-angle error of
   the patch's faces, moving only the patch and never flipping or collapsing a face, bring it
   back towards conformal. Untouched faces keep their conformal positions; what the repair did
   (and what it could not, and how conformal it left the faces it touched) is the result's
   :attr:`SphereMap.repair`.
6. *Optional angle refinement* (``refine_steps``): iteratively reweighted Gauss-Newton on a
   smoothed L1 norm of the chord-triangle corner-angle error itself
   (:func:`~corticonf.conformal.sphere_repair.refine_angles`; each step one (2n, 2n) sparse
   factorisation, so it is off by default).

Choi, Lam & Lui (2015)'s two linear steps (a pinned most-regular triangle, then a south-pole
re-solve with ``fix_fraction`` of the vertices fixed) on the plain cotangent Laplacian are
``sphere_map(V, F, algorithm="choi", laplacian="cotan", repair=False)``, the baseline of the
benchmarks. Accuracy and timings on round and native meshes: ``reports/conformal_native.md``
and ``reports/conformal.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from corticonf.conformal.sphere_projection import inverse_stereographic
from corticonf.conformal.sphere_repair import FlipRepair, refine_angles, repair_flips
from corticonf.mesh.linalg import dirichlet_solve
from corticonf.mesh.ops import (
    corner_angles,
    cotangent_laplacian,
    face_areas,
    intrinsic_delaunay_laplacian,
)

__all__ = [
    "SphereMap",
    "ball_mobius",
    "balance_area",
    "sphere_map",
]


class SphereMap(np.ndarray):
    """The points (n, 3) of a sphere map: an ndarray, plus the record of its flip repair.

    ``repair`` is the :class:`~corticonf.conformal.sphere_repair.FlipRepair` of
    :func:`sphere_map` (``None`` when the repair was off); arrays derived from a
    ``SphereMap`` (slices, arithmetic) carry no record.
    :func:`corticonf.conformal.metrics.distortion` of a ``SphereMap`` reports the record as
    ``sphere_repair``.
    """

    repair: FlipRepair | None

    def __array_finalize__(self, obj) -> None:
        self.repair = None

    @classmethod
    def of(cls, S: np.ndarray, repair: FlipRepair | None) -> SphereMap:
        """``S`` (not copied) as a ``SphereMap`` with the record ``repair``."""
        out = np.asarray(S).view(cls)
        out.repair = repair
        return out


def ball_mobius(S: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Moebius automorphism of the unit ball sending ``c`` to 0, applied to sphere points.

    Parameters
    ----------
    S : (n, 3) ndarray
        Points on the unit sphere.
    c : (3,) ndarray
        A point inside the unit ball.

    Returns
    -------
    (n, 3) ndarray
        The images, on the unit sphere (renormalised against round-off).
    """
    d = S - c
    num = (1.0 - c @ c) * d - np.einsum("ij,ij->i", d, d)[:, None] * c
    den = 1.0 - 2.0 * (S @ c) + (c @ c) * np.einsum("ij,ij->i", S, S)
    out = num / den[:, None]
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def balance_area(
    S: np.ndarray, weights: np.ndarray, tol: float = 1e-9, max_iter: int = 100
) -> np.ndarray:
    """Moebius-normalise sphere points so the ``weights``-weighted centroid is the origin.

    Applies ball automorphisms ``T_c`` (sending ``c`` to 0) with ``c = m / k``, ``m`` the
    current centroid and ``k`` a secant estimate of how much the centroid moves per unit of
    ``c`` (``k = 1`` is the plain fixed-point iteration; the secant cuts the number of passes
    over the points about threefold)."""
    w = weights / weights.sum()
    k = 1.0
    m = w @ S
    for _ in range(max_iter):
        if np.linalg.norm(m) < tol:
            break
        c = m / k
        S = ball_mobius(S, c)
        m_new = w @ S
        k_est = float((m - m_new) @ c) / float(c @ c)
        k = min(max(k_est, 0.5), 3.0) if np.isfinite(k_est) else 1.0
        m = m_new
    return S


def _align_rotation(S: np.ndarray, V: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Rotation ``R`` minimising ``sum w |R s_i - v_i/|v_i||^2`` (weighted Procrustes)."""
    X = V - weights @ V / weights.sum()
    X = X / np.maximum(np.linalg.norm(X, axis=1, keepdims=True), 1e-300)
    H = (S * weights[:, None]).T @ X
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    return Vt.T @ D @ U.T


def _choi_lam_lui(V: np.ndarray, F: np.ndarray, L: sp.csr_matrix, fix_fraction: float):
    """Choi, Lam & Lui (2015) two linear steps (the baseline): a pinned triangle, then the
    south-pole re-solve. Returns unit-sphere points before the Moebius normalisation."""
    n = V.shape[0]
    # the pinned triangle: the most equilateral one, so the puncture distorts least
    big = int(np.argmin(np.abs(corner_angles(V, F) - np.pi / 3.0).sum(axis=1)))
    p = F[big]
    a = V[p[1]] - V[p[0]]
    b = V[p[2]] - V[p[0]]
    la = np.linalg.norm(a)
    z3 = (a @ b + 1j * np.linalg.norm(np.cross(a, b))) / la**2
    # the pinned triangle is the "outside" of the punctured surface: give it clockwise
    # orientation in the plane so the rest of the surface maps counter-clockwise
    z = dirichlet_solve(L, p, np.conj(np.array([0.0, 1.0, z3])))
    z = z - z.mean()

    # balance the two poles: equal mean edge of the pinned and the southernmost triangle
    zf = z[F]
    inner = np.argsort(np.abs(zf).sum(axis=1))[:2]
    inner = int(inner[0] if inner[0] != big else inner[1])
    north_side = np.mean(np.abs(z[p] - z[np.roll(p, 1)]))
    w = 1.0 / z[F[inner]]
    south_side = np.mean(np.abs(w - np.roll(w, 1)))
    z = z * np.sqrt(north_side * south_side) / north_side
    # chart of z: the pinned triangle sits at |z| -> infinity, i.e. at the south pole Z = -1
    S = inverse_stereographic(z)

    # south-pole step, in the chart w = 1/z centred on the pinned triangle
    k = max(3, int(round(fix_fraction * n)))
    fixed = np.argsort(-S[:, 2])[:k]
    w = dirichlet_solve(L, fixed, 1.0 / z[fixed])
    return inverse_stereographic(1.0 / w)


def _edge_graph(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Sparse matrix of half-edge lengths (each edge once per direction on a closed mesh; use
    it undirected, as Dijkstra with ``directed=False`` does)."""
    n = V.shape[0]
    i = F.ravel()
    j = F[:, [1, 2, 0]].ravel()
    w = np.linalg.norm(V[i] - V[j], axis=1)
    return sp.csr_matrix((w, (i, j)), shape=(n, n))


def _geodesic_quantiles(V: np.ndarray, F: np.ndarray, va: np.ndarray, centre: int, fractions):
    """Dijkstra distance from ``centre`` (inf beyond what is needed) and the radii of the
    geodesic balls holding the given fractions of the mesh area (``va``: vertex areas)."""
    from scipy.sparse.csgraph import dijkstra

    total = va.sum()
    G = _edge_graph(V, F)
    limit = np.sqrt(total / (4.0 * np.pi))
    top = max(fractions)
    while True:
        d = dijkstra(G, directed=False, indices=centre, limit=limit)
        ok = np.isfinite(d)
        if va[ok].sum() >= top * total or ok.all():
            break
        limit *= 2.0
    order = np.flatnonzero(ok)[np.argsort(d[ok])]
    cum = np.cumsum(va[order])
    radii = [d[order[min(np.searchsorted(cum, f * total), len(order) - 1)]] for f in fractions]
    return d, radii


def _local_conformal_coordinates(V: np.ndarray, Fp: np.ndarray, centre: int) -> np.ndarray:
    """Conformal coordinates ``xi`` (complex) of a small disk-type patch: LSCM (Levy et al.
    2002), or the tangent plane at ``centre`` when the patch is not a disk."""
    from corticonf.conformal.disk import lscm

    try:
        xi = lscm(V, Fp)
        return xi[:, 0] + 1j * xi[:, 1]
    except ValueError:
        nrm = np.cross(V[Fp[:, 1]] - V[Fp[:, 0]], V[Fp[:, 2]] - V[Fp[:, 0]]).sum(axis=0)
        nrm /= np.linalg.norm(nrm)
        h = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        eu = np.cross(nrm, h)
        eu /= np.linalg.norm(eu)
        ev = np.cross(nrm, eu)
        X = V - V[centre]
        return X @ eu + 1j * (X @ ev)


def _dipole_map(
    V: np.ndarray,
    F: np.ndarray,
    L: sp.csr_matrix,
    cap_fraction: float,
    source_fraction: float,
    fa: np.ndarray,
):
    """One Poisson solve with a smooth dipole source, then a local re-solve of the pole cap.

    The discrete analogue of Angenent et al. (1999) ``Delta z = (d_u - i d_v) delta_p``: the
    solution is a conformal map of the sphere onto the plane sending ``p`` to infinity. Instead
    of a point source on one triangle, whose effective dipole is anisotropic on irregular
    triangles (a global quasi-conformal error that does not shrink under refinement; the
    pinned triangle of Choi et al. has the same problem), the source is ``(d_u - i d_v) rho``
    for a smooth radial bump ``rho`` in local conformal coordinates ``xi = u + iv`` of a
    patch around ``p`` holding ``source_fraction`` of the area. Outside the bump ``z`` is
    discrete harmonic; on the geodesic cap holding ``cap_fraction`` of the area it is replaced
    by the harmonic extension of ``w = 1/z`` from the cap's rim (``w`` is holomorphic there,
    the pole sitting at ``w = 0``), where the far field of the source is accurate.
    """
    n = V.shape[0]
    # pole: a corner of the roundest face, 4 sqrt(3) A / sum l^2 closest to 1 (cheaper than
    # Choi et al.'s sum of corner-angle errors, same idea)
    P = V[F]
    l2 = sum(
        np.einsum("ij,ij->i", x, x)
        for x in (P[:, 1] - P[:, 0], P[:, 2] - P[:, 1], P[:, 0] - P[:, 2])
    )
    centre = int(F[int(np.argmax(fa / np.maximum(l2, 1e-300))), 0])
    va = np.bincount(F.ravel(), weights=np.repeat(fa / 3.0, 3), minlength=n)
    d, (r_src, r_cap) = _geodesic_quantiles(V, F, va, centre, (source_fraction, cap_fraction))
    # on coarse meshes: the source patch holds at least the 2-ring of the pole, the cap more
    ring1 = np.unique(F[np.any(F == centre, axis=1)])
    ring2 = np.unique(F[np.isin(F, ring1).any(axis=1)])
    r_src = max(r_src, d[ring2].max())
    r_cap = max(r_cap, 1.5 * r_src)
    pf = np.flatnonzero(d[F].max(axis=1) <= r_src)
    used, Fp = np.unique(F[pf], return_inverse=True)
    Fp = Fp.reshape(-1, 3)
    xi = _local_conformal_coordinates(V[used], Fp, int(np.flatnonzero(used == centre)[0]))
    r = np.abs(xi - xi[used == centre][0])
    # the patch rim, and the bump inside it
    e = np.sort(np.concatenate([Fp[:, [0, 1]], Fp[:, [1, 2]], Fp[:, [2, 0]]]), axis=1)
    _, inv, cnt = np.unique(e[:, 0] * len(used) + e[:, 1], return_inverse=True, return_counts=True)
    rim = np.unique(e[cnt[inv] == 1])
    R = 0.9 * (r[rim].min() if len(rim) else r.max())
    rho = np.where(r < R, (1.0 - (r / R) ** 2) ** 3, 0.0)
    # source b_j = int rho (d_u - i d_v) phi_j dA in the xi plane; per face the hat gradient
    # is g_k = i (xi_{k+2} - xi_{k+1}) / (2 A), so A conj(g_k) = -i conj(xi_{k+2} - xi_{k+1}) / 2
    rho_f = rho[Fp].mean(axis=1)
    src_loc = np.zeros(len(used), dtype=complex)
    for k in range(3):
        edge = xi[Fp[:, (k + 2) % 3]] - xi[Fp[:, (k + 1) % 3]]
        np.add.at(src_loc, Fp[:, k], -0.5j * rho_f * np.conj(edge))
    src = np.zeros(n, dtype=complex)
    src[used] = src_loc
    # one vertex far from the pole fixes the additive constant (the source sums to zero)
    far = int(np.argmax(np.linalg.norm(V - V[centre], axis=1)))
    # a sparse Cholesky factorisation: multigrid-preconditioned CG converges slowly on this
    # Neumann-like system (one pinned vertex; reports/conformal_native.md)
    z = dirichlet_solve(L, np.array([far]), np.array([0j]), iterative_above=n, source=src)
    zf = z[F]
    if np.median((np.conj(zf[:, 1] - zf[:, 0]) * (zf[:, 2] - zf[:, 0])).imag) < 0:
        z = np.conj(z)
    z = z / np.median(np.abs(z))
    # the pole cap, re-solved in w = 1/z with the values on its rim
    cap = np.flatnonzero(d <= r_cap)
    incap = np.zeros(n, dtype=bool)
    incap[cap] = True
    ring = np.unique(L[cap].indices)
    ring = ring[~incap[ring]]
    sub = np.concatenate([cap, ring])
    w = dirichlet_solve(L[sub][:, sub], np.arange(len(cap), len(sub)), 1.0 / z[ring])[: len(cap)]
    S = inverse_stereographic(z)
    r2 = np.abs(w) ** 2
    # z = 1/w: X + iY = 2 conj(w) / (1 + |w|^2), Z = (|w|^2 - 1) / (1 + |w|^2)
    S[cap] = np.column_stack([2.0 * w.real, -2.0 * w.imag, r2 - 1.0]) / (1.0 + r2)[:, None]
    return S


def sphere_map(
    V: np.ndarray,
    F: np.ndarray,
    *,
    algorithm: str = "dipole",
    laplacian: str = "delaunay",
    repair: bool = True,
    fix_fraction: float = 0.05,
    cap_fraction: float = 0.15,
    source_fraction: float = 0.03,
    balance: bool = True,
    align: bool = True,
    refine_steps: int = 0,
) -> np.ndarray:
    """Conformal map of a closed genus-0 triangle mesh onto the unit sphere.

    Lui, Wang & Chan (2005) section 3.1 ask for a conformal map of a closed genus-0 surface
    onto the sphere (two stereographic charts). The default (``algorithm="dipole"``) is
    described in the module docstring: the intrinsic Delaunay cotangent Laplacian, one Poisson
    solve with a smooth dipole source at a pole, a re-solve of a small cap around the pole, a
    Moebius normalisation and a local repair of any flipped triangle. ``algorithm="choi"``
    with ``laplacian="cotan"`` and ``repair=False`` is Choi, Lam & Lui (2015)'s two linear
    steps (pinned triangle, south-pole re-solve), the baseline of the benchmarks.

    Parameters
    ----------
    V : (n, 3) ndarray
        Vertices of a closed, connected, genus-0 mesh.
    F : (m, 3) ndarray of int
        Faces, counter-clockwise seen from outside.
    algorithm : {"dipole", "choi"}
        The linear map: the smooth-dipole Poisson solve (default) or Choi et al.'s steps.
    laplacian : {"delaunay", "cotan"}
        ``"delaunay"``: cotangent Laplacian of the intrinsic Delaunay triangulation
        (:func:`corticonf.mesh.ops.intrinsic_delaunay_laplacian`, non-negative weights, so the
        harmonic map obeys the maximum principle on obtuse native triangles); ``"cotan"``:
        the plain cotangent Laplacian of the mesh (negative weights on non-Delaunay edges).
    repair : bool
        Re-solve patches around flipped chord triangles (:func:`repair_flips`, with its
        default bounds).
    fix_fraction : float
        ``algorithm="choi"`` only: fraction of vertices (furthest from the pinned triangle) kept
        fixed in the south-pole step (Choi et al. use 0.1).
    cap_fraction : float
        ``algorithm="dipole"``: area fraction of the geodesic cap around the pole that is
        re-solved from its rim.
    source_fraction : float
        ``algorithm="dipole"``: area fraction of the patch carrying the smooth dipole source
        (less than ``cap_fraction``).
    balance : bool
        Moebius-normalise so the mesh area is centred on the sphere.
    align : bool
        Rotate the result to best match the mesh's own orientation.
    refine_steps : int
        Gauss-Newton steps of :func:`refine_angles` after the linear map (0: none, the
        default: each step costs one (2n, 2n) sparse factorisation).

    Returns
    -------
    S : (n, 3) SphereMap
        Points on the unit sphere; the map keeps orientation (outward normals map outward).
        ``S.repair``: what the flip repair did (vertices moved, with which weights, the angle
        distortion of the faces it touched, faces it could not repair), ``None`` with
        ``repair=False``.

    Raises
    ------
    ValueError
        On bad shapes, fewer than 4 vertices or parameters out of range.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"V must be (n, 3) and F (m, 3); got {V.shape} and {F.shape}")
    n = V.shape[0]
    if n < 4:
        raise ValueError(f"a closed mesh needs at least 4 vertices, got {n}")
    if not 0.0 < fix_fraction < 1.0:
        raise ValueError(f"fix_fraction must be in (0, 1), got {fix_fraction}")
    if not 0.0 < source_fraction < cap_fraction < 0.5:
        raise ValueError(
            f"need 0 < source_fraction < cap_fraction < 0.5; got {source_fraction}, {cap_fraction}"
        )
    if algorithm not in ("dipole", "choi"):
        raise ValueError(f"algorithm must be 'dipole' or 'choi', got {algorithm!r}")
    if laplacian == "delaunay":
        L = intrinsic_delaunay_laplacian(V, F)
    elif laplacian == "cotan":
        L = cotangent_laplacian(V, F)
    else:
        raise ValueError(f"laplacian must be 'delaunay' or 'cotan', got {laplacian!r}")
    fa = face_areas(V, F)
    if algorithm == "choi":
        S = _choi_lam_lui(V, F, L, fix_fraction)
    else:
        S = _dipole_map(V, F, L, cap_fraction, source_fraction, fa)
    area = np.bincount(F.ravel(), weights=np.repeat(fa / 3.0, 3), minlength=n)
    if balance:
        S = balance_area(S, area)
    if align:
        S = S @ _align_rotation(S, V, area).T
    record = None
    if repair:
        S, record = repair_flips(V, F, S)
    if refine_steps > 0:
        S = refine_angles(V, F, S, steps=refine_steps)
    return SphereMap.of(S, record)
