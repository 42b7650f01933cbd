"""``corticonf BIDS_DIR OUTPUT_DIR {participant,group}``: the workflow as a BIDS App.

The convention of the field's pipelines (fMRIPrep, MRIQC, QSIPrep, hippunfold; Gorgolewski et
al. 2017, PLoS Comput Biol 13:e1005209): two folders and the analysis level, then options.
``participant`` runs the per-subject chain and the subject QC pages, ``group`` the study
summary; ``participant group`` both.

It runs the workflow shipped inside the package (the wheel carries ``Snakefile``,
``workflow/`` and ``profiles/``, see ``setup.py``; an editable install uses the checkout's)
in this process through Snakemake's Python API: ``snakemake.cli.parse_args`` reads the
command line the app composes (so a ``--cluster-profile``'s executor and its plugin settings
are read exactly as ``snakemake --profile`` reads them, and the Snakemake command line this
is equivalent to is logged), and ``snakemake.cli.args_to_api`` drives ``snakemake.api``'s
``SnakemakeApi`` -> ``workflow`` -> ``dag`` -> ``execute_workflow``. The app's settings reach
the workflow as a YAML config file written beside the logs (``logs/app/config.yaml``), after
the user's ``--config FILE``: nested keys and exact types, no ``--config`` strings.

Bad arguments (a folder that is not there, a BIDS_DIR without ``dataset_description.json``,
a participant or session label that is not in the data, a config file the workflow's schema
refuses) are refused before anything runs: one line, exit status 2.

snakebids (hippunfold's front) was considered: 0.15 declares ``snakemake>=7.18.2``, drives
``snakemake.cli.main`` the same way, but pins pybids ~= 0.21 and brings copier and boutiques;
its input generation (pybids queries of a raw dataset) does not find surfaces the way
:mod:`corticonf.pipeline.dataset` does, so this thin front is the project's own.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import sysconfig
from pathlib import Path

from corticonf import __version__
from corticonf.errors import InputError

#: the analysis levels, and the workflow's target rule of each (Snakefile)
LEVELS = {"participant": "participant_level", "group": "group_level"}
#: the rules a ``group``-only run may run (the study summary and the dataset's files)
GROUP_RULES = ("group_level", "summary", "dataset_description", "bidsignore")
#: profiles shipped with the workflow (``profiles/<name>/config.yaml``)
PROFILES_DIR = "profiles"
EXIT_BAD_INPUT = 2

__all__ = ["LEVELS", "build_parser", "is_app_call", "main", "snakemake_argv", "workflow_root"]


def is_app_call(argv: list[str]) -> bool:
    """Whether ``argv`` is the BIDS-App form: two folders, then an analysis level.

    The level decides, not the first word, so ``corticonf clean out participant`` (a BIDS
    folder named ``clean``) is the app and ``corticonf clean in.gii -o out.gii`` the stage;
    an existing folder that is no stage name, then anything but a level, is the app too
    (refused by its parser in one line).
    """
    if len(argv) < 2 or argv[0].startswith("-") or argv[1].startswith("-"):
        return False
    if len(argv) >= 3 and argv[2] in LEVELS:
        return True
    from corticonf.pipeline.cli import STAGES

    # an existing folder that is no stage, then a second word: the app form with a wrong or
    # missing level (its parser says so in one line)
    return argv[0] not in STAGES and os.path.isdir(argv[0])


def workflow_root() -> Path:
    """The folder holding the workflow's ``Snakefile``, ``workflow/`` and ``profiles/``.

    The copy inside the installed package (``corticonf/_workflow``, put there by the wheel
    build), else the checkout this module lies in (an editable install).
    """
    package = Path(__file__).resolve().parents[2]
    for root in (package / "_workflow", package.parent):
        if (root / "Snakefile").is_file() and (root / "workflow" / "rules").is_dir():
            return root
    raise InputError(
        "this corticonf installation holds no workflow (corticonf/_workflow/Snakefile): "
        "reinstall it with pip install 'corticonf[workflow]'"
    )


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors in one line (``corticonf: error: ...``), exit status 2."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        print(
            f"corticonf: error: {message} (see corticonf BIDS_DIR OUTPUT_DIR participant --help)",
            file=sys.stderr,
        )
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    """The BIDS-App command line."""
    p = _OneLineParser(
        prog="corticonf",
        usage="corticonf BIDS_DIR OUTPUT_DIR {participant,group} [group] [options]",
        description="Run the corticonf workflow as a BIDS App: surfaces from an fMRIPrep-style "
        "derivatives dataset (BIDS_DIR, sub-*/[ses-*/]anat/*_hemi-{L,R}_white.surf.gii) or a "
        "FreeSurfer SUBJECTS_DIR (--freesurfer-dir), outputs as a BIDS derivatives dataset "
        "in OUTPUT_DIR with the QC pages in OUTPUT_DIR/reports.",
    )
    p.add_argument("bids_dir", metavar="BIDS_DIR", help="the input BIDS dataset")
    p.add_argument("output_dir", metavar="OUTPUT_DIR", help="the derivatives folder to write")
    p.add_argument(
        "analysis_level",
        metavar="{participant,group}",
        nargs="+",
        choices=list(LEVELS),
        help="participant: the per-subject chain and QC pages; group: the study summary "
        "(both: participant group)",
    )
    p.add_argument(
        "--participant-label",
        "--participant_label",
        nargs="+",
        metavar="LABEL",
        default=[],
        help="only these participants (labels with or without sub-; default: all)",
    )
    p.add_argument(
        "--session-label",
        "--session_label",
        nargs="+",
        metavar="LABEL",
        default=[],
        help="only these sessions (labels with or without ses-; default: all)",
    )
    p.add_argument(
        "-w",
        "--work-dir",
        help="Snakemake's working folder (its .snakemake/ metadata: locks, incomplete "
        "markers); default OUTPUT_DIR",
    )
    p.add_argument(
        "--nprocs",
        "--n_cpus",
        "--nthreads",
        type=int,
        help="CPU cores to use at most (default: all this process may use)",
    )
    p.add_argument(
        "--config",
        metavar="FILE",
        help="a YAML file with the workflow's config keys (workflow/config/config.yaml; "
        "nested blocks as there); the folders and labels above override its own",
    )
    p.add_argument(
        "--freesurfer-dir",
        "--fs-subjects-dir",
        metavar="SUBJECTS_DIR",
        help="take the surfaces from this FreeSurfer SUBJECTS_DIR (surf/?h.white) instead of "
        "BIDS_DIR",
    )
    p.add_argument(
        "--cluster-profile",
        metavar="NAME",
        help="a Snakemake profile: one shipped with corticonf (slurm, cluster-generic), a "
        "folder holding config.yaml, or a profile name Snakemake finds",
    )
    p.add_argument("-n", "--dry-run", action="store_true", help="show what would run, run nothing")
    p.add_argument("--version", action="version", version=f"corticonf {__version__}")
    return p


def _fail(message: str) -> int:
    print(f"corticonf: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _folder(path: str, what: str) -> Path:
    folder = Path(path).expanduser()
    if not folder.exists():
        raise InputError(f"{what} not found", folder)
    if not folder.is_dir():
        raise InputError(f"{what} is not a folder", folder)
    return folder.resolve()


def _strip(label: str, prefix: str) -> str:
    from corticonf.io.bids import is_label

    body = label[len(prefix) :] if label.startswith(prefix) else label
    if not is_label(body):
        raise InputError(f"{label!r} is not a BIDS label (letters and digits only)")
    return body


def _subjects(args, source: Path, freesurfer: bool) -> list[str]:
    """The workflow's ``subjects`` for the labels asked for (stems when sessions are asked),
    refusing a label that is not in the data."""
    from corticonf.pipeline.dataset import discover_bids, discover_freesurfer

    discover = discover_freesurfer if freesurfer else discover_bids
    items = discover(source)
    labels = [_strip(lab, "sub-") for lab in args.participant_label]
    present = sorted({i.subject for i in items if i.subject})
    for lab in labels:
        if lab not in present:
            shown = ", ".join(present[:10]) + (" ..." if len(present) > 10 else "")
            raise InputError(
                f"--participant-label {lab}: no such participant (found: {shown or 'none'})",
                source,
            )
    sessions = [_strip(s, "ses-") for s in args.session_label]
    if not sessions:
        return labels
    chosen = [i for i in items if i.subject and (not labels or i.subject in labels)]
    stems: list[str] = []
    for ses in sessions:
        found = sorted({i.stem for i in chosen if i.session == ses and i.stem})
        if not found:
            raise InputError(
                f"--session-label {ses}: no such session for these participants", source
            )
        stems += [s for s in found if s not in stems]
    return stems


def _profile(name: str, root: Path) -> Path | str:
    shipped = root / PROFILES_DIR / name
    if (shipped / "config.yaml").is_file():
        return shipped
    from snakemake.cli import get_profile_dir

    if get_profile_dir(name) is None:
        raise InputError(
            "no such Snakemake profile (shipped: "
            + ", ".join(sorted(p.name for p in (root / PROFILES_DIR).iterdir() if p.is_dir()))
            + "; or a folder holding config.yaml)",
            name,
        )
    return name


def _load_config(path: str) -> dict:
    import yaml

    file = Path(path).expanduser()
    if not file.is_file():
        raise InputError("config file not found", file)
    try:
        payload = yaml.safe_load(file.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"unreadable YAML: {' '.join(str(exc).split())}", file) from exc
    if not isinstance(payload, dict):
        raise InputError("not a mapping of the workflow's config keys", file)
    return payload


def _validate_config(config: dict, root: Path, where: Path | str) -> None:
    """The workflow's own schema check, up front: one line instead of a Snakemake error."""
    import jsonschema
    import yaml

    schema = yaml.safe_load((root / "workflow" / "schemas" / "config.schema.yaml").read_text())
    try:
        jsonschema.validate(config, schema)
    except jsonschema.ValidationError as exc:
        key = ".".join(str(k) for k in exc.absolute_path) or "(top level)"
        raise InputError(f"config {key}: {exc.message}", where) from exc


