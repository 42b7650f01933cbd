"""``corticonf BIDS_DIR OUTPUT_DIR {participant,group}``: the BIDS-App front of the workflow.

Bad arguments are refused in one line (exit 2) before anything runs; the analysis level, not
the first word, tells the app from a stage; a dry run composes the packaged workflow; and one
real run of a two-subject FreeSurfer study (tiny icospheres) gives the pages, a BIDS
derivatives dataset (checked against the BIDS schema through the ``bids-validator`` package,
the rules below) and the FreeSurfer-native files, which load back with nibabel equal to the
GIFTI outputs.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import nibabel.freesurfer as nfs
import numpy as np
import pytest
import trimesh

from corticonf.io import freesurfer, gifti, load_map
from corticonf.pipeline.cli.app import is_app_call, snakemake_argv, workflow_root

# the rules call `corticonf` from the environment: this interpreter's
ENV = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}


def app(*args, cwd=None, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "corticonf", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=ENV,
    )


def _one_line(proc: subprocess.CompletedProcess, *needles: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("corticonf: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def _sphere(radius=50.0):
    m = trimesh.creation.icosphere(3, radius=radius)
    V = np.asarray(m.vertices) * (1 + 0.08 * np.sin(3 * np.asarray(m.vertices)[:, :1] / radius))
    return V, np.asarray(m.faces)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A raw BIDS dataset (its description and two subjects) and the subjects' FreeSurfer
    SUBJECTS_DIR (left hemispheres, with sulc), as a lab has them."""
    root = tmp_path_factory.mktemp("study")
    bids = root / "raw bids"
    bids.mkdir()
    (bids / "dataset_description.json").write_text(
        json.dumps({"Name": "two spheres", "BIDSVersion": "1.9.0"})
    )
    subjects = root / "subjects"
    for i, label in enumerate(("01", "02")):
        (bids / f"sub-{label}" / "anat").mkdir(parents=True)
        surf = subjects / f"sub-{label}" / "surf"
        surf.mkdir(parents=True)
        V, F = _sphere(50.0 + 5 * i)
        freesurfer.write_geometry(surf / "lh.white", V, F)
        freesurfer.write_morph(surf / "lh.sulc", V[:, 2] / 50.0)
    return bids, subjects


def test_the_analysis_level_decides_between_app_and_stage():
    assert is_app_call(["clean", "out", "participant"])  # a BIDS folder named like a stage
    assert is_app_call(["bids", "out", "group", "--nprocs", "2"])
    assert not is_app_call(["clean", "in.surf.gii", "-o", "out.surf.gii"])
    assert not is_app_call(["--verbose", "clean", "in.surf.gii", "-o", "x"])
    assert not is_app_call(["sample", "-o", "participant"])
    # the workflow it runs is a whole one: Snakefile, rules, config, schema, profiles
    root = workflow_root()
    for rel in (
        "Snakefile",
        "workflow/rules/common.smk",
        "workflow/config/config.yaml",
        "workflow/schemas/config.schema.yaml",
        "profiles/default/config.yaml",
    ):
        assert (root / rel).is_file(), rel


def test_bad_arguments_get_one_line_and_exit_2(study, tmp_path):
    bids, subjects = study
    out = tmp_path / "out"
    _one_line(app(tmp_path / "nope", out, "participant"), "BIDS_DIR not found", "nope")
    not_bids = tmp_path / "plain folder"
    not_bids.mkdir()
    _one_line(app(not_bids, out, "participant"), "not a BIDS dataset", "dataset_description")
    _one_line(
        app(bids, out, "participant", "--freesurfer-dir", subjects, "--participant-label", "07"),
        "--participant-label 07: no such participant",
        "found: 01, 02",
    )
    _one_line(
        app(bids, out, "participant", "--freesurfer-dir", subjects, "--session-label", "1"),
        "--session-label 1: no such session",
    )
    _one_line(app(bids, out, "participant", "--freesurfer-dir", tmp_path / "x"), "not found")
    bad = tmp_path / "bad.yaml"
    bad.write_text("sulci:\n  mu_mm: -1\n")
    _one_line(
        app(bids, out, "participant", "--freesurfer-dir", subjects, "--config", bad),
        "config sulci.mu_mm",
        str(bad),
    )
    _one_line(app(bids, out, "participant", "--nprocs", "x"), "--nprocs")
    _one_line(app(bids, out, "everything"), "invalid choice")
    _one_line(app(bids, out, "participant", "--cluster-profile", "no-such-profile"), "profile")
    _one_line(app(bids, out, "group"), "no participant-level results", "participant")
    assert not out.exists()  # nothing was written for a refused command


