"""Mean and Gaussian curvature of triangle meshes: the curvature intensity the models segment.

The pipeline's curvature intensity ``u0`` (Lui, Wang & Chan 2005, section 4: the image the
Chan-Vese model, eq. 15-18, segments into sulci and gyri, and that ROF, eq. 21-24, and CDD,
eq. 29-31, clean up) is the per-vertex mean curvature of the white surface, in 1/mm, with
FreeSurfer's sign: positive in sulci, negative on gyral crowns.

Discrete method
---------------
Mean curvature uses the cotangent mean-curvature normal of Meyer, Desbrun, Schroeder & Barr
(2003), ``Delta X = -2 H_convex n`` with the cotangent Laplace-Beltrami operator
(:func:`corticonf.meshops.cotangent_laplacian`) divided by the *mixed Voronoi* vertex area
(:func:`mixed_voronoi_area`). Reasons for this choice:

- it is intrinsic to the mesh, linear, vectorised and needs no neighbourhood fitting;
- with the mixed Voronoi area it is exact to about 1e-5 on an icosphere (the lumped barycentric
  mass matrix, :func:`corticonf.meshops.mass_matrix`, is off by up to 15 % at the valence-5
  vertices of the same icosphere, because the cotangent weights integrate over Voronoi cells,
  not barycentric ones);
- on the bundled fsaverage5 white surfaces it correlates with FreeSurfer's own ``curv``
  (quadric fit plus neighbour averaging) at Pearson r = 0.950 (lh) and 0.945 (rh) after two
  averaging steps (see ``reports/curvature_vs_freesurfer.md``).

The mean-curvature normal is projected on the area-weighted vertex normal, which fixes the sign
from the face orientation (outward normals, as the cleaning stage guarantees). Optional smoothing
is FreeSurfer's ``curvature_avgs``: each step replaces a vertex value by the mean of itself and
its one-ring neighbours (:func:`corticonf.meshops.smooth_vertex_values`).
"""

from __future__ import annotations

import numpy as np

from corticonf import meshops

__all__ = ["gaussian_curvature", "mean_curvature", "mixed_voronoi_area"]


def _check_mesh(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"V must have shape (n, 3), got {V.shape}")
    if V.shape[0] == 0:
        raise ValueError("V is empty: the mesh has no vertices")
    if F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"F must have shape (m, 3), got {F.shape}")
    if F.shape[0] == 0:
        raise ValueError("F is empty: the mesh has no faces")
    if not np.issubdtype(F.dtype, np.integer):
        raise ValueError(f"F must hold integer vertex indices, got dtype {F.dtype}")
    if not np.isfinite(V).all():
        raise ValueError(f"V has {int((~np.isfinite(V)).any(axis=1).sum())} non-finite vertices")
    if F.min() < 0 or F.max() >= V.shape[0]:
        raise ValueError(
            f"face indices out of range: [{int(F.min())}, {int(F.max())}] for {V.shape[0]} vertices"
        )
    return V, F.astype(np.int64, copy=False)


def _vertex_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    area = mixed_voronoi_area(V, F)
    empty = ~(area > 0)
    if empty.any():
        # an unreferenced vertex or one only in zero-area faces has no curvature to speak of
        raise ValueError(
            f"{int(empty.sum())} vertices have zero area (unreferenced, or only in degenerate "
            f"faces; first at index {int(np.flatnonzero(empty)[0])}): clean the surface first"
        )
    return area


def _boundary_vertices(F: np.ndarray, n: int) -> np.ndarray:
    half = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    lo, hi = half.min(axis=1), half.max(axis=1)
    # one int64 key per undirected edge: a 1-D unique is ~10x faster than unique(axis=0)
    keys, counts = np.unique(lo * np.int64(n) + hi, return_counts=True)
    edges = keys[counts == 1]
    boundary = np.zeros(n, dtype=bool)
    boundary[edges // n] = True
    boundary[edges % n] = True
    return boundary


def _fill_boundary(values: np.ndarray, F: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Replace boundary-vertex values by the mean over their interior neighbours.

    At a boundary vertex the cotangent Laplacian of the coordinates measures how the boundary
    curve bends, not the surface, so its value would be an outlier that smoothing then spreads.
    """
    if not boundary.any():
        return values
    A = meshops.vertex_adjacency(F, values.shape[0])[boundary][:, ~boundary]
    count = np.asarray(A.sum(axis=1)).ravel()
    mean = A @ values[~boundary] / np.maximum(count, 1)
    out = values.copy()
    # a boundary vertex with no interior neighbour (a one-face-wide strip) gets 0
    out[boundary] = np.where(count > 0, mean, 0.0)
    return out


def mixed_voronoi_area(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Mixed Voronoi area of each vertex (Meyer et al. 2003, fig. 4), mm^2.

    For a non-obtuse triangle each corner gets its Voronoi share
    ``(|e_j|^2 cot a_j + |e_k|^2 cot a_k) / 8``; in an obtuse triangle the obtuse corner gets half
    the area and the other two a quarter each. The areas sum to the surface area and make the
    cotangent Laplacian exact for spheres on regular-ish meshes.

    Parameters
    ----------
    V : (n, 3) array_like of float
        Vertex coordinates.
    F : (m, 3) array_like of int
        Triangles.

    Returns
    -------
    (n,) ndarray of float64
        Area per vertex (0 for unreferenced vertices).

    Raises
    ------
    ValueError
        On malformed ``V`` / ``F``.
    """
    V, F = _check_mesh(V, F)
    angles = meshops.corner_angles(V, F)
    cot = meshops.cotangent_weights(V, F)
    area = meshops.face_areas(V, F)
    # squared length of the edge opposite corner k
    l2 = np.stack(
        [np.sum((V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]]) ** 2, axis=1) for k in range(3)],
        axis=1,
    )
    share = np.stack(
        [
            (l2[:, (k + 1) % 3] * cot[:, (k + 1) % 3] + l2[:, (k + 2) % 3] * cot[:, (k + 2) % 3])
            / 8.0
            for k in range(3)
        ],
        axis=1,
    )
    obtuse = angles > np.pi / 2
    any_obtuse = obtuse.any(axis=1)
    share[any_obtuse] = np.where(
        obtuse[any_obtuse], area[any_obtuse, None] / 2.0, area[any_obtuse, None] / 4.0
    )
    return np.bincount(F.ravel(), weights=share.ravel(), minlength=V.shape[0])


