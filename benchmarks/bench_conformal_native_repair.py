"""The flip repair of the sphere map on clean and tangent-jittered native meshes.

Fills the "## Flip repair" section of ``reports/conformal_native.md`` (replaced in place, or
appended). Run from the repository root::

    .venv/bin/python -m benchmarks.bench_conformal_native_repair [--reps 3] [--before 7cf02f6]
        [--out reports/conformal_native.md] [--quick]

(``--before none`` leaves the former commit's repair out: it needs ``git show``.)

A *0.1 mm tangent jitter* moves every vertex by 0.1 mm in a uniformly random direction of its
tangent plane (area-weighted vertex normal), the remeshing perturbation of issue 22 point 6.
On ``tvb_cortex()`` (edges down to 0.02 mm) it folds 724 of 262,680 faces over.

1. *Before / after* (median of ``--reps`` runs, interleaved): the linear map
   (``sphere_map(V, F, repair=False)``), then the repair of the commit ``--before``
   (``git show <commit>:corticonf/conformal/sphere_repair.py``, loaded as a module: mean
   value weights, the patch doubled without bound), the unfolding solve alone
   (``repair_flips(..., refine_steps=0)``: the repair of session 2), patches re-solved with the
   intrinsic Delaunay weights (:func:`idt_patches`, a check of that alternative) and today's
   :func:`corticonf.conformal.sphere_repair.repair_flips` on the same linear map. Seconds are
   those of the whole ``sphere_map`` (linear map + repair).
2. *Calibration* of the QC limit :data:`corticonf.pipeline.qc.verdict.MAX_SPHERE_REPAIR_PERCENT`:
   the share of the vertices today's repair moves on the clean meshes (fsaverage5 lh/rh, its
   Loop subdivisions to 163,842 vertices, ``tvb_cortex()``) and on their jittered copies. The
   limit was placed on the TUNE set (lh and jitter seed 0); the rh meshes and seeds 1-2 are
   HELD OUT (the repair is deterministic: one run each).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np

from corticonf.testing.meshes import tangent_jitter

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "reports" / "conformal_native.md"
HEADING = "## Flip repair"
#: the last commit with the unbounded mean-value repair
BEFORE = "7cf02f6"


def old_repair(commit: str):
    """``repair_flips`` of ``commit`` (returns the map alone), or None when git cannot say."""
    try:
        src = subprocess.run(
            ["git", "show", f"{commit}:corticonf/conformal/sphere_repair.py"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    mod = types.ModuleType(f"sphere_repair_{commit}")
    sys.modules[mod.__name__] = mod
    exec(compile(src, f"{commit}:sphere_repair.py", "exec"), mod.__dict__)
    return mod.repair_flips


def idt_patches(V: np.ndarray, F: np.ndarray, S: np.ndarray, rings: int) -> np.ndarray:
    """The ``rings``-ring patches around the flipped chord triangles of ``S`` re-solved as
    discrete harmonic maps with the cotangent weights of each patch's intrinsic Delaunay
    triangulation (non-negative, the same metric: conformal in the intrinsic sense), the
    vertices just outside fixed, in the stereographic chart centred on the patch."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse.linalg import splu

    from corticonf.conformal.sphere_projection import inverse_stereographic, stereographic
    from corticonf.mesh.ops import intrinsic_delaunay_laplacian, vertex_adjacency

    n = len(V)
    A = vertex_adjacency(F, n)
    T = S[F]
    flipped = np.einsum("ij,ij->i", np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), T.sum(1)) <= 0
    patch = np.zeros(n, dtype=bool)
    patch[np.unique(F[flipped])] = True
    for _ in range(rings):
        patch |= (A @ patch.astype(np.float64)) > 0
    idx = np.flatnonzero(patch)
    ncomp, lab = connected_components(A[idx][:, idx], directed=False)
    out = S.copy()
    for c in range(ncomp):
        free = idx[lab == c]
        inside = np.zeros(n, dtype=bool)
        inside[free] = True
        faces = F[inside[F].any(axis=1)]
        sub = np.unique(faces)
        sub = np.concatenate([free, sub[~inside[sub]]])  # free first, then the fixed rim
        loc = np.full(n, -1, dtype=np.int64)
        loc[sub] = np.arange(len(sub))
        W = -intrinsic_delaunay_laplacian(V[sub], loc[faces]).tocsr()
        W.setdiag(0.0)
        m = S[free].mean(axis=0)
        m /= np.linalg.norm(m)
        # the rotation taking the patch's mean direction to the north pole (Rodrigues)
        ax = np.cross(m, [0.0, 0.0, 1.0])
        sa, ca = np.linalg.norm(ax), m[2]
        K = np.cross(np.eye(3), ax / max(sa, 1e-300))
        R = np.eye(3) + sa * K + (1.0 - ca) * (K @ K) if sa > 1e-12 else np.eye(3)
        Z = stereographic(S[sub] @ R.T, 0)
        nf = len(free)
        Wf = W[:nf]
        M = (sp.diags(np.asarray(Wf.sum(axis=1)).ravel()) - Wf[:, :nf]).tocsc()
        rhs = Wf[:, nf:] @ Z[nf:]
        z = splu(M).solve(np.column_stack([rhs.real, rhs.imag]))
        out[free] = inverse_stereographic(z[:, 0] + 1j * z[:, 1]) @ R
    return out