def _cores(nprocs: int | None) -> int:
    if nprocs is not None:
        if nprocs < 1:
            raise InputError(f"--nprocs must be at least 1, got {nprocs}")
        return nprocs
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _check_participant_level(out: Path, reports: Path, subjects: list[str]) -> None:
    """Refuse ``group`` alone until the participant level has run: the validation table
    (``inputs.json``) and a QC page for every valid participant it lists (of ``subjects``,
    labels or stems, when given)."""
    import json

    table = out / "inputs.json"
    if not table.is_file():
        raise InputError(
            "no participant-level results (inputs.json): run the participant level first "
            "(corticonf BIDS_DIR OUTPUT_DIR participant), or both (participant group)",
            out,
        )
    try:
        entries = json.loads(table.read_text())["inputs"]
        stems = sorted(
            {
                e["stem"]
                for e in entries
                if e["ok"] and (not subjects or e["subject"] in subjects or e["stem"] in subjects)
            }
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"unreadable participant-level table ({exc})", table) from None
    missing = [s for s in stems if not (reports / f"{s}.html").is_file()]
    if missing:
        shown = ", ".join(missing[:5]) + (
            f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        )
        raise InputError(
            f"group level: no participant-level QC page for {shown}: run the participant level "
            "for them first, or both levels (participant group)",
            reports,
        )


