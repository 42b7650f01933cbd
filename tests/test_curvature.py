"""Mean and Gaussian curvature against analytic surfaces and FreeSurfer's own curv."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from corticonf import meshops
from corticonf.curvature import gaussian_curvature, mean_curvature, mixed_voronoi_area


def icosphere(subdivisions: int = 4, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices, dtype=float), np.asarray(s.faces, dtype=np.int64)


def graph_patch(a: float, b: float, n: int = 41, half: float = 0.5):
    """Triangulated z = a x^2 + b y^2 on [-half, half]^2, normals towards +z; index of origin."""
    x = np.linspace(-half, half, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.column_stack([X.ravel(), Y.ravel(), (a * X**2 + b * Y**2).ravel()])
    idx = np.arange(n * n).reshape(n, n)
    p, q, r, s = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:]
    F = np.concatenate([np.column_stack([p, q, r]), np.column_stack([p, r, s.ravel()])])
    return V, F, (n * n) // 2


def graph_mean_curvature(a: float, b: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(k1 + k2) / 2 of z = a x^2 + b y^2 w.r.t. the upward normal (bowl = positive)."""
    fx, fy = 2 * a * x, 2 * b * y
    num = 2 * a * (1 + fy**2) + 2 * b * (1 + fx**2)
    return num / (2 * (1 + fx**2 + fy**2) ** 1.5)


@pytest.fixture(scope="module")
def fsavg():
    from corticonf.sample import fsaverage5

    return fsaverage5()


@pytest.mark.parametrize("radius", [1.0, 7.5, 80.0])
def test_sphere_mean_curvature_is_minus_one_over_r(radius):
    V, F = icosphere(4, radius)
    H = mean_curvature(V, F, smoothing_steps=0)
    # convex with outward normals = gyral crown: FreeSurfer sign is negative
    np.testing.assert_allclose(H, -1.0 / radius, rtol=1e-3)
    np.testing.assert_allclose(mean_curvature(V, F), -1.0 / radius, rtol=1e-3)


def test_sphere_barycentric_area_would_fail():
    # why mixed Voronoi areas: the lumped mass matrix is 15 % off at valence-5 vertices
    V, F = icosphere(4, 1.0)
    mass = meshops.mass_matrix(V, F).diagonal()
    H_bary = 0.5 * np.einsum(
        "ij,ij->i",
        -(meshops.cotangent_laplacian(V, F) @ V) / mass[:, None],
        meshops.vertex_normals(V, F),
    )
    assert np.abs(H_bary + 1).max() > 0.1
    np.testing.assert_allclose(mixed_voronoi_area(V, F).sum(), meshops.face_areas(V, F).sum())


def test_flipped_orientation_flips_sign():
    V, F = icosphere(3, 2.0)
    np.testing.assert_allclose(mean_curvature(V, F[:, ::-1], 0), 0.5, rtol=1e-3)


def test_saddle_has_zero_mean_curvature_at_origin():
    V, F, origin = graph_patch(1.0, -1.0)
    H = mean_curvature(V, F, smoothing_steps=0)
    assert abs(H[origin]) < 1e-9
    K = gaussian_curvature(V, F)
    assert K[origin] == pytest.approx(-4.0, rel=5e-3)  # f_xx f_yy = 2 * (-2)


@pytest.mark.parametrize("a, b", [(1.0, 0.5), (-1.0, -0.5), (1.0, -1.0), (0.3, 0.0)])
def test_graph_mean_curvature_matches_analytic(a, b):
    V, F, origin = graph_patch(a, b)
    H = mean_curvature(V, F, smoothing_steps=0)
    expected = graph_mean_curvature(a, b, V[:, 0], V[:, 1])
    # a bowl seen from its normal side is sulcus-like: positive, H(0) = a + b
    assert H[origin] == pytest.approx(a + b, abs=2e-3)
    inner = np.abs(V[:, :2]).max(axis=1) < 0.4
    np.testing.assert_allclose(H[inner], expected[inner], atol=3e-3)


