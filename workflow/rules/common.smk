# Paths, wildcards and input lookups shared by every rule. Wiring only: all numerics live in
# the corticonf package and run through its command line.
import json
import sys

OUT = config["output_dir"].rstrip("/") or "."
REPORTS = config["report_dir"].rstrip("/") or "."
# the same interpreter that runs Snakemake, so rules never pick up another corticonf on PATH
CORTICONF = f'"{sys.executable}" -m corticonf'
SAMPLE_MODE = not config["freesurfer_dir"] and not config["bids_dir"]
SAMPLE_DIR = f"{OUT}/sourcedata/freesurfer"
SAMPLE_SUBJECT = "sample"

wildcard_constraints:
    subject="[A-Za-z0-9]+",
    hemi="[LR]",

ANAT = OUT + "/sub-{subject}/anat/sub-{subject}_hemi-{hemi}"
LOG = OUT + "/logs/{rule}/sub-{subject}_hemi-{hemi}.log"
BENCH = OUT + "/benchmarks/{rule}/sub-{subject}_hemi-{hemi}.tsv"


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
        )
    ]
    for kind in ("curv", "sulc"):
        if e.get(kind):
            paths.append(deriv(f"desc-freesurfer_{kind}.shape.gii").format(**fill))
    return paths


def subject_pages():
    subjects = sorted({e["subject"] for e in good_inputs()})
    return [f"{REPORTS}/sub-{s}.html" for s in subjects]


def all_targets(wildcards):
    return subject_pages() + [f"{REPORTS}/summary.html", f"{OUT}/dataset_description.json"]
