"""Time and peak memory of the rules the per-stage table does not cover: the figures behind
``corticonf.pipeline.parameters.resources`` for ``fluid``, ``reference_map``, ``freesurfer``,
``summary`` and the local rules.

Runs the real workflow (``snakemake --cores 1``, one job at a time) with the optional outputs
on (``fluid.enabled``, ``outputs.freesurfer``) on a FreeSurfer-style SUBJECTS_DIR holding one
left hemisphere, once per mesh (fsaverage5 lh white, 10,242 vertices, and its Loop
subdivision x2, 163,842 vertices; curv and sulc carried along), and the bundled sample for the
``sample`` rule. Seconds and max RSS are Snakemake's own ``benchmark:`` records; the median of
``--repeats`` fresh runs (max RSS: the largest). ``reference_map`` runs twice per hemisphere
(curv, sulc): the larger of the two is kept.

Usage: .venv/bin/python -m benchmarks.bench_native_pipeline_resources [--repeats 3]
Writes reports/native_pipeline_resources.md.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

from benchmarks.bench_native_pipeline import write_subjects

REPO = Path(__file__).resolve().parents[1]
COMMAND = ".venv/bin/python -m benchmarks.bench_native_pipeline_resources"
MESHES = ("fs5", "loop163k")
#: rule -> benchmark records under <output_dir>/benchmarks/ (glob)
RECORDS = {
    "fluid": "fluid/**/*.tsv",
    "reference_map": "reference_map/**/*.tsv",
    "freesurfer": "freesurfer/*.tsv",
    "summary": "summary.tsv",
    "validate": "validate.tsv",
    "dataset_description": "dataset_description.tsv",
    "bidsignore": "bidsignore.tsv",
}
SAMPLE_RECORDS = {"sample": "sample.tsv"}


OPTIONAL_OUTPUTS = "fluid:\n  enabled: true\noutputs:\n  freesurfer: true\n"


def run_workflow(workdir: Path, *config: str, configfile: Path | None = None) -> None:
    """One ``snakemake --cores 1`` run of this repository's workflow (exits on failure)."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]
    cmd += ["--directory", str(workdir), "--cores", "1"]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    cmd += ["--config", *config]
    # the rules call `corticonf` from the environment: the venv's bin first on PATH
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr[-4000:])


def read_records(results: Path, records: dict[str, str]) -> dict[str, tuple[float, float]]:
    """rule -> (seconds, max RSS MB), the largest over the rule's records in one run."""
    out = {}
    for rule, pattern in records.items():
        found = sorted((results / "benchmarks").glob(pattern))
        if not found:
            raise SystemExit(f"no benchmark record {pattern} under {results}")
        rows = []
        for path in found:
            with open(path) as fh:
                row = next(csv.DictReader(fh, delimiter="\t"))
            rss = float(row["max_rss"]) if row["max_rss"] not in ("-", "NA") else float("nan")
            rows.append((float(row["s"]), rss))
        out[rule] = (max(r[0] for r in rows), max(r[1] for r in rows))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(REPO / "reports" / "native_pipeline_resources.md"))
    args = parser.parse_args()
    load_before = os.getloadavg()
    seconds: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    peak: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    with tempfile.TemporaryDirectory() as tmp:
        optional = Path(tmp) / "optional.yaml"
        optional.write_text(OPTIONAL_OUTPUTS)
        for name in MESHES:
            subjects_dir = Path(tmp) / f"subjects_{name}"
            counts = write_subjects(subjects_dir, [name])
            for rep in range(args.repeats):
                out = Path(tmp) / f"run{rep}_{name}"
                run_workflow(
                    out,
                    f"freesurfer_dir={subjects_dir}",
                    f"output_dir={out}/results",
                    f"report_dir={out}/reports",
                    "hemispheres=[L]",
                    configfile=optional,
                )
                for rule, (sec, mb) in read_records(out / "results", RECORDS).items():
                    seconds[name][rule].append(sec)
                    peak[name][rule] = max(peak[name][rule], mb)
                print(name, counts[name], rep, dict(seconds[name]), flush=True)
        for rep in range(args.repeats):
            out = Path(tmp) / f"sample{rep}"
            run_workflow(out, f"output_dir={out}/results", f"report_dir={out}/reports")
            for rule, (sec, mb) in read_records(out / "results", SAMPLE_RECORDS).items():
                seconds["sample"][rule].append(sec)
                peak["sample"][rule] = max(peak["sample"][rule], mb)
    load_after = os.getloadavg()

    lines = [
        "# Resources of the optional, study-level and local rules",
        "",
        f"Command: `{COMMAND} --repeats {args.repeats}`",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; load average before {load_before[0]:.2f}, after "
        f"{load_after[0]:.2f} (1 min).",
        "",
        "One left hemisphere per run through the real workflow (`snakemake --cores 1`, "
        "`fluid.enabled: true`, `outputs.freesurfer: true`, the rest the default config); "
        "seconds and max RSS are Snakemake's `benchmark:` records (median / largest of "
        f"{args.repeats} fresh runs), each job's Python start-up and file I/O included. The "
        "`fluid` row is the default flow (100 steps, 100 frames, 300 particles, GIF written). "
        "`summary` reads every hemisphere's derivatives: its figures are per study of one "
        "hemisphere of that size (the workflow scales it by the study's total vertices).",
        "",
        "| rule | fs5 (10,242 v) s | loop163k (163,842 v) s | fs5 MB | loop163k MB | runs (s) |",
        "|---|---|---|---|---|---|",
    ]
    for rule in RECORDS:
        med = [statistics.median(seconds[m][rule]) for m in MESHES]
        runs = "; ".join(", ".join(f"{s:.2f}" for s in seconds[m][rule]) for m in MESHES)
        lines.append(
            f"| {rule} | {med[0]:.2f} | {med[1]:.2f} | {peak[MESHES[0]][rule]:.0f} | "
            f"{peak[MESHES[1]][rule]:.0f} | {runs} |"
        )
    s = seconds["sample"]["sample"]
    lines += [
        "",
        f"`sample` (the bundled data, fixed size): {statistics.median(s):.2f} s "
        f"({', '.join(f'{x:.2f}' for x in s)}), {peak['sample']['sample']:.0f} MB.",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