def meshes(quick: bool) -> dict:
    """name -> (loader, role); role 'tune' or 'held out'."""
    from corticonf.io.sample import fsaverage5
    from corticonf.testing import meshes as meshgen

    d = fsaverage5()

    def jit(load, seed):
        def f():
            V, F = load()
            return tangent_jitter(np.asarray(V, float), np.asarray(F, np.int64), 0.1, seed), F

        return f

    fs = {h: (lambda h=h: d[h]["white"]) for h in ("lh", "rh")}
    loop = {h: (lambda h=h: meshgen.loop_fsaverage5(h)["white"]) for h in ("lh", "rh")}
    out = {
        "fsaverage5 lh": (fs["lh"], "tune"),
        "fsaverage5 rh": (fs["rh"], "held out"),
        "fsaverage5 lh, jitter seed 0": (jit(fs["lh"], 0), "tune"),
        "fsaverage5 rh, jitter seed 0": (jit(fs["rh"], 0), "held out"),
    }
    if quick:
        return out
    out.update(
        {
            "tvb_cortex()": (meshgen.tvb_cortex, "tune"),
            "tvb_cortex(), jitter seed 0": (jit(meshgen.tvb_cortex, 0), "tune"),
            "tvb_cortex(), jitter seed 1": (jit(meshgen.tvb_cortex, 1), "held out"),
            "tvb_cortex(), jitter seed 2": (jit(meshgen.tvb_cortex, 2), "held out"),
            "loop_fsaverage5('lh')": (loop["lh"], "tune"),
            "loop_fsaverage5('rh')": (loop["rh"], "held out"),
            "loop_fsaverage5('lh'), jitter seed 0": (jit(loop["lh"], 0), "tune"),
            "loop_fsaverage5('lh'), jitter seed 1": (jit(loop["lh"], 1), "held out"),
            "loop_fsaverage5('rh'), jitter seed 0": (jit(loop["rh"], 0), "held out"),
        }
    )
    return out


#: rings of the intrinsic Delaunay patches (the repair's largest patch)
IDT_RINGS = 16