def snakemake_argv(args: argparse.Namespace) -> tuple[list[str], dict, Path]:
    """The Snakemake command line the app runs, the config it passes, and its config file.

    Checks every argument first (:class:`~corticonf.errors.InputError`, one line).
    """
    root = workflow_root()
    bids = _folder(args.bids_dir, "BIDS_DIR")
    if not (bids / "dataset_description.json").is_file():
        raise InputError("not a BIDS dataset (no dataset_description.json)", bids)
    freesurfer = _folder(args.freesurfer_dir, "--freesurfer-dir") if args.freesurfer_dir else None
    out = Path(args.output_dir).expanduser().resolve()
    if out == bids or (freesurfer is not None and out == freesurfer):
        raise InputError("OUTPUT_DIR must not be the input folder itself", out)
    user = _load_config(args.config) if args.config else {}
    source = freesurfer or bids
    config = {
        **user,
        "bids_dir": "" if freesurfer else str(bids),
        "freesurfer_dir": str(freesurfer) if freesurfer else "",
        "output_dir": str(out),
        "subjects": _subjects(args, source, freesurfer is not None) or user.get("subjects", []),
    }
    _validate_config(config, root, args.config or "the app's options")
    work = Path(args.work_dir).expanduser().resolve() if args.work_dir else out
    config_file = out / "logs" / "app" / "config.yaml"
    levels = list(dict.fromkeys(args.analysis_level))
    argv = [LEVELS[level] for level in levels]
    if levels == ["group"]:
        reports = Path(config.get("report_dir") or out / "reports")
        _check_participant_level(out, reports, config["subjects"])
        # the participant level's jobs are done: only the study-level rules may run (a
        # changed discovery fingerprint or a newer input must not re-run the chain here)
        argv += ["--allowed-rules", *GROUP_RULES]
    argv += ["--snakefile", str(root / "Snakefile"), "--directory", str(work)]
    argv += ["--cores", str(_cores(args.nprocs))]
    argv += ["--workflow-profile", str(root / PROFILES_DIR / "default")]
    if args.cluster_profile:
        argv += ["--profile", str(_profile(args.cluster_profile, root))]
    if args.dry_run:
        argv.append("--dry-run")
    argv += ["--configfile", str(config_file)]
    return argv, config, config_file


def _write_config(path: Path, config: dict) -> None:
    import yaml

    from corticonf.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        Path(tmp).write_text(
            "# written by corticonf BIDS_DIR OUTPUT_DIR ...: the workflow config of the last run\n"
            + yaml.safe_dump(config, sort_keys=False)
        )


def main(argv: list[str]) -> int:
    """Run the BIDS-App form; the exit status (0 done, 1 a job failed, 2 bad arguments)."""
    from corticonf.errors import MissingExtraError, require_extra

    args = build_parser().parse_args(argv)
    try:
        require_extra("workflow", "snakemake", "jsonschema", "yaml", command="corticonf")
        smk_argv, config, config_file = snakemake_argv(args)
        _write_config(config_file, config)
    except MissingExtraError as exc:
        print(
            str(exc).replace("corticonf needs", "corticonf BIDS_DIR OUTPUT_DIR needs"),
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except InputError as exc:
        return _fail(str(exc))
    except OSError as exc:  # the output folder cannot be made
        return _fail(f"{exc.filename or args.output_dir}: {exc.strerror or exc}")
    # the rules call `corticonf` from the environment: this installation's, found first
    scripts = sysconfig.get_path("scripts")
    os.environ["PATH"] = os.pathsep.join([scripts, os.environ.get("PATH", "")])
    print(f"corticonf: running snakemake {shlex.join(smk_argv)}", file=sys.stderr, flush=True)
    from snakemake.cli import args_to_api, parse_args

    parser, smk_args = parse_args(smk_argv)
    return 0 if args_to_api(smk_args, parser) else 1
