"""The QC review of a large (or unfinished) flip repair of the sphere map."""

from __future__ import annotations

import numpy as np
import pytest

from corticonf.conformal.sphere import sphere_map
from corticonf.conformal.sphere_repair import FlipRepair
from corticonf.pipeline.qc.summary import summary_report
from corticonf.pipeline.qc.verdict import (
    MAX_SPHERE_REPAIR_PERCENT,
    VerdictConfig,
    compute_verdicts,
    explain,
)
from corticonf.pipeline.sidecars.stages import declaration
from corticonf.testing import meshes as meshgen


def _rows():
    base = {"angle_distortion_deg_mean": 1.9, "n_flipped_faces": 0}
    return [
        {"subject": "clean", "hemi": "L", **base, "sphere_repair_moved_percent": 0.012},
        {"subject": "jittered", "hemi": "L", **base, "sphere_repair_moved_percent": 2.6},
        {
            "subject": "unfinished",
            "hemi": "L",
            **base,
            "sphere_repair_moved_percent": 0.01,
            "sphere_repair_unrepaired": 5,
        },
        {"subject": "old", "hemi": "L", **base},  # a sidecar from before: no record
        {
            "subject": "raised",
            "hemi": "L",
            **base,
            "sphere_repair_moved_percent": 0.01,
            "sphere_repair_angle_given_deg": 1.758,
            "sphere_repair_angle_after_deg": 2.506,
        },
        {
            "subject": "lowered",
            "hemi": "L",
            **base,
            "sphere_repair_moved_percent": 0.01,
            "sphere_repair_angle_given_deg": 1.758,
            "sphere_repair_angle_after_deg": 1.649,
        },
    ]


def test_a_large_or_unfinished_repair_is_reviewed():
    v = compute_verdicts(_rows())
    assert v.rows[("clean", "L")].level == "pass"
    assert v.rows[("old", "L")].level == "pass"
    jit = v.rows[("jittered", "L")]
    assert jit.level == "review" and "sphere_repair_moved_percent" in jit.flags
    assert "moved 2.6 % of the vertices" in jit.text()
    left = v.rows[("unfinished", "L")]
    assert left.level == "review" and "left 5 bad faces" in left.text()
    assert v.subjects["jittered"].level == "review"
    # the session-2 repair of the jittered tvb cortex raised the touched faces' distortion
    # (1.758 -> 2.506 deg; reports/conformal_native.md): review; the present one lowers it
    raised = v.rows[("raised", "L")]
    assert raised.level == "review" and "1.76 -> 2.51 deg" in raised.text()
    assert v.rows[("lowered", "L")].level == "pass"
    assert f"{MAX_SPHERE_REPAIR_PERCENT:g} %" in explain(v)
    # the limit is a setting: raised above the repair, the row passes
    v = compute_verdicts(_rows(), config=VerdictConfig(max_sphere_repair_percent=5.0))
    assert v.rows[("jittered", "L")].level == "pass"
    with pytest.raises(ValueError, match="max_sphere_repair_percent"):
        VerdictConfig(max_sphere_repair_percent=-1.0)
    with pytest.raises(ValueError, match="max_sphere_repair_percent"):
        VerdictConfig(max_sphere_repair_percent=float("nan"))


def test_the_limit_lies_between_clean_and_jittered_meshes():
    # reports/conformal_native.md "Flip repair": clean meshes <= 0.012 %, tvb cortex with a
    # 0.1 mm tangent jitter 2.6 %
    assert 0.012 < MAX_SPHERE_REPAIR_PERCENT < 2.6


def test_summary_marks_the_flagged_cell(tmp_path):
    out = summary_report(_rows(), tmp_path / "summary.html")
    html = out.read_text(encoding="utf-8")
    assert "flip repair: moved (% of vertices)" in html
    assert 'class="num outlier" title="over a hard limit"' in html


def test_the_record_is_the_declared_one():
    metrics = {f.name: f for f in declaration("parametrize")}["metrics"]
    decl = {f.name: f for f in metrics.fields}["sphere_repair"]
    rec = FlipRepair(n_vertices=10, rounds=[{}]).to_dict()
    assert set(rec) == {f.name for f in decl.fields}
    rounds = {f.name: f for f in decl.fields}["rounds"]
    V, F = meshgen.marching_cubes_sphere(10)
    V = V * np.array([4.0, 1.0, 0.4])  # a sliver ellipsoid: its linear map has flips
    rep = sphere_map(V, F).repair
    assert rep.rounds and all(set(r) == {f.name for f in rounds.fields} for r in rep.rounds)
