# Paths, wildcards and input lookups shared by every rule. Wiring only: all numerics live in
# the corticonf package and run through its command line.
import hashlib
import json
import os
import shlex
import shutil
import sys

from corticonf.io.bids import FOLDER_PATTERN, STEM_PATTERN, stem_folder
from corticonf.pipeline.parameters.resources import job_resources

OUT = os.path.normpath(config["output_dir"])
# QC pages go under the output folder unless report_dir says otherwise (never the source tree)
REPORTS = os.path.normpath(config["report_dir"] or os.path.join(OUT, "reports"))
# `corticonf` from the job's environment: the active venv, or the rule's conda: env with
# --sdm conda (the interpreter running Snakemake is not used)
CORTICONF = "corticonf"
_DEPLOY = getattr(workflow, "deployment_settings", None)
if shutil.which(CORTICONF) is None and "conda" not in str(
    getattr(_DEPLOY, "deployment_method", "")
).lower():
    print(
        "corticonf workflow: warning: `corticonf` is not on PATH; activate the environment "
        "it is installed in (source .venv/bin/activate) or run with --sdm conda",
        file=sys.stderr,
    )
SAMPLE_MODE = not config["freesurfer_dir"] and not config["bids_dir"]
SAMPLE_DIR = f"{OUT}/sourcedata/freesurfer"
FAILURES = f"{OUT}/failures"
ENV = "../envs/corticonf.yaml"
SAMPLE_SUBJECT = "sample"


def q(path):
    """A path (or any value) quoted for the shell."""
    return shlex.quote(str(path))


wildcard_constraints:
    stem=STEM_PATTERN,
    folder=FOLDER_PATTERN,
    hemi="[LR]",


# <OUT>/sub-01[/ses-2]/anat/sub-01[_ses-2][_acq-x][_run-1]_hemi-L
ANAT = f"{OUT}/{{folder}}/anat/{{stem}}_hemi-{{hemi}}"
LOG = f"{OUT}/logs/{{rule}}/{{folder}}/{{stem}}_hemi-{{hemi}}.log"
BENCH = f"{OUT}/benchmarks/{{rule}}/{{folder}}/{{stem}}_hemi-{{hemi}}.tsv"


def stage_cli(wildcards, resources):
    """The command line of a per-hemisphere (or per-subject) job, recording its failure in
    FAILURES so the study summary can list it even when the job stops the subject, and ended
    at the job's runtime resource (a stage past its limit is a failure of that subject; the
    batch goes on)."""
    hemi = f"_hemi-{wildcards.hemi}" if "hemi" in wildcards.keys() else ""
    return (
        f"{CORTICONF} --record-failure {q(f'{FAILURES}/{wildcards.stem}{hemi}')} "
        f"--time-limit {resources.runtime}"
    )


def hemi_vertices(wildcards):
    """Vertices of the job's hemisphere, as the validation checkpoint counted them."""
    return int(entry(wildcards).get("topology", {}).get("n_vertices") or 163842)


def subject_vertices(wildcards):
    """Vertices of all the good hemispheres of the job's subject (its QC page)."""
    t = table()
    hemis = t.hemis.get(wildcards.stem, [])
    n = [t.good[(wildcards.stem, h)].get("topology", {}).get("n_vertices") for h in hemis]
    return int(sum(v or 163842 for v in n) or 163842)


def study_vertices(wildcards):
    """Vertices of every good hemisphere of the study (the summary reads them all)."""
    n = [e.get("topology", {}).get("n_vertices") or 163842 for e in table().good_entries]
    return int(sum(n) or 163842)


def largest_hemi_vertices(wildcards):
    """Vertices of the study's largest good hemisphere (the summary holds one at a time)."""
    n = [e.get("topology", {}).get("n_vertices") or 163842 for e in table().good_entries]
    return int(max(n, default=163842))


