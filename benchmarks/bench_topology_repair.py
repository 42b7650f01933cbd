"""Topology correction on segmentation-derived cortices: genus, flips, sulci Dice, time.

    .venv/bin/python -m benchmarks.bench_topology_repair [--out reports/topology_repair.md]
        [--repeats 3] [--quick]

Each cortex is a white surface "segmented" in code the way a lab's volume pipeline would: the
surface filled on a voxel grid (trimesh), optionally dilated by whole voxels (a segmentation
that bleeds across narrow sulci), marching cubes (scikit-image), 10 rounds of Taubin smoothing,
the largest component. They come out with handles and tunnels. Each is run through the real
workflow (``snakemake --cores 1`` on a FreeSurfer-style SUBJECTS_DIR, default config, so
``clean.topology: sphere``) to the sulci mask and the QC page, and so is the surface it was made
from (genus 0). Reported per cortex: genus before / after the clean stage, the handles removed,
flipped faces of the sphere map (the parametrize sidecar), the sulci Dice against the run on
the original surface (the corrected run's mask, in its input vertex order, carried to the
original's vertices by nearest point), and the seconds of each stage from Snakemake's own
``benchmark:`` records (median of ``--repeats`` fresh runs; Python start-up and file I/O
included).

Tuned vs held out: the correction was developed (its few constants: 2 re-rootings per loop, 10
smoothing rounds, 4 strip growths) on the fsaverage5 lh cortices; the rh ones and tvb-data's are
held out.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
COMMAND = ".venv/bin/python -m benchmarks.bench_topology_repair"
STAGES = ["clean", "curvature", "parametrize", "untrusted", "inpaint", "denoise", "sulci"]
#: FreeSurfer file prefix of each BIDS hemisphere
FS_PREFIX = {"L": "lh", "R": "rh"}


def hemi_of(source: str) -> str:
    """The hemisphere a cortex made from ``source`` is filed as: an rh surface ``hemi-R``
    (written as ``rh.white``), an lh one ``hemi-L``; tvb-data's cortex names no side and is
    filed as ``hemi-L``."""
    return "R" if source == "rh" else "L"


NOTES = """
## Notes

- How it works (`corticonf.repair.topology`): per round, the greedy tree-cotree of Erickson &
  Whittlesey (2005) from one root gives 2g leftover edges; each seeds a search for the shortest
  non-separating loop through its endpoint (one shortest-path tree + one maximum-loop cotree of
  the whole mesh, O(n log n)), refined by re-rooting half-way round the loop found (at most 2
  times). Loops are taken by the area of the membrane that closes them, smallest first (of the
  two loops of one handle, the cut that changes the surface least); each cut removes the faces
  round the loop, closes both holes by a membrane disk and smooths it; a cut is kept only when
  the Euler characteristic rises by 2 and the mesh stays one component. Handle vs tunnel: the
  generalized winding number of the surface at the loop's membrane (Dey, Li & Sun 2007: a handle
  loop bounds inside the volume, a tunnel loop outside).
- Bounded: at most `max_roots` (200) loop searches per round and `max_iterations` (20) rounds;
  a surface it cannot bring to genus 0 fails the clean stage with an InputError naming the file
  (`clean.topology: keep` maps it as it is). Every round logs its loops, cuts and genus.
- tvb-data's cortex came out genus 0 at every voxelisation tried (1, 1.25, 1.5, 1.75 and 2 mm,
  dilated by 0-2 voxels): its sulci are wider than the voxels, so it gives no handles to remove
  (in the full set as a 0 -> 0 control). The fsaverage5 white surfaces give handles at 1.25-1.5
  mm, and many more when the segmentation is dilated by one voxel (banks that touch).
- The timings are on a machine shared with other jobs (see the load average): on an idle core
  they are several times smaller.
- Not covered: a surface with boundary (a cortex with its medial wall cut away) and genus > 0 is
  not corrected (a warning; its genus is kept).
