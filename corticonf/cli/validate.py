"""``corticonf validate``: find a study's inputs and check each hemisphere before processing."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser(
        "validate",
        help="discover subjects in a SUBJECTS_DIR or BIDS derivatives tree and check their inputs",
        description="Writes a JSON list with one entry per subject and hemisphere (input paths, "
        "ok, error, topology) and, for each failure, "
        "<failures>/sub-S_hemi-H.validate.error.txt holding the one-line error. Bad subjects "
        "never stop the batch: exit status 0 unless no hemisphere at all was found.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--freesurfer-dir", help="FreeSurfer SUBJECTS_DIR")
    src.add_argument("--bids-dir", help="fMRIPrep-style derivatives with *_hemi-?_white.surf.gii")
    p.add_argument("--subjects", nargs="*", help="only these subjects (labels, sub- optional)")
    p.add_argument("--hemispheres", nargs="*", choices=["L", "R"])
    p.add_argument("-o", "--output", required=True, help="JSON table of inputs")
    p.add_argument("--failures", required=True, help="folder for per-hemisphere error files")
    p.add_argument(
        "--require-cortex-label",
        action="store_true",
        help="fail hemispheres without a cortex label (when the workflow parametrizes the "
        "cortex only, with the medial wall removed)",
    )
    p.set_defaults(func=run)
    return p


def run(args) -> None:
    import os
    from pathlib import Path

    from corticonf import sidecars
    from corticonf.dataset import discover_bids, discover_freesurfer, validate_input
    from corticonf.errors import SurfaceInputError
    from corticonf.io import atomic_path

    if args.freesurfer_dir:
        items = discover_freesurfer(args.freesurfer_dir, args.subjects, args.hemispheres)
        root = args.freesurfer_dir
    else:
        items = discover_bids(args.bids_dir, args.subjects, args.hemispheres)
        root = args.bids_dir
    if not items:
        raise SurfaceInputError(root, "no subject with a white surface found")
    failures = Path(args.failures)
    failures.mkdir(parents=True, exist_ok=True)
    table = []
    for item in items:
        result = validate_input(item, require_cortex_label=args.require_cortex_label)
        entry = {**item.as_dict(), **result}
        table.append(entry)
        error_file = failures / f"{item.key}.validate.error.txt"
        if result["ok"]:
            if error_file.exists():
                os.unlink(error_file)
        else:
            with atomic_path(error_file) as tmp:
                Path(tmp).write_text(f"corticonf validate: error: {result['error']}\n")
    sidecars.write(args.output, "validate", inputs=table)
