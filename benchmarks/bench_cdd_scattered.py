"""CDD on scattered single vertices (the workflow's "untrusted" spikes) vs harmonic filling.

Writes the head of ``reports/cdd_scattered.md`` (up to its first ``## `` section, which it
keeps). Run from the repository root::

    .venv/bin/python -m benchmarks.bench_cdd_scattered [--vertices 30]

The default workflow inpaints vertices flagged by ``corticonf untrusted``: mostly isolated
spikes, not patches. This measures, on fsaverage5 lh white, the error of both fills at that many
random isolated vertices of the sulc map and the wall time of ``cdd_on_surface`` with the
``corticonf inpaint`` defaults (its own finer atlas included).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from corticonf.conformal import parametrize
from corticonf.io.sample import fsaverage5
from corticonf.models import cdd_on_surface, mesh_harmonic_fill
from corticonf.models.surface import CDD_CELL_FRACTION
from corticonf.transfer import build_atlas

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vertices", type=int, default=30)
    ap.add_argument("--out", default=str(ROOT / "reports" / "cdd_scattered.md"))
    args = ap.parse_args()
    data = fsaverage5()
    V, F = data["lh"]["white"]
    sulc = data["lh"]["sulc"]
    param = parametrize((V, F))
    rng = np.random.default_rng(0)
    region = np.zeros(len(V), dtype=bool)
    region[rng.choice(len(V), args.vertices, replace=False)] = True
    harmonic = mesh_harmonic_fill(V, F, sulc, region)

    def rmse(x):
        return float(np.sqrt(np.mean((x - sulc)[region] ** 2)))

    rows = []
    for label, isolated in (("CDD everywhere", False), ("default: isolated -> harmonic", True)):
        t0 = time.perf_counter()
        atlas, transfer = build_atlas(
            V, F, param, cell_fraction=CDD_CELL_FRACTION, transfer_mode="linear"
        )
        res = cdd_on_surface(
            V,
            F,
            sulc,
            region,
            atlas=atlas,
            transfer=transfer,
            harmonic_isolated=isolated,
            p=1.0,
            dt=5.0,
            max_num_iter=300,
        )
        seconds = time.perf_counter() - t0
        rows.append(
            f"| {label} | {args.vertices} random isolated vertices (seed 0) | "
            f"{rmse(harmonic):.4f} | {rmse(res.values):.4f} | {res.grid.n_iter} | {seconds:.1f} |"
        )
    text = [
        "# CDD on scattered single vertices",
        "",
        "Command: `.venv/bin/python -m benchmarks.bench_cdd_scattered "
        f"--vertices {args.vertices}`.",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} CPUs, load average at the end {os.getloadavg()[0]:.2f}.",
        "",
        "fsaverage5 lh white, sulc map.",
        "",
        "| cdd_on_surface | region | RMSE harmonic (mesh) | RMSE cdd_on_surface | CDD "
        "iterations | seconds (with its atlas) |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        "A one-vertex hole has no isophotes to join: there the harmonic fill is the better "
        "interpolant, and CDD's per-part overhead dominates its cost; so `cdd_on_surface` (and "
        "`corticonf inpaint`) keep the harmonic fill at isolated vertices by default.",
        "",
    ]
    out = Path(args.out)
    # this benchmark writes the report's head only: the later "## " sections (written by
    # hand and by bench_cdd_scattered_convergence) are kept
    tail = ""
    if out.is_file():
        old = out.read_text()
        cut = old.find("\n## ")
        tail = old[cut:] if cut >= 0 else ""
    out.write_text("\n".join(text).rstrip("\n") + "\n" + tail)
    print("\n".join(text))


if __name__ == "__main__":
    main()