"""


def segmented(V: np.ndarray, F: np.ndarray, pitch: float, dilate: int = 0, taubin: int = 10):
    """The surface filled on a ``pitch``-mm grid, dilated by ``dilate`` voxels, marching cubes,
    Taubin smoothing, the largest component (as ``corticonf.testing.meshes.voxelised_cortex``,
    plus the dilation)."""
    import trimesh
    from scipy import ndimage
    from skimage.measure import marching_cubes

    vox = trimesh.Trimesh(V, F, process=False).voxelized(pitch).fill()
    grid = np.pad(vox.matrix, 3)
    if dilate:
        grid = ndimage.binary_dilation(grid, iterations=dilate)
    verts, faces, _, _ = marching_cubes(grid.astype(np.float32), 0.5)
    verts = (verts - 3) * pitch + vox.translation
    mesh = trimesh.Trimesh(verts, faces, process=True)
    trimesh.smoothing.filter_taubin(mesh, iterations=taubin)
    parts = mesh.split(only_watertight=False)
    big = max(parts, key=lambda m: len(m.faces))
    return np.asarray(big.vertices, np.float64), np.asarray(big.faces, np.int64)


def cortices(quick: bool) -> list[dict]:
    """``name``, ``source`` (the original's subject), ``split``, ``make``."""
    out = [
        {"name": "lh_1.5mm", "source": "lh", "split": "tuned", "args": (1.5, 0)},
        {"name": "lh_1mm_dil1", "source": "lh", "split": "tuned", "args": (1.0, 1)},
        {"name": "rh_1.5mm", "source": "rh", "split": "held out", "args": (1.5, 0)},
        {"name": "rh_1mm_dil1", "source": "rh", "split": "held out", "args": (1.0, 1)},
    ]
    if not quick:
        out += [
            {"name": "lh_1.25mm", "source": "lh", "split": "tuned", "args": (1.25, 0)},
            {"name": "rh_1.25mm", "source": "rh", "split": "held out", "args": (1.25, 0)},
            {"name": "tvb_1mm_dil2", "source": "tvb", "split": "held out", "args": (1.0, 2)},
        ]
    return out


def originals(names: set[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from corticonf.io.sample import fsaverage5
    from corticonf.testing.meshes import tvb_cortex

    d = fsaverage5()
    out = {h: d[h]["white"] for h in ("lh", "rh") if h in names}
    if "tvb" in names:
        out["tvb"] = tvb_cortex()
    return out


def run_workflow(workdir: Path, hemis: dict[str, str]) -> float:
    """``snakemake --cores 1`` to every subject's sulci mask and QC page: one run per hemisphere,
    each on a SUBJECTS_DIR of its subjects only (``hemis``: subject -> ``"L"`` or ``"R"``), so
    every file is named after the hemisphere its surface is."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    start = time.perf_counter()
    for hemi in sorted(set(hemis.values())):
        subjects = [s for s, h in hemis.items() if h == hemi]
        fs_dir = workdir / f"subjects_{hemi}"
        fs_dir.mkdir()
        targets = []
        for s in subjects:
            os.symlink((workdir / "subjects" / f"sub-{s}").resolve(), fs_dir / f"sub-{s}")
            targets.append(f"out/sub-{s}/anat/sub-{s}_hemi-{hemi}_desc-sulci_mask.json")
            targets.append(f"out/reports/sub-{s}.html")
        cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]
        cmd += ["--directory", str(workdir), "--cores", "1", "--config"]
        cmd += [f"freesurfer_dir={fs_dir.name}", "output_dir=out", f"hemispheres=[{hemi}]"]
        proc = subprocess.run([*cmd, "--", *targets], capture_output=True, text=True, env=env)
        if proc.returncode != 0:
            sys.exit(proc.stderr[-6000:])
    return time.perf_counter() - start


def stage_seconds(out: Path, subject: str, hemi: str) -> dict[str, float]:
    res = {}
    for stage in STAGES + ["qc"]:
        name = f"sub-{subject}_hemi-{hemi}.tsv" if stage != "qc" else f"sub-{subject}.tsv"
        p = out / "benchmarks" / stage / f"sub-{subject}" / name
        if not p.exists():
            hits = list((out / "benchmarks" / stage).rglob(f"sub-{subject}*.tsv"))
            p = hits[0] if hits else p
        with open(p) as fh:
            res[stage] = float(next(csv.DictReader(fh, delimiter="\t"))["s"])
    return res


def measure(
    workdir: Path, subject: str, hemi: str, source_xyz: np.ndarray | None, ref_mask
) -> dict:
    import nibabel as nib
    from scipy.spatial import cKDTree

    from corticonf.io import load_surface
    from corticonf.mesh.stats import dice

    anat = workdir / "out" / f"sub-{subject}" / "anat"
    stem = anat / f"sub-{subject}_hemi-{hemi}"
    clean = json.loads(Path(f"{stem}_desc-clean_white.json").read_text())
    param = json.loads(Path(f"{stem}_desc-conformal_param.json").read_text())
    mask = np.asarray(nib.load(f"{stem}_desc-sulci_mask.label.gii").darrays[0].data) == 1
    tc = clean.get("topology_correction") or {}
    row = {
        "genus_before": clean["metrics"]["genus_before"],
        "genus_after": clean["metrics"]["genus_after"],
        "handles": tc.get("handles", []),
        "correction_s": tc.get("seconds", 0.0),
        "flipped": param["metrics"].get("n_flipped_faces"),
        "n_vertices": clean["metrics"]["n_vertices_input"],
        "mask": mask,
    }
    if source_xyz is not None and ref_mask is not None:
        white = workdir / "subjects" / f"sub-{subject}" / "surf" / f"{FS_PREFIX[hemi]}.white"
        V_in = load_surface(white).vertices
        _, nn = cKDTree(V_in).query(source_xyz)
        row["dice"] = float(dice(mask[nn], ref_mask))
    return row


def main(argv: list[str] | None = None) -> None:
    from corticonf.io import freesurfer
    from corticonf.mesh.surface import topology

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "reports" / "topology_repair.md"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)

    load_before = open("/proc/loadavg").read().split()[0]
    cases = cortices(args.quick)
    srcs = originals({c["source"] for c in cases})
    root = Path(tempfile.mkdtemp(prefix="bench_topology_repair_"))
    subjects = root / "subjects"
    made = {}
    hemis = {}  # subject -> its hemisphere
    for name, (V, F) in srcs.items():
        d = subjects / f"sub-orig{name}" / "surf"
        d.mkdir(parents=True)
        hemis[f"orig{name}"] = hemi_of(name)
        freesurfer.write_geometry(d / f"{FS_PREFIX[hemi_of(name)]}.white", V, F)
    for c in cases:
        t = time.perf_counter()
        V, F = segmented(*srcs[c["source"]], *c["args"])
        label = c["name"].replace("_", "").replace(".", "p")
        c["subject"] = label
        d = subjects / f"sub-{label}" / "surf"
        d.mkdir(parents=True)
        hemis[label] = hemi_of(c["source"])
        freesurfer.write_geometry(d / f"{FS_PREFIX[hemis[label]]}.white", V, F)
        made[label] = topology(V, F)["genus"]
        seconds = time.perf_counter() - t
        print(f"{c['name']}: {len(V)} vertices, genus {made[label]}, {seconds:.1f} s", flush=True)

    labels = [f"orig{n}" for n in srcs] + [c["subject"] for c in cases]
    times: dict[str, list[dict]] = {s: [] for s in labels}
    walls = []
    rows = {}
    for rep in range(args.repeats):
        work = root / f"run{rep}"
        work.mkdir()
        os.symlink(subjects, work / "subjects")
        walls.append(run_workflow(work, {s: hemis[s] for s in labels}))
        for s in labels:
            times[s].append(stage_seconds(work / "out", s, hemis[s]))
        if rep == 0:
            refs = {}
            for n in srcs:
                r = measure(work, f"orig{n}", hemis[f"orig{n}"], None, None)
                refs[n] = r["mask"]
                rows[f"orig{n}"] = r
            for c in cases:
                rows[c["subject"]] = measure(work, c["subject"], hemis[c["subject"]],
                                             srcs[c["source"]][0], refs[c["source"]])  # fmt: skip
            most = max(made, key=made.get)  # the cortex with the most handles
            qc_png = next((work / "out" / "reports").rglob(f"sub-{most}_*topology.png"), None)
            shown = next(c["name"] for c in cases if c["subject"] == most)
            if qc_png is not None:
                target = Path(args.out).with_name("topology_repair_qc.png")
                target.write_bytes(qc_png.read_bytes())
        print(f"run {rep + 1}/{args.repeats}: {walls[-1]:.0f} s", flush=True)
    load_after = open("/proc/loadavg").read().split()[0]

    def med(s, stage):
        return statistics.median(t[stage] for t in times[s])

    lines = [
        "# Topology correction of segmentation-derived cortices",
        "",
        f"Command: `{COMMAND}" + (" --quick" if args.quick else "") + f" --repeats {args.repeats}`",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; load average before {load_before}, after {load_after} "
        "(1 min).",
        "",
        __doc__.split("\n\n", 2)[2].strip(),
        "",
        "| cortex | split | vertices | genus before -> after | loops cut (handle / tunnel) | "
        "loop length mm (min-max) | vertices changed | correction s | flipped faces | "
        "sulci Dice vs original | clean s | whole hemisphere s (clean..sulci) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in labels:
        r = rows[s]
        case = next((c for c in cases if c["subject"] == s), None)
        name = case["name"] if case else f"original {s[4:]} (genus 0)"
        split = case["split"] if case else "reference"
        hs = r["handles"]
        kinds = [h["kind"] for h in hs]
        lengths = [h["loop_length_mm"] for h in hs]
        total = sum(med(s, st) for st in STAGES)
        lines.append(
            f"| {name} | {split} | {r['n_vertices']:,} | {r['genus_before']} -> {r['genus_after']}"
            f" | {len(hs)} ({kinds.count('handle')} / {kinds.count('tunnel')}) | "
            + (f"{min(lengths):.2f}-{max(lengths):.2f}" if hs else "-")
            + f" | {sum(h['vertices_changed'] for h in hs)} | {r['correction_s']:.1f} | "
            f"{r['flipped']} | "
            + (f"{r['dice']:.4f}" if "dice" in r else "-")
            + f" | {med(s, 'clean'):.1f} | {total:.1f} |"
        )
    lines += [
        "",
        "Stage seconds (median of the runs):",
        "",
        "| cortex | " + " | ".join(STAGES + ["qc"]) + " |",
        "|---|" + "---|" * (len(STAGES) + 1),
    ]
    for s in labels:
        lines.append(f"| {s} | " + " | ".join(f"{med(s, st):.2f}" for st in STAGES + ["qc"]) + " |")
    lines += [
        "",
        f"Snakemake wall time of each whole run (all {len(labels)} subjects, one job at a "
        f"time): " + ", ".join(f"{w:.0f} s" for w in walls) + ".",
        "",
        "The QC page's topology figure of the corrected cortex with the most handles "
        f"({shown}, hemi-{hemis[most]}): `reports/topology_repair_qc.png`"
        " (orange: the vertices the correction changed, drawn 3 mm wide).",
        "",
        NOTES.strip(),
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
