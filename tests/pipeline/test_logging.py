"""Every stage logs what it read, what it did (iterations, convergence), how long it took and
where it wrote, one line per event on stderr; ``--verbose`` adds DEBUG lines; stdout stays
empty (issue 14, item 5)."""

from __future__ import annotations

import json
import logging
import re

import pytest

from corticonf.io import freesurfer
from corticonf.pipeline.cli import main
from corticonf.testing.defects import bumpy_sphere, defective

LINE = re.compile(r"^\d\d:\d\d:\d\d corticonf \w+")


@pytest.fixture
def white(tmp_path):
    V, F = bumpy_sphere(2)
    V2, F2, _ = defective(V, F)
    path = tmp_path / "lh.white"
    freesurfer.write_geometry(path, V2, F2)
    return path


def _clean(tmp_path, white, *flags):
    out = {
        k: str(tmp_path / f"sub-01_hemi-L_desc-clean_{k}")
        for k in ("white.surf.gii", "white.json", "vertexmap.npz")
    }
    rc = main(
        [
            *flags,
            "clean",
            str(white),
            "-o",
            out["white.surf.gii"],
            "--report",
            out["white.json"],
            "--vertex-map",
            out["vertexmap.npz"],
        ]
    )
    return rc, out


def test_a_stage_logs_what_it_read_did_and_wrote(tmp_path, white, capsys):
    rc, out = _clean(tmp_path, white)
    assert rc == 0
    cap = capsys.readouterr()
    assert cap.out == ""  # Snakemake's own progress stays readable
    lines = cap.err.splitlines()
    assert lines and all(LINE.match(x) for x in lines), lines
    text = cap.err
    assert f"read {white}" in text
    assert re.search(r"cleaned .*: 163 -> \d+ vertices", text)
    assert "merged 1, duplicated 0, hole_fill" in text
    for path in out.values():
        assert path in text.split("wrote ", 1)[1]
    assert re.search(r"done in \d+\.\d\d s", text)
    assert "DEBUG" not in text and "pymeshlab meshing_" not in text


def test_verbose_adds_debug_lines(tmp_path, white, capsys):
    rc, _ = _clean(tmp_path, white, "--verbose")
    assert rc == 0
    err = capsys.readouterr().err
    debug = [x for x in err.splitlines() if " DEBUG " in x]
    assert any("pymeshlab meshing_remove_duplicate_vertices" in x for x in debug), err
    assert any("corticonf.repair.clean" in x for x in debug)
    assert " INFO " in err  # the INFO lines are still there


def test_model_stage_logs_iterations_and_convergence(tmp_path, white, capsys):
    rc, out = _clean(tmp_path, white)
    surf, vmap = out["white.surf.gii"], out["vertexmap.npz"]
    curv = str(tmp_path / "c.shape.gii")
    param = str(tmp_path / "p.npz")
    assert (
        main(
            [
                "curvature",
                surf,
                "-o",
                curv,
                "--report",
                str(tmp_path / "c.json"),
                "--vertex-map",
                vmap,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "untrusted",
                curv,
                "-o",
                str(tmp_path / "m.label.gii"),
                "--report",
                str(tmp_path / "m.json"),
                "--vertex-map",
                vmap,
            ]
        )
        == 0
    )
    assert main(["parametrize", surf, "-o", param, "--report", str(tmp_path / "p.json")]) == 0
    capsys.readouterr()
    assert (
        main(
            [
                "inpaint",
                surf,
                curv,
                "--param",
                param,
                "--region",
                str(tmp_path / "m.label.gii"),
                "--region-space",
                "clean",
                "-o",
                str(tmp_path / "i.shape.gii"),
                "--report",
                str(tmp_path / "i.json"),
                "--vertex-map",
                vmap,
                "--max-num-iter",
                "7",
            ]
        )
        == 0
    )
    cap = capsys.readouterr()
    assert cap.out == ""
    err = cap.err
    assert "read " in err and "(clean vertex order)" in err
    assert re.search(r"CDD on \d+ region vertices .*: 7 iterations, not converged", err), err
    assert re.search(r"inpaint: iterations 7, converged False, refilled True", err), err
    # the sidecar says why: the curvature floor used and the steady residual left
    metrics = json.loads((tmp_path / "i.json").read_text())["metrics"]
    assert metrics["kappa_reg"] > 0 and metrics["final_residual"] > 0
    assert re.search(r"wrote .*i\.shape\.gii", err)
    # --verbose: progress every 50 iterations from the model's loop
    assert (
        main(
            [
                "--verbose",
                "inpaint",
                surf,
                curv,
                "--param",
                param,
                "--region",
                str(tmp_path / "m.label.gii"),
                "--region-space",
                "clean",
                "-o",
                str(tmp_path / "i2.shape.gii"),
                "--report",
                str(tmp_path / "i2.json"),
                "--vertex-map",
                vmap,
                "--max-num-iter",
                "50",
                "--tol",
                "0",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert re.search(r"DEBUG corticonf\.models\.cdd: CDD iteration 50: max change", err), err


def test_configure_replaces_its_handler():
    from corticonf.pipeline.cli._logging import configure

    configure("x")
    configure("y", verbose=True)
    root = logging.getLogger("corticonf")
    ours = [h for h in root.handlers if type(h) is logging.StreamHandler]
    assert len(ours) == 1 and root.level == logging.DEBUG
    configure("z")
    assert root.level == logging.INFO
