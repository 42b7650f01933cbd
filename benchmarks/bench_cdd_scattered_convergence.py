"""CDD to its steady state on a scattered region of a 41k-vertex cortex (issue 22, session 2).

Prints the markdown of section "Convergence (issue 22, session 2)" of
``reports/cdd_scattered.md``. Run from the repository root::

    .venv/bin/python -m benchmarks.bench_cdd_scattered_convergence [--balls 40] [--repeats 3]

The cortex is fsaverage5 lh white subdivided once (40962 vertices, midpoints on the edges;
the sulc map interpolated linearly there), so the map is known at every vertex: the region's
true values are the map's own. The region is ``--balls`` balls of radius ``--radius`` mm round
random vertices (seed 0), a few hundred vertices in clusters, the shape of the ``inpaint``
stage's region on a cortex whose topology was corrected. ``cdd_on_surface`` runs with the
``corticonf inpaint`` defaults (``p 1``, ``dt 5``, ``tol 1e-4``, ``max_num_iter 300``,
``kappa_scale`` half the median edge, ``CDD_CELL_FRACTION``) on one atlas built once; the
``kappa_reg = 0`` row is the unregularised ``g = |kappa|`` of the scheme before issue 22 (the
same iterates, stopped only by the iteration limit). Seconds are the median of ``--repeats``
runs of ``cdd_on_surface`` (its mesh harmonic start included, the atlas not).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import trimesh

from corticonf.conformal import parametrize
from corticonf.io.sample import fsaverage5
from corticonf.models import cdd_on_surface, mesh_harmonic_fill
from corticonf.models.surface import CDD_CELL_FRACTION
from corticonf.transfer import build_atlas

COMMAND = ".venv/bin/python -m benchmarks.bench_cdd_scattered_convergence"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--balls", type=int, default=40)
    ap.add_argument("--radius", type=float, default=2.5, help="ball radius, mm")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    data = fsaverage5()
    V0, F0 = data["lh"]["white"]
    V, F, attributes = trimesh.remesh.subdivide(
        V0, F0, vertex_attributes={"sulc": data["lh"]["sulc"]}
    )
    sulc = np.asarray(attributes["sulc"], dtype=np.float64)
    t0 = time.perf_counter()
    param = parametrize((V, F))
    atlas, transfer = build_atlas(
        V, F, param, cell_fraction=CDD_CELL_FRACTION, transfer_mode="linear"
    )
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    region = np.zeros(len(V), dtype=bool)
    for c in rng.choice(len(V), args.balls, replace=False):
        region |= np.linalg.norm(V - V[c], axis=1) < args.radius
    span = float(np.ptp(sulc[~region]))

    def rmse(x):
        return float(np.sqrt(np.mean((x - sulc)[region] ** 2))) / span

    harmonic = mesh_harmonic_fill(V, F, sulc, region)
    rows = [f"| harmonic (mesh) | {rmse(harmonic):.4f} | - | - | - | - |"]
    for label, kw in (("CDD (kappa_reg default)", {}), ("CDD, kappa_reg = 0", {"kappa_reg": 0.0})):
        seconds = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = cdd_on_surface(
                V,
                F,
                sulc,
                region,
                atlas=atlas,
                transfer=transfer,
                p=1.0,
                dt=5.0,
                tol=1e-4,
                max_num_iter=300,
                **kw,
            )
            seconds.append(time.perf_counter() - t0)
        g = res.grid
        rows.append(
            f"| {label} | {rmse(res.values):.4f} | {g.n_iter} | {g.converged} | "
            f"{g.info['residual'][-1]:.1e} | {statistics.median(seconds):.2f} |"
        )
    text = [
        f"Command: `{COMMAND} --balls {args.balls} --radius {args.radius} "
        f"--repeats {args.repeats}`.",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, load average at the end {os.getloadavg()[0]:.2f}.",
        "",
        f"fsaverage5 lh white subdivided once ({len(V)} vertices), sulc; region: {args.balls} "
        f"balls of {args.radius} mm, {int(region.sum())} vertices; atlas "
        f"{' + '.join('x'.join(map(str, c.shape)) for c in atlas.charts)} cells "
        f"(parametrize + atlas {setup:.1f} s, not in the seconds below).",
        "",
        "| fill | rms error / range | iterations | converged | steady residual | "
        f"seconds (median of {args.repeats}) |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    print("\n".join(text))


if __name__ == "__main__":
    main()
