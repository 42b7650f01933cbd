"""End-to-end: the Snakemake workflow on the bundled sample, and a batch with a bad subject."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from corticonf.io import load_map, load_mask, load_surface
from corticonf.sample import write_sample

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]

pytestmark = pytest.mark.slow


def _run(workdir: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SNAKEMAKE, "--directory", str(workdir), "--cores", "2", *extra],
        capture_output=True,
        text=True,
        timeout=900,
    )


def test_lint_is_clean(tmp_path):
    proc = subprocess.run(
        [*SNAKEMAKE, "--directory", str(tmp_path), "--lint"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Lints for" not in proc.stdout + proc.stderr


def test_default_config_runs_bundled_sample(tmp_path):
    out, reports = tmp_path / "results", tmp_path / "reports"
    proc = _run(tmp_path, "--config", f"output_dir={out}", f"report_dir={reports}")
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert json.loads((out / "dataset_description.json").read_text())["DatasetType"] == (
        "derivative"
    )
    for hemi, fs in (("L", "lh"), ("R", "rh")):
        source = load_surface(out / "sourcedata/freesurfer/sub-sample/surf" / f"{fs}.white")
        n = source.n_vertices
        stem = out / "sub-sample" / "anat" / f"sub-sample_hemi-{hemi}"
        assert load_surface(f"{stem}_desc-clean_white.surf.gii").n_vertices == n
        for name in ("desc-mean_curv", "desc-rof_curv", "desc-sulci_levelset"):
            assert load_map(f"{stem}_{name}.shape.gii", n).shape == (n,)
        sulci = load_mask(f"{stem}_desc-sulci_mask.label.gii", n)
        assert 0.2 < sulci.mean() < 0.8
        for sidecar in ("desc-clean_white", "desc-mean_curv", "desc-conformal_param"):
            assert json.loads(Path(f"{stem}_{sidecar}.json").read_text())
        assert (out / "benchmarks" / "clean" / f"sub-sample_hemi-{hemi}.tsv").exists()
    assert (reports / "sub-sample.html").stat().st_size > 10_000
    assert "sub-sample" in (reports / "summary.html").read_text()


def test_batch_keeps_going_past_a_bad_subject(tmp_path):
    subjects = tmp_path / "subjects"
    write_sample(subjects, "sub-good")
    bad = subjects / "sub-bad" / "surf"
    bad.mkdir(parents=True)
    shutil.copy(subjects / "sub-good" / "surf" / "lh.white", bad / "lh.white")
    (bad / "lh.curv").write_bytes(b"\xff\xff\xff" + b"\x00" * 20)  # truncated morph file
    out, reports = tmp_path / "out", tmp_path / "reports"
    proc = _run(
        tmp_path,
        "--config",
        f"freesurfer_dir={subjects}",
        f"output_dir={out}",
        f"report_dir={reports}",
        "hemispheres=[L]",
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (reports / "sub-good.html").exists() and not (reports / "sub-bad.html").exists()
    error = (out / "failures" / "sub-bad_hemi-L.error.txt").read_text()
    assert "lh.curv" in error
    summary = (reports / "summary.html").read_text()
    assert "sub-bad" in summary and "lh.curv" in summary
    assert not os.path.exists(out / "sub-bad")
