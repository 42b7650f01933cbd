"""The flip repair's angle steps: a repaired patch goes back towards conformal, stays local,
never flips or collapses a face, and its record says how conformal it left the patch."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from corticonf.conformal.metrics import distortion
from corticonf.conformal.sphere import sphere_map
from corticonf.conformal.sphere_repair import FlipRepair, n_flipped, repair_flips
from corticonf.mesh.ops import corner_angles
from corticonf.testing import meshes as meshgen


def _tangent_jitter(V, F, amount, seed):
    """Every vertex moved by ``amount`` median edges in a random tangent direction."""
    return meshgen.tangent_jitter(V, F, amount * meshgen.median_edge(V, F), seed)


def _patch_angle(V, F, S, moved):
    """Mean corner-angle error (deg) over the faces at ``moved`` vertices, computed here."""
    at = F[moved[F].any(axis=1)]
    return np.degrees(np.abs(corner_angles(S, at) - corner_angles(V, at))).mean()


@pytest.fixture(scope="module")
def jittered():
    # a quarter-edge jitter folds this mesh in many places: the unfolding solve needs mean
    # value rows, which are not conformal
    V, F = meshgen.marching_cubes_sphere(14)
    V = _tangent_jitter(V * [1.5, 1.0, 0.8], F, 0.3, 1)
    S0 = np.asarray(sphere_map(V, F, repair=False))
    return V, F, S0


def test_angle_steps_bring_the_patch_back_towards_conformal(jittered):
    V, F, S0 = jittered
    S1, r1 = repair_flips(V, F, S0, refine_steps=0)
    S2, r2 = repair_flips(V, F, S0)
    assert r1.repaired and r2.repaired and n_flipped(S2, F) == 0 < r2.n_flipped_before
    assert r1.n_vertices_mean_value > 0  # the unfolding solve was not conformal everywhere
    moved1, moved2 = np.any(S1 != S0, axis=1), np.any(S2 != S0, axis=1)
    # local: the steps move only vertices the unfolding solve re-solved
    assert not (moved2 & ~moved1).any() and r2.n_vertices_moved == moved2.sum()
    assert 0 < r2.n_vertices_refined <= r2.n_vertices_moved and r2.refine_steps > 0
    # the record's angles are the patch's, recomputed here from the corner angles
    assert np.isclose(r2.patch_angle_deg_given, _patch_angle(V, F, S0, moved1))
    assert np.isclose(r2.patch_angle_deg_unfolded, _patch_angle(V, F, S1, moved1))
    assert np.isclose(r2.patch_angle_deg_after, _patch_angle(V, F, S2, moved1))
    # mean value rows raised the patch's angle error; the steps bring it below the linear
    # map's (which had the flips): 5.6 -> 9.0 -> 5.2 deg when this test was written
    assert r2.patch_angle_deg_unfolded > 1.4 * r2.patch_angle_deg_given
    assert r2.patch_angle_deg_after < r2.patch_angle_deg_given and r2.angle_not_raised
    assert not r1.angle_not_raised
    m0, m1, m2 = (distortion(V, F, S)["angle_distortion_deg_mean"] for S in (S0, S1, S2))
    assert m2 < m0 < m1
    assert np.allclose(np.linalg.norm(S2, axis=1), 1.0)
    d = r2.to_dict()
    assert d["angle_not_raised"] and "Gauss-Newton" in d["weights"]


def test_angle_steps_find_the_exact_map_of_a_pushed_vertex():
    # an icosphere on the unit sphere: the exact conformal map is the identity (every chord
    # triangle is its own mesh triangle); one vertex pushed across its ring folds its fan
    V, F, S = meshgen.pushed_vertex_icosphere()
    errs = []
    for steps in (0, 10):
        S2, rep = repair_flips(V, F, S, refine_steps=steps)
        assert rep.repaired and n_flipped(S2, F) == 0
        errs.append(np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", S2, V), -1, 1))).max())
    # the cotangent re-solve alone leaves 0.0017 deg; the angle steps reach the identity
    assert errs[0] > 1e-3 and errs[1] < 1e-4
    assert rep.patch_angle_deg_after < 1e-8 < rep.patch_angle_deg_unfolded


def test_no_angle_steps_keep_the_unfolding_solve(jittered, caplog):
    V, F, S0 = jittered
    with caplog.at_level("WARNING", logger="corticonf.conformal.sphere_repair"):
        S, rep = repair_flips(V, F, S0, refine_steps=0)
    assert rep.refine_steps == 0 and rep.n_vertices_refined == 0
    assert rep.patch_angle_deg_after == rep.patch_angle_deg_unfolded
    # the repair says when it left the faces it touched further from conformal
    assert "raised the angle distortion" in caplog.text


def test_a_map_with_nothing_to_repair_has_an_empty_patch_record():
    V, F = meshgen.jittered_icosphere(3)
    S = np.asarray(sphere_map(V, F, repair=False))
    S2, rep = repair_flips(V, F, S)
    assert S2 is S and rep.n_vertices_moved == 0 and rep.refine_steps == 0
    assert rep.patch_angle_deg_given == rep.patch_angle_deg_after == 0.0
    assert rep.angle_not_raised and FlipRepair().angle_not_raised


def test_bad_refine_steps():
    s = trimesh.creation.icosphere(1)
    V, F = np.asarray(s.vertices), np.asarray(s.faces)
    with pytest.raises(ValueError, match="refine_steps"):
        repair_flips(V, F, V, refine_steps=-1)