def test_open_mesh_boundary_values_are_finite_and_plausible():
    V, F, _ = graph_patch(1.0, 0.5)
    H = mean_curvature(V, F, smoothing_steps=0)
    edges, counts = np.unique(
        np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1),
        axis=0,
        return_counts=True,
    )
    boundary = np.unique(edges[counts == 1])
    assert np.isfinite(H).all()
    expected = graph_mean_curvature(1.0, 0.5, V[boundary, 0], V[boundary, 1])
    # all but the two one-face corners (no interior neighbour -> 0) are near the true value
    close = np.abs(H[boundary] - expected) < 0.05
    assert close.sum() >= len(boundary) - 2


def test_smoothing_steps_zero_is_raw_and_more_steps_average():
    V, F = icosphere(3, 1.0)
    rng = np.random.default_rng(0)
    V = V * (1 + 0.02 * rng.standard_normal(len(V)))[:, None]
    raw = mean_curvature(V, F, smoothing_steps=0)
    for k in (1, 3):
        np.testing.assert_allclose(
            mean_curvature(V, F, smoothing_steps=k), meshops.smooth_vertex_values(raw, F, k)
        )
    stds = [mean_curvature(V, F, k).std() for k in range(4)]
    assert all(s1 < s0 for s0, s1 in zip(stds, stds[1:], strict=False))
    assert stds[3] < 0.5 * stds[0]


@pytest.mark.parametrize("hemi", ["lh", "rh"])
def test_fsaverage5_matches_freesurfer_curv(fsavg, hemi):
    V, F = fsavg[hemi]["white"]
    ref = fsavg[hemi]["curv"]
    r = {k: np.corrcoef(mean_curvature(V, F, smoothing_steps=k), ref)[0, 1] for k in (0, 2)}
    assert r[2] >= 0.94  # measured 0.950 (lh), 0.945 (rh)
    assert r[0] >= 0.88  # positive: the sign convention is FreeSurfer's
    assert r[2] > r[0] + 0.03  # averaging is what FreeSurfer does too


def test_gaussian_curvature_sphere_and_gauss_bonnet():
    V, F = icosphere(4, 3.0)
    K = gaussian_curvature(V, F)
    np.testing.assert_allclose(K, 1 / 9.0, rtol=5e-3)
    A = mixed_voronoi_area(V, F)
    assert (K * A).sum() == pytest.approx(4 * np.pi, rel=1e-10)
    torus = trimesh.creation.torus(major_radius=3.0, minor_radius=1.0)
    Vt, Ft = np.asarray(torus.vertices), np.asarray(torus.faces)
    assert abs((gaussian_curvature(Vt, Ft) * mixed_voronoi_area(Vt, Ft)).sum()) < 1e-9


@pytest.mark.parametrize(
    "V, F, steps, match",
    [
        (np.zeros((4, 2)), np.array([[0, 1, 2]]), 0, "shape"),
        (np.zeros((0, 3)), np.zeros((0, 3), int), 0, "no vertices"),
        (np.eye(3), np.zeros((0, 3), int), 0, "no faces"),
        (np.eye(3), np.array([[0, 1, 3]]), 0, "out of range"),
        (np.eye(3), np.array([[0.0, 1.0, 2.0]]), 0, "integer"),
        (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), np.array([[0, 1, 2]]), 0, "finite"),
        (np.vstack([np.eye(3), [[5, 5, 5]]]), np.array([[0, 1, 2]]), 0, "zero area"),
        (np.eye(3), np.array([[0, 1, 2]]), -1, ">= 0"),
        (np.eye(3), np.array([[0, 1, 2]]), 1.5, "integer"),
    ],
)
def test_invalid_input_raises_value_error(V, F, steps, match):
    with pytest.raises(ValueError, match=match):
        mean_curvature(V, F, smoothing_steps=steps)
