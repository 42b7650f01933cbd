"""Genus >= 2 in bounded time: the battery of marching-cubes torus unions, and genus 9.

Every surface of :func:`corticonf.testing.tori.battery` (2-4 tori, symmetric and not, equal and
unequal tubes) and a chain of 9 tori goes through ``parametrize`` (method ``auto`` ->
``cylinders``: basis, form choice, cut) and ``build_atlas`` at its default resolution (what
``corticonf parametrize`` runs), then the chart atlas is built at 64 cells round the longest
cylinder. Per surface: vertices, genus, parametrize and build_atlas seconds (median of
``--repeats``, genus 9 too), flipped faces, the default resolution and its owned cells no
triangle holds (with the walk of :mod:`corticonf.grid.cylinder_walk`, and rasterised alone),
vertically adjacent owned cells far apart on the surface, the chosen form's balance, its rank
among the candidates, the cylinders, whether the 64-cell atlas builds; for genus <= 4 also
whether the exhaustive search over ``[-1, 1]^(2g)`` finds the same ``y`` (its balance when
not). Writes its table as the section ``--section`` of ``reports/topology_battery.md``
(replacing a section of that name, else appended; the rest of the report is kept).

Run from the repository root: ``.venv/bin/python -m benchmarks.bench_topology_battery``.
"""

from __future__ import annotations

import argparse
import datetime
import logging
import os
import platform
import re
import statistics
import time
from pathlib import Path

import numpy as np

from corticonf.conformal.genus import (
    balance_of,
    holomorphic_basis,
    periodic_candidates,
    search_periodic_form,
)
from corticonf.conformal.param import parametrize
from corticonf.grid.cone_charts import without_cone_charts
from corticonf.grid.cylinders import cylinder_charts, vertical_steps
from corticonf.io.atomic import atomic_path
from corticonf.testing.tori import battery, mesh_genus, torus_chain, torus_union
from corticonf.transfer import build_atlas

COMMAND = ".venv/bin/python -m benchmarks.bench_topology_battery"


SECTION_NOTES = [
    "Columns: parametrize s and build_atlas s = median of the runs in brackets, min-max "
    "after it (`corticonf parametrize` runs both: stage s is their sum of medians); n = "
    "`build_atlas`'s own resolution (cells round the longest cylinder: the edge-length rule, "
    "raised where a thin cylinder needs it); uncovered = owned cells at that n that no "
    "triangle holds, with the walk and (in brackets) rasterised alone (the chart's faces and "
    "the ring across its cut sides, as before this session); far = pairs of vertically "
    "adjacent owned cells of the cylinder charts whose surface points lie more than 3 "
    "hy sqrt(lam) apart (0 on a chart that embeds; min = the smallest such step over "
    "hy sqrt(lam), 0 where a cell copies its neighbour); B, rank, cylinders, atlas at 64, "
    "search: as in the first table.",
    "",
]


def _surfaces(chain_h: float) -> dict:
    out = dict(battery())
    out["chain9"] = dict(
        tori=torus_chain(9), h=chain_h, genus=9, symmetric=False, note="nine tori in a row"
    )
    return out


def _cut_of(p) -> dict:
    Z = p.face_uv[..., 0] + 1j * p.face_uv[..., 1]
    per = np.asarray(p.periods)
    return {
        "face_chart": p.face_chart,
        "face_z": Z,
        "circumference": per[:, 0],
        "v_lo": per[:, 1],
        "height": per[:, 2],
        "critical_values": np.asarray(p.metrics["critical_values"]),
    }


def _secs(xs: list[float]) -> str:
    return f"{statistics.median(xs):.1f} ({len(xs)}, {min(xs):.1f}-{max(xs):.1f})"