def mean_curvature(V: np.ndarray, F: np.ndarray, smoothing_steps: int = 2) -> np.ndarray:
    """Per-vertex mean curvature in 1/mm with FreeSurfer's sign (positive in sulci).

    ``H = <Delta X, n> / 2`` with ``Delta X = -M^{-1} L X`` the cotangent Laplace-Beltrami of
    the coordinates (``L`` the cotangent stiffness matrix, ``M`` the mixed Voronoi areas) and
    ``n`` the outward area-weighted vertex normal; then ``smoothing_steps`` rounds of one-ring
    averaging. This is the curvature intensity ``u0`` that the paper's Chan-Vese model
    (Lui, Wang & Chan 2005, eq. 15-18) segments into sulci (``u0 > 0``) and gyri.

    Sign convention: ``H = -(k1 + k2) / 2`` with principal curvatures positive where the surface
    bends away from the outward normal (convex). Hence a sphere of radius ``r`` with outward
    normals gives ``H = -1/r`` (gyral crowns, convex, are negative), and the bowl
    ``z = a x^2 + b y^2`` with normals pointing to ``+z`` gives ``H = a + b`` at the origin
    (concave seen from the normal side, like a sulcus). This matches FreeSurfer's ``?h.curv``,
    checked on the bundled fsaverage5 (positive correlation, r = 0.95).

    Parameters
    ----------
    V : (n, 3) array_like of float
        Vertex coordinates in mm.
    F : (m, 3) array_like of int
        Triangles, counter-clockwise seen from outside (outward normals).
    smoothing_steps : int, optional
        Rounds of FreeSurfer-style neighbour averaging (``curvature_avgs``); 0 gives the raw
        discrete curvature. On fsaverage5, one or two steps agree best with FreeSurfer's
        ``curv`` (r = 0.95; 0 steps gives 0.90, 4 steps 0.91).

    Returns
    -------
    (n,) ndarray of float64
        Mean curvature per vertex, 1/mm. On an open mesh, boundary vertices (where the discrete
        formula measures the boundary curve instead) take the mean of their interior neighbours.

    Raises
    ------
    ValueError
        On malformed ``V`` / ``F``, a negative or non-integer ``smoothing_steps``, or vertices
        with zero area (unreferenced, or only in degenerate faces).
    """
    if isinstance(smoothing_steps, bool) or not isinstance(smoothing_steps, int | np.integer):
        raise ValueError(f"smoothing_steps must be an integer, got {smoothing_steps!r}")
    if smoothing_steps < 0:
        raise ValueError(f"smoothing_steps must be >= 0, got {smoothing_steps}")
    V, F = _check_mesh(V, F)
    area = _vertex_areas(V, F)
    L = meshops.cotangent_laplacian(V, F)
    laplace_X = -(L @ V) / area[:, None]
    H = 0.5 * np.einsum("ij,ij->i", laplace_X, meshops.vertex_normals(V, F))
    H = _fill_boundary(H, F, _boundary_vertices(F, V.shape[0]))
    return meshops.smooth_vertex_values(H, F, int(smoothing_steps))


def gaussian_curvature(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Per-vertex Gaussian curvature in 1/mm^2: angle defect over mixed Voronoi area.

    ``K_i = (2 pi - sum of corner angles at i) / A_i`` at interior vertices and
    ``(pi - sum) / A_i`` at boundary vertices (Meyer et al. 2003). Its area integral
    ``sum_i K_i A_i`` equals ``2 pi chi`` exactly on a closed mesh (discrete Gauss-Bonnet),
    so a sphere of radius ``r`` gives ``K = 1/r^2``. The sign does not depend on orientation.

    Parameters
    ----------
    V : (n, 3) array_like of float
        Vertex coordinates in mm.
    F : (m, 3) array_like of int
        Triangles.

    Returns
    -------
    (n,) ndarray of float64

    Raises
    ------
    ValueError
        On malformed ``V`` / ``F`` or vertices with zero area.
    """
    V, F = _check_mesh(V, F)
    area = _vertex_areas(V, F)
    angle_sum = np.bincount(
        F.ravel(), weights=meshops.corner_angles(V, F).ravel(), minlength=V.shape[0]
    )
    full = np.where(_boundary_vertices(F, V.shape[0]), np.pi, 2.0 * np.pi)
    return (full - angle_sum) / area
