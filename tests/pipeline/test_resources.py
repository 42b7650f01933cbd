"""What each workflow job asks a scheduler for (corticonf.pipeline.parameters.resources): the
measured figures scaled by the mesh size, declared by every rule, and enforced: a stage past
its runtime is ended and recorded as failed (corticonf --time-limit)."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from corticonf.io import save_surface
from corticonf.mesh.surface import Surface
from corticonf.pipeline.parameters.resources import MEASURED, MEASURED_LOCAL, job_resources

ROOT = Path(__file__).resolve().parents[2]


def test_requests_cover_the_measurements_and_grow_with_the_mesh():
    for rule, ((mb_low, mb_high), (s_low, s_high)) in MEASURED.items():
        small, native, big = (job_resources(rule, n) for n in (10_242, 163_842, 400_000))
        # at the measured sizes: at least twice the measured peak, 20x the measured time
        assert small["mem_mb"] >= 2 * mb_low and native["mem_mb"] >= 2 * mb_high, rule
        assert small["runtime"] * 60 >= 20 * s_low and native["runtime"] * 60 >= 20 * s_high
        assert big["mem_mb"] >= native["mem_mb"] and big["runtime"] >= native["runtime"]
        assert small["runtime"] >= 5 and small["mem_mb"] % 100 == 0
        retry = job_resources(rule, 163_842, attempt=2)
        assert retry["mem_mb"] > native["mem_mb"] and retry["runtime"] == 2 * native["runtime"]
    # beyond the measurements memory grows at least linearly with the vertices
    p = job_resources("parametrize", 655_368)["mem_mb"] - 300
    assert p >= 2 * 496 * 4 - 100
    with pytest.raises(ValueError, match="no resource model"):
        job_resources("no_such_rule", 10)


def test_every_rule_declares_runtime_and_memory():
    rules = {}
    for smk in [ROOT / "Snakefile", *sorted((ROOT / "workflow" / "rules").glob("*.smk"))]:
        text = smk.read_text()
        for m in re.finditer(
            r"^(?:rule|checkpoint) (\w+):\n(.*?)(?=^(?:rule|checkpoint) |\Z)", text, re.S | re.M
        ):
            rules[m.group(1)] = m.group(2)
    targets = {"all", "participant_level", "group_level"}  # no job of their own
    for name, body in rules.items():
        if name in targets:
            continue
        assert re.search(r"^    resources:\n(        .*\n)*?        mem_mb=", body, re.M), name
        assert re.search(r"^        runtime=", body, re.M), name
        if "stage_cli" in body:  # a per-subject stage: scaled by its mesh, limited by its runtime
            assert f'scaled_mem("{name}"' in body and f'scaled_runtime("{name}"' in body, name
            assert name in MEASURED, name
    # the study summary: its time by the study's vertices, its memory by the largest hemisphere
    assert 'scaled_runtime("summary", study_vertices)' in rules["summary"]
    assert 'scaled_mem("summary", largest_hemi_vertices)' in rules["summary"]


def test_local_rules_fixed_requests_cover_their_measurements():
    text = (ROOT / "workflow" / "rules" / "inputs.smk").read_text()
    local = re.search(r"^localrules:\n((?:    \w+,\n)+)", text, re.M).group(1).split()
    assert sorted(n.rstrip(",") for n in local) == sorted(MEASURED_LOCAL)
    for rule, (mb, seconds) in MEASURED_LOCAL.items():
        body = re.search(
            rf"^(?:rule|checkpoint) {rule}:\n(.*?)(?=^(?:rule|checkpoint) |\Z)", text, re.S | re.M
        )
        mem = int(re.search(r"mem_mb=(\d+)", body.group(1)).group(1))
        minutes = int(re.search(r"runtime=(\d+)", body.group(1)).group(1))
        assert mem >= 2 * mb + 300 and minutes * 60 >= 20 * seconds, rule


def test_a_stage_past_its_time_limit_is_ended_and_recorded(tmp_path):
    s = trimesh.creation.icosphere(subdivisions=6, radius=50.0)  # 40,962 vertices: > 1 s
    path = tmp_path / "sub-01_hemi-L_white.surf.gii"
    save_surface(path, Surface(np.asarray(s.vertices), np.asarray(s.faces)), hemi="L")
    out = tmp_path / "out"
    record = tmp_path / "failures" / "sub-01_hemi-L"
    start = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "corticonf",
            "--record-failure",
            str(record),
            "--time-limit",
            "0.004",
            "curvature",
            str(path),
            "-o",
            str(out / "c.shape.gii"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    took = time.perf_counter() - start
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("corticonf curvature: error: ran past its time limit of 0.004 min")
    assert "--set-resources curvature:runtime=" in line and "Traceback" not in proc.stderr
    text = (tmp_path / "failures" / "sub-01_hemi-L.curvature.error.txt").read_text()
    assert "time limit" in text and text.count("\n") == 1
    assert not (out / "c.shape.gii").exists()  # nothing under a final name
    assert took < 30