#: the before/after table's meshes (the rest are calibration only)
TIMED = (
    "tvb_cortex(), jitter seed 0",
    "loop_fsaverage5('lh'), jitter seed 0",
    "tvb_cortex()",
    "fsaverage5 lh",
)


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def _summary(V, F, S, S0, seconds, rep=None) -> dict:
    from corticonf.conformal.metrics import distortion
    from corticonf.mesh.ops import corner_angles

    m = distortion(V, F, S)
    moved_mask = np.any(S != S0, axis=1)
    moved = int(moved_mask.sum())
    at = F[moved_mask[F].any(axis=1)]
    target = corner_angles(V, at)
    return {
        "patch": tuple(
            float(np.degrees(np.abs(corner_angles(X, at) - target)).mean()) if len(at) else 0.0
            for X in (S0, S)
        ),
        "angle": m["angle_distortion_deg_mean"],
        "flipped": m["n_flipped_faces"],
        "moved": moved,
        "pct": 100.0 * moved / len(V),
        "mv": rep.n_vertices_mean_value if rep is not None else moved,
        "rings": rep.max_rings if rep is not None else None,
        "left": rep.n_bad_after if rep is not None else None,
        "seconds": seconds,
    }


def before_after(name, load, reps, old) -> dict:
    from corticonf.conformal.sphere import sphere_map
    from corticonf.conformal.sphere_repair import repair_flips

    V, F = load()
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    t_lin, t_old, t_unf, t_idt, t_new = [], [], [], [], []
    load_avg = _load()
    for _ in range(reps):
        t = time.perf_counter()
        S0 = np.asarray(sphere_map(V, F, repair=False))
        t_lin.append(time.perf_counter() - t)
        if old is not None:
            t = time.perf_counter()
            S_old = old(V, F, S0)
            t_old.append(time.perf_counter() - t)
        t = time.perf_counter()
        S_unf, rep_unf = repair_flips(V, F, S0, refine_steps=0)
        t_unf.append(time.perf_counter() - t)
        t = time.perf_counter()
        S_idt = idt_patches(V, F, S0, IDT_RINGS)
        t_idt.append(time.perf_counter() - t)
        t = time.perf_counter()
        S_new, rep = repair_flips(V, F, S0)
        t_new.append(time.perf_counter() - t)
    lin = float(np.median(t_lin))

    def total(ts):
        return float(np.median(np.add(t_lin, ts)))

    out = {
        "name": name,
        "n": len(V),
        "load": load_avg,
        "linear": _summary(V, F, S0, S0, lin),
        "unfold": _summary(V, F, S_unf, S0, total(t_unf), rep_unf),
        "idt": _summary(V, F, S_idt, S0, total(t_idt)),
        "after": _summary(V, F, S_new, S0, total(t_new), rep),
        "raw": {"linear": t_lin, "before": t_old, "unfold": t_unf, "idt": t_idt, "after": t_new},
    }
    out["idt"]["mv"] = 0
    if old is not None:
        out["before"] = _summary(V, F, S_old, S0, float(np.median(np.add(t_lin, t_old))))
        out["before"]["rings"] = None
    return out


def _row(r, tag, s) -> str:
    rings = "" if s["rings"] is None else str(s["rings"])
    left = "" if s["left"] is None else str(s["left"])
    patch = f"{s['patch'][0]:.3f} -> {s['patch'][1]:.3f}" if s["moved"] else ""
    return (
        f"| {r['name']} ({r['n']:,} v) | {tag} | {s['angle']:.3f} | {s['flipped']:,} | "
        f"{left} | {s['moved']:,} ({s['pct']:.3g} %) | {s['mv']:,} | {patch} | {rings} | "
        f"{s['seconds']:.2f} | {r['load']} |"
    )


def calibration(all_meshes) -> list[dict]:
    from corticonf.conformal.sphere import sphere_map

    out = []
    for name, (load, role) in all_meshes.items():
        V, F = load()
        S = sphere_map(np.asarray(V, float), np.asarray(F, np.int64))
        rep = S.repair
        out.append(
            {
                "name": name,
                "role": role,
                "n": len(V),
                "pct": 100.0 * rep.fraction_moved,
                "moved": rep.n_vertices_moved,
                "mv": rep.n_vertices_mean_value,
                "left": rep.n_bad_after,
                "patch": (rep.patch_angle_deg_given, rep.patch_angle_deg_after),
                "flipped_before": rep.n_flipped_before,
                "bad_before": rep.n_bad_before,
            }
        )
        print(out[-1], flush=True)
    return out