def _row(name: str, spec: dict, repeats: int) -> tuple[str, dict]:
    V, F = torus_union(spec["tori"], spec["h"])
    g = int(mesh_genus(V, F))
    secs, build, p, atlas, transfer = [], [], None, None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        p = parametrize((V, F))
        secs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        atlas, transfer = build_atlas(V, F, p)
        build.append(time.perf_counter() - t0)
    m = p.metrics
    cut = _cut_of(p)
    area = 0.5 * np.linalg.norm(
        np.cross(V[p.F[:, 1]] - V[p.F[:, 0]], V[p.F[:, 2]] - V[p.F[:, 0]]), axis=1
    )
    n_def = int(transfer.spec["resolution"])
    raster_only = cylinder_charts(p.F, area, cut, n_def, walk=False).gluing.uncovered
    steps = vertical_steps(without_cone_charts(atlas), V, p.F)
    far = int(np.sum(steps > 3.0))
    try:
        at = cylinder_charts(p.F, area, cut, 64)
        atlas64 = f"yes ({at.gluing.uncovered} uncovered)"
    except ValueError as err:
        atlas64 = f"no: {err}"
    # the chosen form's integer periods y = P K x, its balance and rank among the candidates
    basis = holomorphic_basis(p.F, V=V)
    x = np.asarray(m["form"])
    P = basis.canonical.astype(float)
    y = np.rint(P @ (basis.star @ x)).astype(np.int64)
    if y[np.flatnonzero(y)[0]] > 0:
        y = -y
    bal = balance_of(basis.gradients, basis.area, x)
    ys = [c.tolist() for c in periodic_candidates(basis)["y"]]
    rank = ys.index(y.tolist()) if y.tolist() in ys else "?"
    search = "-"
    if g <= 4:
        ref = search_periodic_form(basis)
        same = ref["y"].tolist() == y.tolist()
        search = "same y" if same else f"other y, B = {ref['balance']:.4f}"
    stage = statistics.median(secs) + statistics.median(build)
    line = (
        f"| {name} | {len(V):,} | {g} | {_secs(secs)} | {_secs(build)} | {stage:.1f} | "
        f"{m['n_flipped_faces']} | {n_def} | {transfer.spec['uncovered_cells']} "
        f"({raster_only}) | {far} (min {steps.min():.2f}) | {bal:.4f} | {rank} | "
        f"{m['n_cylinders']} | {atlas64} | {search} |"
    )
    return line, {"seconds": stage, "flipped": m["n_flipped_faces"]}


def _write_section(path: Path, title: str, body: list[str]) -> None:
    """Replace the section ``## title`` of the report (up to the next ``## ``), or append it."""
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    section = "\n".join([f"## {title}", "", *body]).rstrip() + "\n"
    pat = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pat.search(text):
        text = pat.sub(lambda _: section + "\n", text, count=1).rstrip() + "\n"
    else:
        text = text.rstrip() + "\n\n" + section
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs per surface (the median)")
    ap.add_argument("--chain-h", type=float, default=0.06, help="voxel size of the genus-9 chain")
    ap.add_argument("--only", nargs="*", help="surface names (default: all)")
    ap.add_argument("--out", default="reports/topology_battery.md")
    ap.add_argument("--section", default="Session 3", help="the report section to write")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    logging.basicConfig(level=logging.WARNING)
    surfaces = _surfaces(args.chain_h)
    names = args.only or list(surfaces)
    unknown = sorted(set(names) - set(surfaces))
    if unknown:
        ap.error(f"unknown surfaces {unknown}; choose from {sorted(surfaces)}")
    load0 = os.getloadavg()
    start = datetime.datetime.now(datetime.UTC)
    rows = []
    for name in names:
        line, _ = _row(name, surfaces[name], args.repeats)
        print(line, flush=True)
        rows.append(line)
    load1 = os.getloadavg()
    only = f" --only {' '.join(names)}" if args.only else ""
    loaded = max(load0[0], load1[0]) >= 1.5
    shared = ": other jobs shared the machine, so the seconds are upper bounds" if loaded else ""
    body = [
        f"{start:%Y-%m-%d %H:%M} UTC. Command: `{COMMAND} --repeats {args.repeats}{only}` "
        f"({platform.machine()}, {os.cpu_count()} cores; load average {load0[0]:.2f} at the "
        f"start, {load1[0]:.2f} at the end{shared}).",
        "",
        *SECTION_NOTES,
        "| surface | vertices | genus | parametrize s (runs, min-max) | build_atlas s | "
        "stage s | flipped faces | n | uncovered (rasterised alone) | far (min step) | B | "
        "rank | cylinders | atlas at 64 | search |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    path = Path(args.out)
    _write_section(path, args.section, body)
    print(f"wrote {path} (section {args.section!r})")


if __name__ == "__main__":
    main()