def test_command_line_composes_the_packaged_workflow(study, tmp_path):
    from corticonf.pipeline.cli.app import build_parser

    bids, subjects = study
    out = tmp_path / "out"
    args = build_parser().parse_args(
        [
            str(bids),
            str(out),
            "participant",
            "group",
            "--participant_label",
            "sub-02",
            "--freesurfer-dir",
            str(subjects),
            "--nprocs",
            "3",
            "-w",
            str(tmp_path / "w"),
            "--cluster-profile",
            "slurm",
            "--dry-run",
        ]
    )
    argv, config, config_file = snakemake_argv(args)
    assert argv[:2] == ["participant_level", "group_level"]
    assert argv[argv.index("--snakefile") + 1] == str(workflow_root() / "Snakefile")
    assert argv[argv.index("--cores") + 1] == "3" and "--dry-run" in argv
    assert argv[argv.index("--directory") + 1] == str((tmp_path / "w").resolve())
    assert argv[argv.index("--profile") + 1] == str(workflow_root() / "profiles" / "slurm")
    assert config["subjects"] == ["02"] and config["bids_dir"] == ""
    assert config["freesurfer_dir"] == str(subjects.resolve())
    assert config_file == out.resolve() / "logs" / "app" / "config.yaml"


def _bidsignored(rel: str, patterns: list[str]) -> bool:
    for pat in patterns:
        if pat.endswith("/") and (rel + "/").startswith(pat):
            return True
        if fnmatch.fnmatch(os.path.basename(rel), pat) or fnmatch.fnmatch(rel, pat):
            return True
    return False