def section(results, calib, cmd, reps, commit, load0, load1) -> list[str]:
    from corticonf.pipeline.qc.verdict import MAX_SPHERE_REPAIR_PERCENT

    before = (
        f"before: the repair of commit {commit} (mean value weights on every re-solved "
        "vertex, the patch doubled while a bad face remains: up to 2 x 2^11 rings), run on the "
        "same linear map; "
        if any("before" in r for r in results)
        else ""
    )
    lines = [
        HEADING,
        "",
        f"- command: `{cmd}`",
        f"- load average (1/5/15 min) at start: {load0}, at the end: {load1}; per mesh below; "
        f"{os.cpu_count()} cores shared with other jobs",
        f"- {before}unfolding solve only: `repair_flips(V, F, S, refine_steps=0)`, the repair "
        "of session 2 (cotangent weights on every patch vertex whose cotangent weights are all "
        "positive, mean value weights on the others; patches of 2 rings grown to at most 16 "
        "and 25 % of the vertices; the round with the fewest flipped, then bad faces is kept; "
        f"what is left is reported); intrinsic Delaunay patches: the {IDT_RINGS}-ring patches "
        "around the flipped faces re-solved once with the cotangent weights of their "
        "intrinsic Delaunay triangulation (`idt_patches` in the benchmark); after: "
        f"`repair_flips` today (the unfolding solve, then up to {_refine_default()} Gauss-Newton "
        "steps on the "
        "corner-angle error of the faces at the moved vertices, only those vertices free, no "
        "face allowed to flip or collapse)",
        "- angle of the touched faces: mean corner-angle distortion of the faces at the moved "
        "vertices, in the linear map -> in the row's map",
        f"- seconds: the whole `sphere_map` (linear map + repair), median of {reps} runs",
        "- a 0.1 mm tangent jitter: every vertex moved 0.1 mm in a random tangent direction "
        "(`tangent_jitter` in the benchmark)",
        "",
        "| mesh | map | mean angle distortion (deg) | flipped faces | bad faces left "
        "| vertices moved | of them mean value | angle of the touched faces (deg) | max rings "
        "| seconds | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(_row(r, "linear map, no repair", r["linear"]))
        if "before" in r:
            lines.append(_row(r, f"before ({commit})", r["before"]))
        lines.append(_row(r, "unfolding solve only (session 2)", r["unfold"]))
        lines.append(_row(r, "intrinsic Delaunay patches", r["idt"]))
        lines.append(_row(r, "after", r["after"]))
    lines += [
        "",
        "Raw seconds, in run order (linear map; before repair; unfolding solve only; intrinsic "
        "Delaunay patches; after repair):",
        "",
    ]
    for r in results:
        raw = r["raw"]
        lines.append(
            f"- {r['name']}: "
            + "; ".join(
                ", ".join(f"{x:.2f}" for x in raw[k])
                for k in ("linear", "before", "unfold", "idt", "after")
            )
        )
    clean = [c for c in calib if "jitter" not in c["name"]]
    jit = [c for c in calib if "jitter" in c["name"]]
    lines += [
        "",
        "### Calibration of the QC limit (share of the vertices the repair moves)",
        "",
        "`sphere_map(V, F)` today, one run each (deterministic). TUNE: the limit was placed "
        "on these rows; HELD OUT: not looked at when placing it.",
        "",
        "| mesh | set | vertices | bad faces before (flipped) | moved | of them mean value "
        "| bad faces left | angle of the touched faces (deg) | moved (% of vertices) | QC |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in clean + jit:
        qc = "review" if c["pct"] > MAX_SPHERE_REPAIR_PERCENT or c["left"] else "pass"
        patch = f"{c['patch'][0]:.3f} -> {c['patch'][1]:.3f}" if c["moved"] else ""
        lines.append(
            f"| {c['name']} | {c['role']} | {c['n']:,} | {c['bad_before']} "
            f"({c['flipped_before']}) | {c['moved']:,} | {c['mv']:,} | {c['left']} | {patch} | "
            f"{c['pct']:.3g} | {qc} |"
        )
    tune_clean = max(c["pct"] for c in clean if c["role"] == "tune")
    lines += [
        "",
        f"Limit: `MAX_SPHERE_REPAIR_PERCENT = {MAX_SPHERE_REPAIR_PERCENT:g}` % "
        f"(`corticonf.pipeline.qc.verdict`). On the tune set the clean meshes move at most "
        f"{tune_clean:.3g} % and the jittered tvb cortex "
        + ", ".join(f"{c['pct']:.3g} %" for c in jit if c["role"] == "tune" and "tvb" in c["name"])
        + "; the jittered Loop and fsaverage5 meshes get a repair as small as a clean mesh's "
        "(their edges are long against 0.1 mm), which is no reason to review them. A row is "
        "also reviewed when the repair left a bad (flipped or collapsed) face.",
        "",
    ]
    return lines


def existing_section(path: Path) -> list[str]:
    """The "## Flip repair" section of the report at ``path`` ([] when it has none), so that
    ``bench_conformal_native``, which rewrites the whole report, keeps it."""
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    start = text.find(f"\n{HEADING}\n")
    if start < 0:
        return []
    nxt = text.find("\n## ", start + 1 + len(HEADING))
    return text[start + 1 : None if nxt < 0 else nxt + 1].rstrip("\n").splitlines()


NOTES = """
### Notes

- **What went wrong before.** On `tvb_cortex()` with a 0.1 mm tangent jitter (edges down to
  0.02 mm: the jitter folds 724 faces over) the linear map has 120 bad chord triangles (88-89
  flipped). The former repair fixed most in a 2-ring patch, but 4-5 collapsed faces stayed
  bad, so it doubled the patch every round (2, 4, ..., 4,096 rings: 12 rounds); at 64 rings
  the patch held 41 % of the vertices, at 128 rings 98.6 %, its chart centred on the patch
  met the rim at the far side, and the mean value solve folded the whole map (243,531
  flipped faces, mean angle distortion 0.31 -> 46.9 deg, 98.6 % of the vertices moved,
  60-100 s). The sidecar said nothing of it. (The issue's own mesh, an individual not in
  this repository, showed the milder form: 1.17 -> 1.98 deg, 74 % moved.)
- **Why some faces stay collapsed.** The faces left are at vertices whose angle sum the
  jitter made small (222 deg: a sharp cone). A conformal map opens a cone of angle t by
  2 pi / t, so a 110 deg corner there becomes 178 deg: the chord triangle collapses because
  the map *is* conformal. No local conformal re-solve can remove it, so the repair stops at
  16 rings, keeps its best round (fewest flipped, then bad faces) and says what is left;
  QC reviews such a map.
- **Weights of the unfolding solve.** Every re-solved row is a convex combination of the mesh
  neighbours (cotangent weights where all of a vertex's are positive, mean value weights
  otherwise), so Floater's (2003) embedding theorem applies to a convex rim; since session 3
  the angle steps then move the patch on (see below). On a Delaunay mesh (an icosphere with a
  vertex pushed across its ring, `tests/conformal/test_sphere_native.py`) the cotangent
  re-solve puts the patch back on the exact map to 0.0017 deg, where mean value weights leave
  0.025 deg. On native meshes most patch vertices have a non-Delaunay edge (a third of the
  triangles are obtuse), so most re-solved rows are mean value rows (14 of 16 on
  `tvb_cortex()`, 59 % on its jittered copy): the repair is conformal where the mesh allows
  and small everywhere. Two alternatives were tried on the jittered tvb cortex and dropped:
  cotangent weights with the non-positive ones replaced by scaled mean value weights (mean
  angle distortion 0.82 deg) or clamped to 5 % of the row mean (0.60 deg), against 0.33 deg.
- **Where a bounded repair cannot cope.** A mesh folded everywhere (a small marching-cubes
  ellipsoid with a half-edge jitter, 1,908 vertices: 72 flipped faces) needs a patch larger
  than 25 % of the sphere; the repair then leaves the flips, logs a warning and records them
  (`n_flipped_after`); QC fails a map with more than 10 flipped faces and reviews any that
  the repair left. The former repair re-solved 90 % of that mesh with mean value weights.
- **Sulci unchanged by the jitter (issue 22 point 6: keep Dice 0.97-0.99).** Hand-run once
  (not by this benchmark; load 13-23 on 2 cores), each surface written as GIFTI and run
  through `corticonf curvature S -o C --multiscale-output M`, `corticonf parametrize S -o P`,
  `corticonf sulci S M --param P -o L` (defaults), the jittered copy with the same vertex
  order: Dice of the sulci masks, jittered against original, 0.9953 on `tvb_cortex()` (mean
  angle distortion 0.222 / 0.332 deg, repair moved 16 / 3,401 vertices, 0 flipped faces)
  and 0.9970 on `loop_fsaverage5('lh')` (0.432 / 0.440 deg, 0 / 27 moved). With the former
  repair the jittered tvb map had 243,531 flipped faces.
"""


def _refine_default() -> int:
    """The angle steps ``repair_flips`` takes by default (declared there, once)."""
    import inspect

    from corticonf.conformal.sphere_repair import repair_flips

    return inspect.signature(repair_flips).parameters["refine_steps"].default


def session3(results: list[dict], calib: list[dict]) -> list[str]:
    """The dated note on the session-3 change, its figures from this run."""
    r = next((x for x in results if x["name"] == "tvb_cortex(), jitter seed 0"), None)
    lines = [
        "",
        "### Session 3 (2026-12-25): the repair brought back towards conformal",
        "",
        "Issue 22 point 6(b): a repair stays local and conformal or the stage says it failed.",
        "",
    ]
    if r is None:
        return lines + ["(The figures need the full run: tvb_cortex() is not in --quick.)"]
    lin, unf, idt, new = r["linear"], r["unfold"], r["idt"], r["after"]
    return lines + [
        "- **Intrinsic Delaunay weights cannot repair these flips.** Re-solving the "
        f"{IDT_RINGS}-ring patches round the flipped faces of the jittered `tvb_cortex()` "
        "with the cotangent weights of their intrinsic Delaunay triangulation (non-negative, "
        "the same metric) leaves "
        f"{idt['flipped']} of its {lin['flipped']} flipped faces (row 'intrinsic Delaunay "
        "patches'). The linear map is already harmonic for the intrinsic Delaunay weights of "
        "the whole mesh (step 1 of `sphere_map`): it is an embedding of the intrinsic "
        "triangulation, and the flipped faces are the mesh's own triangles, which that "
        "embedding need not keep unfolded; a patch re-solved with the same weights lands back "
        "where it was. (Hand-run once, not in this benchmark: the same weights inside the "
        "repair's own loop, 2 to 16 rings: no round helped, all 120 bad faces (88 flipped) "
        "left; cotangent weights where positive and intrinsic Delaunay rows elsewhere: 74 bad "
        "faces (55 flipped) left, 33,759 vertices moved.)",
        "- **What the repair does now.** The unfolding solve stays (positive weights are what "
        f"unfolds a patch), then up to {_refine_default()} Gauss-Newton steps on the "
        "corner-angle error of the "
        "faces at the moved vertices (the objective of `refine_angles`, the quantity the mean "
        "angle distortion measures) move only those vertices, and a step that would flip or "
        "collapse a face is solved again with that face's vertices held. On the jittered "
        f"`tvb_cortex()` the touched faces go {unf['patch'][0]:.3f} deg (linear map, with its "
        f"flips) -> {unf['patch'][1]:.3f} (unfolding solve) -> {new['patch'][1]:.3f} deg "
        f"(after); the whole map {lin['angle']:.3f} / {unf['angle']:.3f} / "
        f"{new['angle']:.3f} deg, {new['flipped']} flipped faces, {new['left']} collapsed "
        f"left (the unfolding solve: {unf['left']}), {new['moved']:,} vertices moved "
        f"({unf['moved']:,} before), {new['seconds']:.2f} s for the whole `sphere_map` "
        f"({unf['seconds']:.2f} s). `n_vertices_mean_value` keeps its meaning (the rows of "
        "the unfolding solve); the angle steps then move those vertices on.",
        "- **Tuned and held out.** The steps' constants (their number, the freezes per step, "
        "the smoothing of `refine_angles`) were set on jitter seed 0 and the clean "
        "`tvb_cortex()`; seed 1 was looked at once while choosing (whether the held vertices "
        "are freed again at each step), so only seed 2 is held out for the angle steps (both "
        "are held out for the QC limit). On the other seeds the touched faces go "
        + "; ".join(
            f"{c['name'].split(', ')[-1]}: {c['patch'][0]:.3f} -> {c['patch'][1]:.3f} deg, "
            f"{c['left']} collapsed left"
            for c in calib
            if c["role"] == "held out" and c["moved"]
        )
        + " (calibration table, given -> returned).",
        "- **Sulci unchanged.** Hand-run once as in the note above (not by this benchmark; "
        "load 3.8-4.8 on 2 cores; surfaces written as FreeSurfer geometry, so float32): Dice "
        "of the sulci masks, jittered `tvb_cortex()` (seed 0) against the original, 0.9951 "
        "(0.9953 with the unfolding solve only); the parametrize sidecars of both runs carry "
        "the new fields (`angle_not_raised` true on both).",
        "- **What the sidecar says.** `metrics.sphere_repair` now also records "
        "`patch_angle_deg_given` / `_unfolded` / `_after` (the mean corner-angle distortion of "
        "the faces at moved vertices), `angle_not_raised` (after <= given), `refine_steps` and "
        "`n_vertices_refined`; the repair logs a warning when it raised the angle distortion "
        "of the faces it touched, as it does when it leaves bad faces.",
        "- **Not done.** QC (`corticonf.pipeline.qc.verdict`) does not read `angle_not_raised` "
        "yet: it reviews a repair by its size (moved share) and by the faces it left. The "
        "faces left collapsed sit at the sharp cones the jitter made (a conformal map must "
        "collapse them); the angle steps mend some and never make one worse.",
    ]


def write_section(path: Path, lines: list[str]) -> None:
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    body = "\n".join(lines).rstrip("\n") + "\n"
    start = text.find(f"\n{HEADING}\n")
    if start < 0:
        new = text.rstrip("\n") + "\n\n" + body
    else:
        nxt = text.find("\n## ", start + 1 + len(HEADING))
        new = text[: start + 1] + body + ("" if nxt < 0 else "\n" + text[nxt + 1 :])
    from corticonf.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        Path(tmp).write_text(new, encoding="utf-8")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(REPORT))
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--before", default=BEFORE, help="commit of the former repair")
    ap.add_argument("--quick", action="store_true", help="fsaverage5 only (a smoke run)")
    args = ap.parse_args()
    cmd = (
        ".venv/bin/python -m benchmarks.bench_conformal_native_repair"
        + (f" --reps {args.reps}" if args.reps != 3 else "")
        + (f" --before {args.before}" if args.before != BEFORE else "")
        + (" --quick" if args.quick else "")
    )
    load0 = _load()
    old = None if args.before.lower() == "none" else old_repair(args.before)
    all_meshes = meshes(args.quick)
    results = []
    for name in TIMED:
        if name not in all_meshes:
            continue
        r = before_after(name, all_meshes[name][0], args.reps, old)
        results.append(r)
        print(r["name"], {k: r[k] for k in ("linear", "after")}, r.get("before"), flush=True)
    calib = calibration(all_meshes)
    lines = section(results, calib, cmd, args.reps, args.before, load0, _load())
    lines += NOTES.strip("\n").splitlines()
    lines += session3(results, calib)
    write_section(Path(args.out), lines)
    print(f"wrote {HEADING!r} into {args.out}")


if __name__ == "__main__":
    main()
