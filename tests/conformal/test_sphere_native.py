"""Spherical conformal map on native-like (irregular, obtuse, sliver) meshes.

A round sphere meshed irregularly has an exact answer: after area balancing the conformal map
is a rotation, and the chart factor is the stereographic ``4 / (1 + |z|^2)^2``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

from corticonf.conformal import parametrize
from corticonf.conformal.metrics import distortion, round_sphere_errors
from corticonf.conformal.sphere import sphere_map
from corticonf.conformal.sphere_repair import n_flipped, repair_flips
from corticonf.mesh.linalg import dirichlet_solve
from corticonf.mesh.ops import (
    _corner_cot,
    _side_twins,
    corner_angles,
    cotangent_laplacian,
    face_areas,
    intrinsic_delaunay,
    intrinsic_delaunay_laplacian,
)
from corticonf.testing import meshes as meshgen


def sliver_ellipsoid(cells: int, axes) -> tuple[np.ndarray, np.ndarray]:
    V, F = meshgen.marching_cubes_sphere(cells)
    return V * np.asarray(axes), F


# ---------------------------------------------------------------------- intrinsic Delaunay


def test_intrinsic_delaunay_keeps_the_metric_and_is_delaunay():
    V, F = meshgen.marching_cubes_sphere(10)
    Fi, ell, info = intrinsic_delaunay(V, F)
    assert info["n_flips"] > 100  # marching cubes slivers: many non-Delaunay edges
    twin = _side_twins(Fi).ravel()
    assert np.all(twin >= 0)
    # both sides of every edge carry the same length, the area and the angle sums are kept
    assert np.allclose(ell.ravel()[twin], ell.ravel(), rtol=0, atol=1e-14)
    s = ell.sum(axis=1) / 2
    heron = np.sqrt(s * (s - ell[:, 0]) * (s - ell[:, 1]) * (s - ell[:, 2]))
    assert np.isclose(heron.sum(), face_areas(V, F).sum(), rtol=1e-12)
    ang = np.arctan2(1.0, _corner_cot(ell))
    sums = np.bincount(Fi.ravel(), ang.ravel(), len(V))
    assert np.allclose(sums, np.bincount(F.ravel(), corner_angles(V, F).ravel(), len(V)))
    # Delaunay: opposite angles of every edge sum to at most pi
    cot = _corner_cot(ell).ravel()
    assert np.all(cot + cot[twin] >= -1e-9)


def test_intrinsic_delaunay_laplacian_weights():
    V, F = meshgen.marching_cubes_sphere(10)
    L = intrinsic_delaunay_laplacian(V, F)
    off = (L - sp.diags(L.diagonal())).tocoo()
    assert off.data.max() <= 1e-12  # non-negative edge weights
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(np.asarray(L.sum(axis=1))).max() < 1e-10
    L0 = cotangent_laplacian(V, F)
    assert (L0 - sp.diags(L0.diagonal())).tocoo().data.max() > 0.1  # the plain one is not
    # on a mesh that is Delaunay already, it is the plain cotangent Laplacian
    s = trimesh.creation.icosphere(3)
    V, F = np.asarray(s.vertices), np.asarray(s.faces)
    assert abs(intrinsic_delaunay_laplacian(V, F) - cotangent_laplacian(V, F)).max() < 1e-12


def test_intrinsic_delaunay_matches_robust_laplacian():
    rl = pytest.importorskip("robust_laplacian")
    V, F = meshgen.marching_cubes_sphere(10)
    # robust_laplacian's tufted cover of a closed manifold mesh is its double cover, so without
    # mollification it is the intrinsic Delaunay Laplacian itself
    R, _ = rl.mesh_laplacian(np.ascontiguousarray(V), np.ascontiguousarray(F), mollify_factor=0.0)
    L = intrinsic_delaunay_laplacian(V, F)
    assert abs(L - R).max() < 1e-9 * abs(L).max()


def test_dirichlet_solve_with_source():
    s = trimesh.creation.icosphere(2)
    V, F = np.asarray(s.vertices), np.asarray(s.faces)
    L = cotangent_laplacian(V, F)
    rng = np.random.default_rng(1)
    b = rng.normal(size=len(V)) + 1j * rng.normal(size=len(V))
    b -= b.mean()
    x = dirichlet_solve(L, np.array([0]), np.array([0j]), source=b)
    assert x[0] == 0
    assert np.abs((L @ x)[1:] - b[1:]).max() < 1e-9


# ------------------------------------------------------------ round spheres, irregular meshes

ROUND = {
    "jittered_icosphere(4)": lambda: meshgen.jittered_icosphere(4),
    "uv_sphere(64, 128)": lambda: meshgen.uv_sphere(64, 128),
    "marching_cubes_sphere(20)": lambda: meshgen.marching_cubes_sphere(20),
}


@pytest.mark.parametrize("name", list(ROUND))
def test_round_sphere_lambda_and_points(name):
    V, F = ROUND[name]()
    p = parametrize((V, F))
    lam_err, pt_err = round_sphere_errors(V, p)
    assert p.metrics["n_flipped_faces"] == 0
    assert lam_err < 1.0, lam_err
    assert pt_err < 0.5, pt_err


def test_round_sphere_errors_shrink_under_refinement():
    errs = [
        round_sphere_errors(V, parametrize((V, F)))
        for V, F in (meshgen.jittered_icosphere(3), meshgen.jittered_icosphere(4))
    ]
    assert errs[1][0] < 0.6 * errs[0][0]
    assert errs[1][1] < 0.6 * errs[0][1]


def test_choi_baseline_is_far_off_on_a_uv_sphere():
    # the pinned triangle's anisotropic discrete dipole: a global error refinement keeps
    V, F = meshgen.uv_sphere(48, 96)
    assert round_sphere_errors(V, parametrize((V, F)))[1] < 0.5
    S = sphere_map(V, F, algorithm="choi", laplacian="cotan", repair=False)
    U, _, Wt = np.linalg.svd(S.T @ V)
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Wt))]) @ Wt
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", V @ R.T, S), -1, 1))).max()
    assert err > 5.0


# ------------------------------------------------------------------- flips on sliver meshes


def test_no_flips_on_a_sliver_ellipsoid_without_repair():
    V, F = sliver_ellipsoid(15, [3.0, 1.0, 0.5])
    old = distortion(V, F, sphere_map(V, F, algorithm="choi", laplacian="cotan", repair=False))
    new = distortion(V, F, sphere_map(V, F, repair=False))
    assert old["n_flipped_faces"] > 0  # negative cotangent weights fold the old map
    assert new["n_flipped_faces"] == 0
    assert new["beltrami_abs_max"] < 0.9


def test_repair_removes_the_remaining_flips_locally():
    V, F = sliver_ellipsoid(10, [4.0, 1.0, 0.4])
    S0 = sphere_map(V, F, repair=False)
    m0 = distortion(V, F, S0)
    assert m0["n_flipped_faces"] > 0
    S1, rep = repair_flips(V, F, S0)
    m1 = distortion(V, F, S1)
    assert rep.repaired and rep.n_flipped_before == m0["n_flipped_faces"]
    assert rep.n_vertices_moved == np.any(S1 != S0, axis=1).sum()
    assert m1["n_flipped_faces"] == 0
    assert m1["beltrami_abs_max"] < 0.95
    assert np.allclose(np.linalg.norm(S1, axis=1), 1.0)
    moved = np.any(S1 != S0, axis=1)
    assert moved.mean() < 0.2  # a local repair
    assert abs(m1["angle_distortion_deg_mean"] - m0["angle_distortion_deg_mean"]) < 0.2
    assert np.array_equal(sphere_map(V, F), S1)


def test_repair_unfolds_a_pushed_vertex():
    V, F, S = meshgen.pushed_vertex_icosphere()
    assert distortion(V, F, S)["n_flipped_faces"] > 0
    S2, rep = repair_flips(V, F, S)
    assert distortion(V, F, S2)["n_flipped_faces"] == 0
    # an icosphere is Delaunay: every re-solved row has positive cotangent weights, and the
    # conformal re-solve puts the patch back on the exact map (the identity) to 0.002 deg,
    # where mean value weights (the former repair) leave 0.025 deg
    assert rep.repaired and rep.n_vertices_mean_value == 0 and rep.n_vertices_moved > 0
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", S2, V), -1, 1)))
    assert err.max() < 0.005


def tangent_jitter(V, F, amount, seed):
    """Every vertex moved by ``amount`` median edges in a random tangent direction."""
    return meshgen.tangent_jitter(V, F, amount * meshgen.median_edge(V, F), seed)


def test_a_clean_map_is_untouched_and_says_so():
    V, F = meshgen.jittered_icosphere(3)
    S = sphere_map(V, F)
    assert np.array_equal(S, sphere_map(V, F, repair=False))  # bit-identical: no repair ran
    assert S.repair.stopped == "nothing to repair" and S.repair.n_vertices_moved == 0
    rec = distortion(V, F, S)["sphere_repair"]
    assert rec["n_vertices_moved"] == 0 and rec["repaired"] and rec["weights"] == ""
    assert "sphere_repair" not in distortion(V, F, np.asarray(S))
    assert sphere_map(V, F, repair=False).repair is None
    assert parametrize((V, F)).metrics["sphere_repair"]["n_bad_before"] == 0


def test_repair_is_bounded_and_says_what_it_left(caplog):
    # a jitter of half an edge folds this small mesh everywhere: the former repair re-solved
    # 90 % of it with mean value weights (1,729 of 1,908 vertices); a bounded repair cannot
    # and must say so
    V, F = meshgen.marching_cubes_sphere(10)
    V = tangent_jitter(V * [1.5, 1.0, 0.8], F, 0.5, 0)
    S0 = sphere_map(V, F, repair=False)
    assert n_flipped(S0, F) > 10
    with caplog.at_level("WARNING", logger="corticonf.conformal.sphere_repair"):
        S, rep = repair_flips(V, F, S0)
    assert not rep.repaired and rep.stopped == "patch limit"
    assert rep.n_flipped_after == n_flipped(S, F) > 0
    assert rep.n_vertices_moved == np.any(S != S0, axis=1).sum() <= 0.25 * len(V)
    assert all(r["rings"] <= 16 for r in rep.rounds) and rep.max_rings <= 16
    assert "flip repair stopped" in caplog.text
    # the same mesh with a quarter-edge jitter: repaired, the moves and weights counted
    V, F = meshgen.marching_cubes_sphere(14)
    V = tangent_jitter(V * [1.5, 1.0, 0.8], F, 0.3, 1)
    S0 = sphere_map(V, F, repair=False)
    S, rep = repair_flips(V, F, S0)
    assert rep.repaired and n_flipped(S, F) == 0 < rep.n_flipped_before
    assert 0 < rep.n_vertices_mean_value < rep.n_vertices_moved == np.any(S != S0, 1).sum()
    d = rep.to_dict()
    assert d["fraction_moved"] == rep.n_vertices_moved / len(V) and d["weights"]


def test_bad_repair_parameters():
    s = trimesh.creation.icosphere(1)
    V, F = np.asarray(s.vertices), np.asarray(s.faces)
    with pytest.raises(ValueError, match="max_rings"):
        repair_flips(V, F, V, rings=4, max_rings=2)
    with pytest.raises(ValueError, match="max_patch_fraction"):
        repair_flips(V, F, V, max_patch_fraction=0.0)


def test_bad_parameters():
    s = trimesh.creation.icosphere(1)
    with pytest.raises(ValueError, match="cap_fraction"):
        sphere_map(s.vertices, s.faces, cap_fraction=0.01, source_fraction=0.03)
    with pytest.raises(ValueError, match="algorithm"):
        sphere_map(s.vertices, s.faces, algorithm="lscm")
    with pytest.raises(ValueError, match="laplacian"):
        sphere_map(s.vertices, s.faces, laplacian="uniform")