def bids_derivative_problems(root: Path) -> list[str]:
    """What in ``root`` breaks these BIDS derivatives rules (empty: none):

    1. ``dataset_description.json`` has ``Name``, ``BIDSVersion``, ``DatasetType:
       "derivative"`` and ``GeneratedBy`` (a list of objects with ``Name``), the fields the
       BIDS schema requires of a derivative dataset.
    2. Every file not covered by the dataset's ``.bidsignore`` (dot-files are skipped, as the
       validators do) passes ``BIDSValidator().is_bids`` (the top-level and associated-data
       rules: ``sourcedata/``...), or is a derivative file named by the schema's rules:
       ``sub-<label>[/ses-<label>]/<datatype>/`` with a schema datatype, and
       ``<key>-<label>_..._<suffix><extension>`` whose keys are schema entities, each once, in
       the schema's entity order, starting with the folder's ``sub`` (and ``ses``), labels of
       letters and digits, the extension a schema extension or a GIFTI one of BEP011
       (``.surf.gii``, ``.shape.gii``: not yet in the schema).
    """
    import bidsschematools.schema
    from bids_validator import BIDSValidator

    schema = bidsschematools.schema.load_schema()
    order = list(schema.rules.entities)
    short = {schema.objects.entities[e].name: i for i, e in enumerate(order)}
    datatypes = {d.value for d in schema.objects.datatypes.values()}
    extensions = {x.value for x in schema.objects.extensions.values()} | {".surf.gii", ".shape.gii"}
    problems = []
    desc = json.loads((root / "dataset_description.json").read_text())
    if (
        desc.get("DatasetType") != "derivative"
        or not desc.get("BIDSVersion")
        or not desc.get("Name")
    ):
        problems.append(f"dataset_description.json: {desc}")
    if not desc.get("GeneratedBy") or not all(g.get("Name") for g in desc["GeneratedBy"]):
        problems.append("dataset_description.json: GeneratedBy without Name")
    ignore = [
        line.strip()
        for line in (root / ".bidsignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if not path.is_file() or any(part.startswith(".") for part in rel.split("/")):
            continue
        if _bidsignored(rel, ignore) or BIDSValidator().is_bids("/" + rel):
            continue
        m = re.fullmatch(r"(sub-[A-Za-z0-9]+)(?:/(ses-[A-Za-z0-9]+))?/([a-z]+)/([^/]+)", rel)
        if not m or m.group(3) not in datatypes:
            problems.append(f"{rel}: not in a sub-<label>[/ses-<label>]/<datatype> folder")
            continue
        name = m.group(4)
        stem, dot, _ = name.partition(".")
        ext = name[len(stem) :]
        *pairs, suffix = stem.split("_")
        keys = [p.partition("-")[0] for p in pairs]
        ok = (
            ext in extensions
            and re.fullmatch(r"[A-Za-z0-9]+", suffix)
            and all(re.fullmatch(r"[a-z]+-[A-Za-z0-9]+", p) for p in pairs)
            and all(k in short for k in keys)
            and [short[k] for k in keys] == sorted({short[k] for k in keys})
            and pairs[0] == m.group(1)
            and (m.group(2) is None or pairs[1] == m.group(2))
        )
        if not ok:
            problems.append(f"{rel}: not a BIDS derivative name")
    return problems


@pytest.mark.slow
def test_participant_and_group_on_a_freesurfer_study(study, tmp_path):
    """Both levels, FreeSurfer-native outputs asked for: the pages, the summary, a clean BIDS
    derivatives check, and annot / morph files that nibabel reads back equal to the GIFTI
    outputs. Run from a folder that is not the checkout."""
    bids, subjects = study
    out = tmp_path / "derivatives"
    cfg = tmp_path / "lab.yaml"
    cfg.write_text("hemispheres: [L]\nqc:\n  size: 64\noutputs:\n  freesurfer: true\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = app(
        bids,
        out,
        "participant",
        "group",
        "--freesurfer-dir",
        subjects,
        "--config",
        cfg,
        "--nprocs",
        "2",
        cwd=elsewhere,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "running snakemake participant_level group_level --snakefile" in proc.stderr
    for label in ("01", "02"):
        assert (out / "reports" / f"sub-{label}.html").stat().st_size > 5000
    assert "sub-02" in (out / "reports" / "summary.html").read_text()
    assert bids_derivative_problems(out) == []
    assert not list(subjects.rglob("*corticonf*"))  # the input's folder untouched

    for label in ("01", "02"):
        stem = out / f"sub-{label}" / "anat" / f"sub-{label}_hemi-L"
        fs = out / "freesurfer" / f"sub-{label}"
        n = len(nfs.read_geometry(subjects / f"sub-{label}" / "surf" / "lh.white")[0])
        labels, ctab, names = nfs.read_annot(fs / "label" / "lh.corticonf_sulci.annot")
        mask = np.rint(gifti.read_map(f"{stem}_desc-sulci_mask.label.gii")).astype(int)
        table = gifti.read_label_table(f"{stem}_desc-sulci_mask.label.gii")
        assert labels.shape == (n,) and mask.any()
        # the annotation's label names per vertex are the GIFTI label table's names
        annot_names = np.array([names[i].decode() for i in labels])
        gifti_names = np.array([{"???": "unknown"}.get(table[k], table[k]) for k in mask])
        np.testing.assert_array_equal(annot_names, gifti_names)
        for name, desc in (
            ("mean_curv", "desc-mean_curv"),
            ("sulci_levelset", "desc-sulci_levelset"),
        ):
            morph = nfs.read_morph_data(fs / "surf" / f"lh.corticonf.{name}")
            np.testing.assert_allclose(morph, load_map(f"{stem}_{desc}.shape.gii", n), rtol=1e-6)

    # the group level alone: the study summary only, the participant chain not re-run
    (out / "reports" / "summary.html").unlink()
    proc = app(bids, out, "group", "--freesurfer-dir", subjects, "--config", cfg, cwd=elsewhere)
    assert proc.returncode == 0, proc.stderr[-4000:]
    ran = {line.split()[-1].rstrip(":") for line in proc.stderr.splitlines() if "rule " in line}
    assert "summary" in ran and not ran & {"clean", "parametrize", "sulci", "qc", "validate"}
    assert "sub-02" in (out / "reports" / "summary.html").read_text()
    # ... and refused, in one line, for a participant whose page is missing
    (out / "reports" / "sub-02.html").unlink()
    _one_line(
        app(bids, out, "group", "--freesurfer-dir", subjects, "--config", cfg),
        "no participant-level QC page for sub-02",
    )
