"""Intrinsic Delaunay triangulation (``corticonf.mesh.ops.intrinsic_delaunay``) on flat
patches, where the answer is known: the intrinsic metric of a planar mesh is the plane, so its
intrinsic Delaunay triangulation is the planar Delaunay triangulation of the same points
(Qhull's, through scipy), and its cotangent Laplacian reproduces linear functions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from corticonf.mesh.ops import cotangent_laplacian, intrinsic_delaunay, intrinsic_delaunay_laplacian


def _flat_points(n=60, seed=3):
    """The unit square's corners and ``n`` random points strictly inside, in the plane z = 0."""
    rng = np.random.default_rng(seed)
    P = np.vstack([[[0, 0], [1, 0], [1, 1], [0, 1]], rng.uniform(0.05, 0.95, (n, 2))])
    return np.column_stack([P, np.zeros(len(P))])


def _oriented(P, T):
    """Faces ``T`` counter-clockwise in the plane."""
    a, b, c = (P[T[:, k], :2] for k in range(3))
    ccw = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] > 0
    return np.where(ccw[:, None], T, T[:, [0, 2, 1]])


def _face_set(T):
    """Faces (or edges) as a set of sorted index tuples."""
    return {tuple(sorted(t)) for t in np.asarray(T).tolist()}


@pytest.fixture(scope="module")
def bad_square():
    # the Delaunay triangulation of the points stretched 12 times along x is a valid
    # triangulation of the square (an affine map keeps orientation and the hull) but full of
    # long, non-Delaunay edges: a flat square split badly
    P = _flat_points()
    T = _oriented(P, Delaunay(P[:, :2] * [12.0, 1.0]).simplices)
    return P, T


def test_a_badly_split_flat_square_flips_to_its_delaunay_triangulation(bad_square):
    P, T = bad_square
    ref = _oriented(P, Delaunay(P[:, :2]).simplices)
    assert _face_set(T) != _face_set(ref)
    Fi, ell, info = intrinsic_delaunay(P, T)
    assert info["delaunay"] and info["n_flips"] > 10
    assert _face_set(Fi) == _face_set(ref)
    # lengths are the plane's distances: flips keep the metric
    for k in range(3):
        d = np.linalg.norm(P[Fi[:, (k + 1) % 3]] - P[Fi[:, (k + 2) % 3]], axis=1)
        assert np.allclose(ell[:, k], d, rtol=0, atol=1e-13)


def test_a_delaunay_mesh_is_unchanged():
    P = _flat_points(seed=5)
    T = _oriented(P, Delaunay(P[:, :2]).simplices)
    Fi, ell, info = intrinsic_delaunay(P, T)
    assert info == {"n_flips": 0, "n_rounds": 0, "delaunay": True}
    assert np.array_equal(Fi, T)
    assert np.allclose(
        intrinsic_delaunay_laplacian(P, T).toarray(), cotangent_laplacian(P, T).toarray()
    )


def test_weights_are_non_negative_and_linear_functions_are_harmonic(bad_square):
    P, T = bad_square
    L0 = cotangent_laplacian(P, T)
    L = intrinsic_delaunay_laplacian(P, T)
    Fi, _, _ = intrinsic_delaunay(P, T)
    edges, count = np.unique(
        np.sort(np.vstack([Fi[:, [0, 1]], Fi[:, [1, 2]], Fi[:, [2, 0]]]), axis=1),
        axis=0,
        return_counts=True,
    )
    inner, rim = edges[count == 2], edges[count == 1]
    # the rim is the square's sides (split at no point: the random points lie inside)
    assert _face_set(rim) == {(0, 1), (1, 2), (2, 3), (0, 3)}
    w0 = -np.asarray(L0[edges[:, 0], edges[:, 1]]).ravel()
    w = -np.asarray(L[inner[:, 0], inner[:, 1]]).ravel()
    assert w0.min() < -1.0  # the badly split square has negative cotangent weights
    assert w.min() >= -1e-12  # every interior intrinsic Delaunay weight is >= 0
    # a boundary edge is never flipped: it keeps its one cotangent, negative where an interior
    # point near the side makes the opposite angle obtuse
    assert (-np.asarray(L[rim[:, 0], rim[:, 1]]).ravel()).min() < 0
    assert abs(L - L.T).max() < 1e-12
    # it is the plain cotangent Laplacian of the Delaunay triangulation (Qhull's)
    ref = _oriented(P, Delaunay(P[:, :2]).simplices)
    assert abs(L - cotangent_laplacian(P, ref)).max() < 1e-10
    # interior vertices: L x = L y = 0 exactly (a flat metric keeps linear functions harmonic)
    interior = np.arange(4, len(P))
    for f in (P[:, 0], P[:, 1], 2.0 * P[:, 0] - 3.0 * P[:, 1] + 1.0):
        assert np.abs((L @ f)[interior]).max() < 1e-11


def test_the_flips_are_bounded(bad_square):
    P, T = bad_square
    _, _, full = intrinsic_delaunay(P, T)
    assert full["n_rounds"] > 1
    Fi, ell, info = intrinsic_delaunay(P, T, max_rounds=1)
    assert info["n_rounds"] == 1 and not info["delaunay"]
    assert 0 < info["n_flips"] < full["n_flips"]
    assert _face_set(Fi) != _face_set(intrinsic_delaunay(P, T)[0])


def test_bad_inputs(bad_square):
    P, T = bad_square
    with pytest.raises(ValueError, match="max_rounds"):
        intrinsic_delaunay(P, T, max_rounds=0)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        intrinsic_delaunay(P[:, :2], T)
    with pytest.raises(ValueError, match="face indices"):
        intrinsic_delaunay(P, T + len(P))
