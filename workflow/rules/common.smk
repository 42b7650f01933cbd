# Paths, wildcards and input lookups shared by every rule. Wiring only: all numerics live in
# the corticonf package and run through its command line.
import json
import os
import sys

OUT = os.path.normpath(config["output_dir"])
REPORTS = os.path.normpath(config["report_dir"])
# the same interpreter that runs Snakemake, so rules never pick up another corticonf on PATH
CORTICONF = f'"{sys.executable}" -m corticonf'
SAMPLE_MODE = not config["freesurfer_dir"] and not config["bids_dir"]
SAMPLE_DIR = f"{OUT}/sourcedata/freesurfer"
FAILURES = f"{OUT}/failures"
ENV = "../envs/corticonf.yaml"
SAMPLE_SUBJECT = "sample"

wildcard_constraints:
    subject="[A-Za-z0-9]+",
    hemi="[LR]",

ANAT = f"{OUT}/sub-{{subject}}/anat/sub-{{subject}}_hemi-{{hemi}}"
LOG = f"{OUT}/logs/{{rule}}/sub-{{subject}}_hemi-{{hemi}}.log"
BENCH = f"{OUT}/benchmarks/{{rule}}/sub-{{subject}}_hemi-{{hemi}}.tsv"


def stage_cli(wildcards):
    """The command line of a per-hemisphere (or per-subject) job, recording its failure in
    FAILURES so the study summary can list it even when the job stops the subject."""
    hemi = f"_hemi-{wildcards.hemi}" if "hemi" in wildcards.keys() else ""
    record = f"{FAILURES}/sub-{wildcards.subject}{hemi}"
    return f"{CORTICONF} --record-failure '{record}'"


def deriv(desc_suffix):
    """Derivative path pattern: deriv('desc-clean_white.surf.gii')."""
    return f"{ANAT}_{desc_suffix}"


def log_path(rule_name):
    return LOG.replace("{rule}", rule_name)


def bench_path(rule_name):
    return BENCH.replace("{rule}", rule_name)


def inputs_table():
    """Entries of the validation checkpoint (one per subject and hemisphere)."""
    with open(checkpoints.validate.get().output.table) as fh:
        return json.load(fh)["inputs"]


def good_inputs():
    return [e for e in inputs_table() if e["ok"]]


def entry(wildcards):
    for e in inputs_table():
        if e["subject"] == wildcards.subject and e["hemi"] == wildcards.hemi:
            return e
    raise ValueError(f"no input for sub-{wildcards.subject} hemi-{wildcards.hemi}")


def reference(kind):
    """Input function: the subject's FreeSurfer map (curv / sulc), or nothing if absent."""

    def lookup(wildcards):
        path = entry(wildcards).get(kind)
        return [path] if path else []

    return lookup


def reference_flag(flag, kind):
    """Command-line option pointing at a reference map, or '' when the subject has none."""

    def lookup(wildcards, input):
        path = entry(wildcards).get(kind)
        return f"{flag} '{path}'" if path else ""

    return lookup


def hemi_outputs(subject, hemi):
    """Every per-hemisphere derivative the pipeline makes for one good hemisphere."""
    e = next(x for x in good_inputs() if x["subject"] == subject and x["hemi"] == hemi)
    fill = dict(subject=subject, hemi=hemi)
    paths = [
        deriv(name).format(**fill)
        for name in (
            "desc-clean_white.surf.gii",
            "desc-mean_curv.shape.gii",
            "desc-conformal_param.npz",
            "desc-inpainted_curv.shape.gii",
            "desc-rof_curv.shape.gii",
            "desc-sulci_mask.label.gii",
        )
    ]
    for kind in ("curv", "sulc"):
        if e.get(kind):
            paths.append(deriv(f"desc-freesurfer_{kind}.shape.gii").format(**fill))
    return paths


def subject_pages(wildcards=None):
    subjects = sorted({e["subject"] for e in good_inputs()})
    return [f"{REPORTS}/sub-{s}.html" for s in subjects]


def all_targets(wildcards):
    return subject_pages() + [f"{REPORTS}/summary.html", f"{OUT}/dataset_description.json"]


def validate_source(wildcards):
    if SAMPLE_MODE:
        return f"--freesurfer-dir '{SAMPLE_DIR}'"
    if config["freesurfer_dir"]:
        return f"--freesurfer-dir '{config['freesurfer_dir']}'"
    return f"--bids-dir '{config['bids_dir']}'"


def validate_filters(wildcards):
    parts = []
    if config["subjects"]:
        parts.append("--subjects " + " ".join(config["subjects"]))
    parts.append("--hemispheres " + " ".join(config["hemispheres"]))
    if config["parametrize"]["cortex_mask"]:
        parts.append("--require-cortex-label")
    return " ".join(parts)


def grid_flags(wildcards):
    """Grid options of the parametrize stage from the config's ``grid`` block."""
    g = config["grid"]
    flags = f"--max-cells {g['max_cells']} --transfer {g['transfer']}"
    if g["resolution"] is not None:
        flags += f" --resolution {g['resolution']}"
    return flags


def cdd_flags(wildcards):
    """Command-line options of the inpaint stage from the config's ``inpaint`` block."""
    c = config["inpaint"]
    flags = f"--p {c['p']} --dt {c['dt']} --tol {c['tol']} --max-num-iter {c['max_num_iter']}"
    if c["kappa_scale"] is not None:
        flags += f" --kappa-scale {c['kappa_scale']}"
    return flags


def cortex_mask_input(wildcards):
    """The hemisphere's cortex label when the config parametrizes the cortex only."""
    if not config["parametrize"]["cortex_mask"]:
        return []
    return [entry(wildcards)["cortex_label"]]


def cortex_mask_flag(wildcards, input):
    """``--mask`` options of the parametrize stage (disk-type surface: the cortex)."""
    if not config["parametrize"]["cortex_mask"]:
        return ""
    return f"--mask '{input.mask[0]}' --vertex-map '{input.vertex_map}'"


def subject_inputs(wildcards):
    hemis = sorted(e["hemi"] for e in good_inputs() if e["subject"] == wildcards.subject)
    return [p for h in hemis for p in hemi_outputs(wildcards.subject, h)]
