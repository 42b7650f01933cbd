"""Cone charts on one genus-2 surface refined by Loop subdivision (issue 22 point 3a).

The ``double_torus(n_minor)`` ladder of ``bench_topology_cones`` changes the surface with
``n_minor`` (its first FEM eigenvalue is not monotone); here the mesh is ``double_torus(24)``
and its Loop subdivisions (1, 2 levels: one limit surface). Per level: ``parametrize`` and
``build_atlas`` at the default resolution, the first 10 nonzero Laplace-Beltrami eigenvalues of
the grid on the cylinders alone (``atlas.gluing.base``) and with the cone charts against P1 FEM
on the same mesh (max relative difference), the observed order in the median edge length.

Usage: .venv/bin/python -m benchmarks.bench_topology_cones_loop  (prints the rows; the table is
in reports/topology.md, "Cone charts on one surface refined by Loop subdivision").
"""

from __future__ import annotations

import os
import time

import numpy as np
import trimesh

from corticonf.conformal import parametrize
from corticonf.operators import laplace_beltrami_eigenvalues
from corticonf.testing.meshes import double_torus
from corticonf.testing.references import fem_eigenvalues
from corticonf.transfer import build_atlas

K = 10


def main() -> None:
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f}")
    V0, F0, _ = double_torus(24)
    hs, err_a, err_b = [], [], []
    print("| Loop levels | vertices | median edge | charts | before | after | FEM mu_1 | s |")
    print("|---|---|---|---|---|---|---|---|")
    for level in range(3):
        V, F = (V0, F0) if level == 0 else trimesh.remesh.subdivide_loop(V0, F0, iterations=level)
        t = time.perf_counter()
        atlas, _ = build_atlas(V, F, parametrize((V, F)))
        fem = fem_eigenvalues(V, F, K + 1)[1:]
        base = atlas.gluing.base if getattr(atlas.gluing, "cones", None) else atlas
        before = np.abs(laplace_beltrami_eigenvalues(base, K + 1)[1:] / fem - 1).max()
        after = np.abs(laplace_beltrami_eigenvalues(atlas, K + 1)[1:] / fem - 1).max()
        edges = np.concatenate(
            [np.linalg.norm(V[F[:, i]] - V[F[:, (i + 1) % 3]], axis=1) for i in range(3)]
        )
        hs.append(float(np.median(edges)))
        err_b.append(before)
        err_a.append(after)
        shapes = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in atlas.charts)
        print(
            f"| {level} | {len(V):,} | {hs[-1]:.4f} | {shapes} | {before:.3%} | {after:.3%} "
            f"| {fem[0]:.5f} | {time.perf_counter() - t:.1f} |",
            flush=True,
        )
    for i in range(len(hs) - 1):
        lh = np.log(hs[i] / hs[i + 1])
        print(
            f"order {i} -> {i + 1}: before {np.log(err_b[i] / err_b[i + 1]) / lh:.2f}, "
            f"after {np.log(err_a[i] / err_a[i + 1]) / lh:.2f}"
        )
    print(f"load average (1 min) at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
