"""Cone charts on one genus-2 surface refined by Loop subdivision (issue 22 point 3a).

The ``double_torus(n_minor)`` ladder of ``bench_topology_cones`` changes the surface with
``n_minor`` (its first FEM eigenvalue is not monotone); here the mesh is ``double_torus(24)``
and its Loop subdivisions (1, 2 levels: one limit surface). Per level: ``parametrize`` and
``build_atlas`` at the default resolution, the first 10 nonzero Laplace-Beltrami eigenvalues of
the grid on the cylinders alone (``atlas.gluing.base``) and with the cone charts against P1 FEM
on the same mesh (max relative difference), the observed order in the median edge length.

The references: P1 FEM converges at ``O(h^2)`` to the limit surface's eigenvalues, so the
grid is also compared with FEM one Loop level finer and with the Richardson extrapolation
``mu_L + (mu_L - mu_(L-1)) / 3`` of FEM on the two finest levels (``L = 3``, 254,974
vertices; "limit"), per eigenvalue; "worst" names the eigenvalue carrying the max (2 is the
first nonzero one, the neck mode), "3..11" is the max without it, "fine" the grid at half the
default cell size (``cell_fraction=0.5``).

Usage: .venv/bin/python -m benchmarks.bench_topology_cones_loop [--no-fine] [--held-out]
(prints the rows; the tables are in reports/topology.md, "Cone charts on one surface refined by
Loop subdivision" and "The eigenvalue floor (session 2, helper)"). ``--held-out`` runs the
same on ``double_torus(32, jitter=0.25)`` and its first Loop level (FEM to level 2).
"""

from __future__ import annotations

import argparse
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


def _level(V0: np.ndarray, F0: np.ndarray, level: int) -> tuple[np.ndarray, np.ndarray]:
    if level == 0:
        return V0, F0
    return trimesh.remesh.subdivide_loop(V0, F0, iterations=level)


def _rel(mu: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.abs(mu / ref - 1)


def _order(errs: list[float], hs: list[float]) -> str:
    return ", ".join(
        f"{np.log(errs[i] / errs[i + 1]) / np.log(hs[i] / hs[i + 1]):.2f}"
        for i in range(len(errs) - 1)
    )


def ladder(V0: np.ndarray, F0: np.ndarray, levels: int, fem_levels: int, fine: bool) -> None:
    """Print the rows of one Loop ladder: grid levels ``0..levels-1``, FEM ``0..fem_levels-1``."""
    fem = []
    for level in range(fem_levels):
        V, F = _level(V0, F0, level)
        t = time.perf_counter()
        fem.append(fem_eigenvalues(V, F, K + 1)[1:])
        print(
            f"FEM level {level}: {len(V):,} vertices, {time.perf_counter() - t:.1f} s", flush=True
        )
    limit = fem[-1] + (fem[-1] - fem[-2]) / 3
    for level in range(fem_levels):
        dev = 100 * np.abs(fem[level] / limit - 1).max()
        print(f"FEM level {level} against the limit: max {dev:.3f}%")
    hs: list[float] = []
    cols: dict[str, list[float]] = {}
    head = (
        "| Loop levels | vertices | median edge | charts | before | after | after vs FEM next "
        "| after vs limit (worst) | after vs limit, 3..11 | fine vs FEM | fine vs limit (worst) "
        "| s |"
    )
    print(head)
    print("|---" * 12 + "|")
    for level in range(levels):
        V, F = _level(V0, F0, level)
        t = time.perf_counter()
        param = parametrize((V, F))
        atlas, _ = build_atlas(V, F, param)
        base = atlas.gluing.base if getattr(atlas.gluing, "cones", None) else atlas
        before = _rel(laplace_beltrami_eigenvalues(base, K + 1)[1:], fem[level])
        mu = laplace_beltrami_eigenvalues(atlas, K + 1)[1:]
        row = {
            "before": before.max(),
            "after": _rel(mu, fem[level]).max(),
            "next": _rel(mu, fem[level + 1]).max() if level + 1 < fem_levels else np.nan,
            "limit": _rel(mu, limit).max(),
            "limit3": _rel(mu, limit)[1:].max(),
        }
        worst = int(np.argmax(_rel(mu, limit))) + 2
        fine_txt = "-", "-"
        if fine:
            fatlas, _ = build_atlas(V, F, param, cell_fraction=0.5)
            fmu = laplace_beltrami_eigenvalues(fatlas, K + 1)[1:]
            row["fine"], row["fine_limit"] = _rel(fmu, fem[level]).max(), _rel(fmu, limit).max()
            fworst = int(np.argmax(_rel(fmu, limit))) + 2
            fine_txt = f"{row['fine']:.3%}", f"{row['fine_limit']:.3%} ({fworst})"
        for key, val in row.items():
            cols.setdefault(key, []).append(float(val))
        edges = np.concatenate(
            [np.linalg.norm(V[F[:, i]] - V[F[:, (i + 1) % 3]], axis=1) for i in range(3)]
        )
        hs.append(float(np.median(edges)))
        shapes = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in atlas.charts)
        nxt = "-" if np.isnan(row["next"]) else f"{row['next']:.3%}"
        print(
            f"| {level} | {len(V):,} | {hs[-1]:.4f} | {shapes} | {row['before']:.3%} "
            f"| {row['after']:.3%} | {nxt} | {row['limit']:.3%} ({worst}) "
            f"| {row['limit3']:.3%} | {fine_txt[0]} | {fine_txt[1]} "
            f"| {time.perf_counter() - t:.1f} |",
            flush=True,
        )
    for key, errs in cols.items():
        if len(errs) > 1 and not np.isnan(errs[-1]):
            print(f"order ({key}): {_order(errs, hs)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-fine", action="store_true", help="skip the half-size grid")
    ap.add_argument("--held-out", action="store_true", help="the jittered double_torus(32)")
    args = ap.parse_args()
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f}")
    if args.held_out:
        V0, F0, _ = double_torus(32, jitter=0.25)
        ladder(V0, F0, levels=2, fem_levels=3, fine=not args.no_fine)
    else:
        V0, F0, _ = double_torus(24)
        ladder(V0, F0, levels=3, fem_levels=4, fine=not args.no_fine)
    print(f"load average (1 min) at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