def scaled_mem(rule_name, vertices=hemi_vertices):
    """``mem_mb`` of a job of ``rule_name``: measured, scaled by its mesh size
    (corticonf.pipeline.parameters.resources)."""
    return lambda wildcards, attempt: job_resources(rule_name, vertices(wildcards), attempt)[
        "mem_mb"
    ]


def scaled_runtime(rule_name, vertices=hemi_vertices):
    """``runtime`` (minutes) of a job of ``rule_name``, likewise."""
    return lambda wildcards, attempt: job_resources(rule_name, vertices(wildcards), attempt)[
        "runtime"
    ]


def deriv(desc_suffix):
    """Derivative path pattern: deriv('desc-clean_white.surf.gii')."""
    return f"{ANAT}_{desc_suffix}"


def log_path(rule_name):
    return LOG.replace("{rule}", rule_name)


def bench_path(rule_name):
    return BENCH.replace("{rule}", rule_name)


_TABLE_CACHE = {}


class _Table:
    """The validation table and the lookups every job's input functions make, built once per
    version of the file so that each lookup is O(1): ``entries`` (as written), ``by_key``
    ((stem, hemi) -> the first entry, as a scan would find), ``good`` ((stem, hemi) -> the
    first good entry), ``hemis`` (stem -> its good hemispheres, sorted) and ``stems`` (the
    good stems, sorted)."""

    def __init__(self, entries):
        self.entries = entries
        self.good_entries = [e for e in entries if e["ok"]]
        self.by_key = {}
        self.good = {}
        for e in entries:
            self.by_key.setdefault((e.get("stem"), e["hemi"]), e)
        for e in self.good_entries:
            self.good.setdefault((e["stem"], e["hemi"]), e)
        hemis = {}
        for e in self.good_entries:
            hemis.setdefault(e["stem"], []).append(e["hemi"])
        self.hemis = {stem: sorted(hs) for stem, hs in hemis.items()}
        self.stems = sorted(self.hemis)


def table():
    """The validation checkpoint's table (one entry per subject/session and hemisphere), read
    once per version of the file (cached by path, mtime and size): every job's input functions
    ask, so a large study's dry run would otherwise spend much of its time re-reading it
    (reports/batch.md).
    ``checkpoints.validate.get()`` is still called each time: it is what makes Snakemake wait
    for (and re-evaluate jobs after) a discovery that has to run first."""
    path = checkpoints.validate.get().output.table
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_mtime_ns, st.st_size)
    cached = _TABLE_CACHE.get(key)
    if cached is None:
        with open(path) as fh:
            cached = _Table(json.load(fh)["inputs"])
        _TABLE_CACHE.clear()
        _TABLE_CACHE[key] = cached
    return cached


def inputs_table():
    """Entries of the validation checkpoint, as written."""
    return table().entries


def good_inputs():
    return table().good_entries


def entry(wildcards):
    e = table().by_key.get((wildcards.stem, wildcards.hemi))
    if e is None:
        raise ValueError(f"no input for {wildcards.stem} hemi-{wildcards.hemi}")
    return e


def reference(kind):
    """Input function: the subject's FreeSurfer map (curv / sulc) or cortex label
    (cortex_label), or nothing if absent (or dropped by validation)."""

    def lookup(wildcards):
        path = entry(wildcards).get(kind)
        return [path] if path else []

    return lookup


def reference_flag(flag, kind):
    """Command-line option pointing at a reference map, or '' when the subject has none."""

    def lookup(wildcards, input):
        path = entry(wildcards).get(kind)
        return f"{flag} {q(path)}" if path else ""

    return lookup


