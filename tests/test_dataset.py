"""Discovery of FreeSurfer / BIDS inputs and per-hemisphere validation."""

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from corticonf.dataset import discover_bids, discover_freesurfer, validate_input
from corticonf.io import freesurfer, gifti


@pytest.fixture()
def sphere():
    m = trimesh.creation.icosphere(2)
    return np.asarray(m.vertices) * 50.0, np.asarray(m.faces)


def _fs_subject(root, name, V, F, hemis=("lh", "rh"), maps=True):
    surf = root / name / "surf"
    surf.mkdir(parents=True)
    for h in hemis:
        freesurfer.write_geometry(surf / f"{h}.white", V, F)
        if maps:
            freesurfer.write_morph(surf / f"{h}.curv", np.zeros(len(V)))
    return surf


def test_discover_freesurfer_skips_fsaverage_and_filters(tmp_path, sphere):
    V, F = sphere
    _fs_subject(tmp_path, "sub-01", V, F)
    _fs_subject(tmp_path, "02", V, F, hemis=("lh",), maps=False)
    _fs_subject(tmp_path, "fsaverage", V, F)
    (tmp_path / "not_a_subject").mkdir()
    found = discover_freesurfer(tmp_path)
    assert [(x.subject, x.hemi) for x in found] == [("02", "L"), ("01", "L"), ("01", "R")]
    assert found[1].curv.endswith("lh.curv") and found[0].curv is None
    only = discover_freesurfer(tmp_path, subjects=["sub-01"], hemispheres=["R"])
    assert [(x.subject, x.hemi) for x in only] == [("01", "R")]


def test_discover_bids_fmriprep_layout(tmp_path, sphere):
    V, F = sphere
    anat = tmp_path / "sub-03" / "ses-1" / "anat"
    anat.mkdir(parents=True)
    gifti.write_surface(anat / "sub-03_ses-1_hemi-L_white.surf.gii", V, F, hemi="L")
    gifti.write_surface(anat / "sub-03_ses-1_hemi-L_pial.surf.gii", V, F, hemi="L")
    gifti.write_map(anat / "sub-03_ses-1_hemi-L_curv.shape.gii", np.zeros(len(V)))
    gifti.write_surface(anat / "sub-03_ses-1_hemi-R_wm.surf.gii", V, F, hemi="R")
    found = discover_bids(tmp_path)
    assert [(x.subject, x.hemi) for x in found] == [("03", "L"), ("03", "R")]
    assert found[0].curv.endswith("hemi-L_curv.shape.gii") and found[1].curv is None


def test_validate_reports_bad_input_without_raising(tmp_path, sphere):
    V, F = sphere
    surf = _fs_subject(tmp_path, "good", V, F, hemis=("lh",))
    bad = tmp_path / "bad" / "surf"
    bad.mkdir(parents=True)
    (bad / "lh.white").write_bytes(b"\xff\xff\xfe garbage")
    short = tmp_path / "short" / "surf"
    short.mkdir(parents=True)
    freesurfer.write_geometry(short / "lh.white", V, F)
    freesurfer.write_morph(short / "lh.curv", np.zeros(len(V) - 3))
    results = {x.subject: validate_input(x) for x in discover_freesurfer(tmp_path)}
    assert results["good"]["ok"] and results["good"]["topology"]["genus"] == 0
    assert not results["bad"]["ok"] and "lh.white" in results["bad"]["error"]
    assert not results["short"]["ok"]
    assert "lh.curv" in results["short"]["error"] and str(len(V)) in results["short"]["error"]
    assert surf.exists()


def test_validate_cli_writes_table_and_failures(tmp_path, sphere):
    V, F = sphere
    _fs_subject(tmp_path / "subjects", "good", V, F, hemis=("lh",))
    bad = tmp_path / "subjects" / "bad" / "surf"
    bad.mkdir(parents=True)
    (bad / "lh.white").write_text("not a surface")
    out = tmp_path / "inputs.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "corticonf",
            "validate",
            "--freesurfer-dir",
            str(tmp_path / "subjects"),
            "-o",
            str(out),
            "--failures",
            str(tmp_path / "failures"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    table = json.loads(out.read_text())["inputs"]
    assert {(e["subject"], e["ok"]) for e in table} == {("good", True), ("bad", False)}
    error = (tmp_path / "failures" / "sub-bad_hemi-L.validate.error.txt").read_text()
    assert "lh.white" in error and "\n" == error[-1] and error.count("\n") == 1