def hemi_outputs(stem, hemi):
    """Every per-hemisphere derivative the pipeline makes for one good hemisphere."""
    e = table().good[(stem, hemi)]
    fill = dict(folder=e["folder"], stem=stem, hemi=hemi)
    paths = [
        deriv(name).format(**fill)
        for name in (
            "desc-clean_white.surf.gii",
            "desc-mean_curv.shape.gii",
            "desc-multiscale_curv.shape.gii",
            "desc-conformal_param.npz",
            "desc-inpainted_curv.shape.gii",
            "desc-rof_curv.shape.gii",
            "desc-sulci_mask.label.gii",
        )
    ]
    for kind in ("curv", "sulc"):
        if e.get(kind):
            paths.append(deriv(f"desc-freesurfer_{kind}.shape.gii").format(**fill))
    if config["fluid"]["enabled"]:  # optional surface flow (workflow/rules/fluid.smk)
        paths += [deriv(n).format(**fill) for n in ("desc-fluid_dye.gif", "desc-fluid_dye.json")]
    return paths


def subject_pages(wildcards=None):
    stems = table().stems
    return [f"{REPORTS}/{s}.html" for s in stems]


# FreeSurfer-native outputs (workflow/rules/freesurfer.smk): only in a FreeSurfer run
FS_OUT = os.path.normpath(
    config["outputs"]["freesurfer_folder"] or os.path.join(OUT, "freesurfer")
)
FS_RUN = SAMPLE_MODE or bool(config["freesurfer_dir"])
if config["outputs"]["freesurfer"] and not FS_RUN:
    print(
        "corticonf workflow: warning: outputs.freesurfer is for a freesurfer_dir run; "
        "a bids_dir run writes GIFTI only",
        file=sys.stderr,
    )
if config["outputs"]["freesurfer"] and config["freesurfer_dir"]:
    _src = os.path.abspath(config["freesurfer_dir"]).rstrip(os.sep) + os.sep
    if (os.path.abspath(FS_OUT) + os.sep).startswith(_src):
        raise ValueError(
            f"outputs.freesurfer_folder {FS_OUT} lies inside freesurfer_dir: choose another "
            "folder (the input's own files are never written)"
        )


# <desc>_<suffix> of the GIFTI map -> <name> of surf/?h.corticonf.<name>
FREESURFER_MAPS = {
    "mean_curv": "desc-mean_curv.shape.gii",
    "inpainted_curv": "desc-inpainted_curv.shape.gii",
    "rof_curv": "desc-rof_curv.shape.gii",
    "sulci_levelset": "desc-sulci_levelset.shape.gii",
}
_FS_HEMI = {"L": "lh", "R": "rh"}


def freesurfer_entry(wildcards):
    """The table entry of FreeSurfer subject folder ``fs_subject``, hemisphere ``fs_hemi``."""
    hemi = {"lh": "L", "rh": "R"}[wildcards.fs_hemi]
    for e in good_inputs():
        if e["hemi"] == hemi and os.path.basename(e["source"]) == wildcards.fs_subject:
            return e
    raise ValueError(f"no input for FreeSurfer subject {wildcards.fs_subject} {hemi}")


def freesurfer_deriv(*names):
    """Input function: the hemisphere's GIFTI derivatives ``names``."""

    def lookup(wildcards):
        e = freesurfer_entry(wildcards)
        fill = dict(folder=e["folder"], stem=e["stem"], hemi=e["hemi"])
        return [deriv(name).format(**fill) for name in names]

    return lookup


def freesurfer_cli(wildcards, resources):
    """``corticonf`` with the hemisphere's failure record and the job's time limit."""
    record = os.path.join(FAILURES, freesurfer_entry(wildcards)["key"])
    return f"{CORTICONF} --record-failure {q(record)} --time-limit {resources.runtime}"


def freesurfer_outputs():
    """The FreeSurfer-native files of every good hemisphere (outputs.freesurfer), else []."""
    if not (config["outputs"]["freesurfer"] and FS_RUN):
        return []
    out = []
    for e in good_inputs():
        fill = dict(fs_subject=os.path.basename(e["source"]), fs_hemi=_FS_HEMI[e["hemi"]])
        out += [p.format(**fill) for p in rules.freesurfer.output]
    return out


def participant_targets(wildcards):
    """The BIDS-App participant level: every subject's chain, page and FreeSurfer-native
    outputs (when asked), and the derivatives' description."""
    return (
        subject_pages()
        + freesurfer_outputs()
        + [f"{OUT}/dataset_description.json", f"{OUT}/.bidsignore"]
    )


def group_targets(wildcards):
    """The BIDS-App group level: the study summary (and what it reads)."""
    return [f"{REPORTS}/summary.html", f"{OUT}/dataset_description.json", f"{OUT}/.bidsignore"]


def all_targets(wildcards):
    return participant_targets(wildcards) + [f"{REPORTS}/summary.html"]


def source_root():
    if SAMPLE_MODE:
        return SAMPLE_DIR
    return config["freesurfer_dir"] or config["bids_dir"]


def validate_source(wildcards):
    kind = "--bids-dir" if config["bids_dir"] and not config["freesurfer_dir"] else "--freesurfer-dir"
    return f"{kind} {q(source_root())}"


def validate_filters(wildcards):
    parts = []
    if config["subjects"]:
        parts.append("--subjects " + " ".join(q(s) for s in config["subjects"]))
    parts.append("--hemispheres " + " ".join(config["hemispheres"]))
    if config["parametrize"]["cortex_mask"]:
        parts.append("--require-cortex-label")
    return " ".join(parts)


def input_listing(wildcards):
    """A fingerprint of the input tree (every file's relative path, size and mtime, two folder
    levels deep for FreeSurfer, the whole tree for BIDS): a params value, so discovery reruns
    whenever a subject is added, removed or modified (Snakemake's params rerun trigger)."""
    if SAMPLE_MODE:
        return "sample"  # written by the sample rule, an input of discovery already
    root = source_root()
    h = hashlib.sha1()
    if not os.path.isdir(root):
        return "missing"
    out = os.path.abspath(OUT)
    for dirpath, dirnames, filenames in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        depth = 0 if rel == "." else rel.count(os.sep) + 1
        # an output folder inside the input tree is not input
        dirnames[:] = sorted(d for d in dirnames if os.path.abspath(os.path.join(dirpath, d)) != out)
        if config["freesurfer_dir"] and depth >= 2:
            dirnames[:] = []  # <subject>/surf, <subject>/label: enough
        h.update(f"D {rel}\n".encode())
        for name in sorted(filenames):
            try:
                st = os.stat(os.path.join(dirpath, name))
            except OSError:
                continue
            h.update(f"F {rel}/{name} {st.st_size} {st.st_mtime_ns}\n".encode())
    return h.hexdigest()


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
    return f"--mask {q(input.mask[0])} --vertex-map {q(input.vertex_map)}"


def subject_inputs(wildcards):
    hemis = table().hemis.get(wildcards.stem, [])
    return [p for h in hemis for p in hemi_outputs(wildcards.stem, h)]


def pending_pages():
    """After a failed run: (stem, good hemispheres) of every subject/session with at least one
    complete hemisphere but no QC page (its other hemisphere failed, so Snakemake never ran
    its page); the onerror handler writes those pages."""
    table = f"{OUT}/inputs.json"
    if not os.path.isfile(table):
        return []
    with open(table) as fh:
        entries = [e for e in json.load(fh)["inputs"] if e["ok"] and e.get("stem")]
    out = []
    for stem in sorted({e["stem"] for e in entries}):
        if os.path.exists(f"{REPORTS}/{stem}.html"):
            continue
        good = []
        for e in entries:
            if e["stem"] != stem:
                continue
            last = deriv("desc-sulci_mask.label.gii").format(
                folder=e["folder"], stem=stem, hemi=e["hemi"]
            )
            failed = [
                f for f in os.listdir(FAILURES) if f.startswith(f"{stem}_hemi-{e['hemi']}.")
            ] if os.path.isdir(FAILURES) else []
            if os.path.exists(last) and not failed:
                good.append(e["hemi"])
        if good:
            out.append((stem, sorted(good)))
    return out
