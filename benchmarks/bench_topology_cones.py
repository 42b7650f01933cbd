"""Cone charts at the zeros of a genus >= 2 atlas (issue 22 point 3): before / after.

Usage: .venv/bin/python -m benchmarks.bench_topology_cones [--spectra] [--cdd [--held-out]]
[--speed]
Prints the tables of the "## Cone charts at the zeros (issue 22)" section of
reports/topology.md (markdown) to stdout; no option: all three parts.

Every figure is measured twice in the same run: on the cylinder charts alone (``before``:
``atlas.gluing.base``, the atlas :func:`corticonf.grid.cone_charts.add_cone_charts` was given,
read back at the cones by the local fit of :mod:`corticonf.grid.kinds.cones`) and with the cone
charts (``after``).

- ``--spectra``: the first 10 nonzero Laplace-Beltrami eigenvalues of the grid
  (:func:`corticonf.operators.laplace_beltrami_eigenvalues`) against P1 FEM on the same mesh,
  (1) on the ladder ``double_torus(n_minor)``, ``n_minor`` 24 / 32 / 48, each at the
  ``build_atlas`` default resolution (mesh and grid refined together; order in the median edge
  length), (2) the grid against itself on ``double_torus(24)`` and ``(64)``, n = 64 / 128 / 256
  cells round the cylinders (Richardson, max norm).
- ``--cdd``: CDD (``corticonf.testing.cdd_cases.cdd_patch``, the ``inpaint`` settings) of
  ``f = y`` on the vertices within 0.3 of each zero, and on six seeded patches away from the cuts
  (the same field and radius), rms error / the patch's range.
- ``--speed``: ``build_atlas`` and ``add_cone_charts`` on the 39,662-vertex
  ``double_torus(76)``, median of 3.
- The fluid is not measured: it runs on the cylinder charts alone (reports/fluid.md).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from corticonf.testing.meshes import double_torus
from corticonf.testing.references import fem_eigenvalues

K = 10


def _median_edge(V, F) -> float:
    e = np.concatenate(
        [np.linalg.norm(V[F[:, i]] - V[F[:, (i + 1) % 3]], axis=1) for i in range(3)]
    )
    return float(np.median(e))


def spectra_rows(ladder=(24, 32, 48), grids=(64, 128, 256), self_meshes=(24, 64)) -> list[str]:
    from corticonf.conformal import parametrize
    from corticonf.operators import laplace_beltrami_eigenvalues
    from corticonf.transfer import build_atlas

    rows = [
        "Mesh and grid refined together: `double_torus(n_minor)` through `parametrize` and "
        "`build_atlas` (default resolution); max over the eigenvalues 2..11 of "
        "|grid / FEM - 1|, FEM = P1 cotangent stiffness + consistent mass on the same mesh.",
        "",
        "| n_minor | vertices | median edge | cylinder charts | cone charts | "
        "before: max rel. diff | after: max rel. diff | after: mean rel. diff | "
        "seconds (build / eigs after) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    err_b, err_a, hs = [], [], []
    for nm in ladder:
        V, F, _ = double_torus(nm)
        p = parametrize((V, F))
        t0 = time.perf_counter()
        at, _ = build_atlas(V, F, p)
        t1 = time.perf_counter()
        fem = fem_eigenvalues(V, F, K + 1)[1:]
        base = at.gluing.base if at.gluing.cones else at
        mu_b = laplace_beltrami_eigenvalues(base, K + 1)[1:]
        t2 = time.perf_counter()
        mu_a = laplace_beltrami_eigenvalues(at, K + 1)[1:]
        t3 = time.perf_counter()
        rb, ra = np.abs(mu_b / fem - 1), np.abs(mu_a / fem - 1)
        ncyl = len(base.charts)
        cyl = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in at.charts[:ncyl])
        cones = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in at.charts[ncyl:]) or "-"
        h = _median_edge(V, F)
        hs.append(h)
        err_b.append(rb.max())
        err_a.append(ra.max())
        rows.append(
            f"| {nm} | {len(V):,} | {h:.4f} | {cyl} | {cones} | {rb.max():.3%} | {ra.max():.3%} "
            f"| {ra.mean():.3%} | {t1 - t0:.1f} / {t3 - t2:.1f} |"
        )
        print(f"spectra n_minor {nm} done", flush=True)
    orders = []
    for i in range(len(hs) - 1):
        lh = np.log(hs[i] / hs[i + 1])
        orders.append(
            f"{ladder[i]} -> {ladder[i + 1]}: before {np.log(err_b[i] / err_b[i + 1]) / lh:.2f}, "
            f"after {np.log(err_a[i] / err_a[i + 1]) / lh:.2f}"
        )
    rows += ["", "Observed order (in the median edge length): " + "; ".join(orders) + ".", ""]
    # the grid against itself on one mesh, a coarse and a fine one
    for nm in self_meshes:
        rows += _self_refinement(nm, grids)
    return rows


def _self_refinement(nm: int, grids) -> list[str]:
    """The grid against itself and against FEM on one mesh, n = ``grids`` round the
    cylinders, before / after."""
    from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
    from corticonf.grid.cone_charts import add_cone_charts
    from corticonf.grid.cylinders import cylinder_atlas
    from corticonf.operators import laplace_beltrami_eigenvalues

    V, F, _ = double_torus(nm)
    b = holomorphic_basis(F, V=V)
    x = best_periodic_form(b)["x"]
    rows = [
        f"The grid against itself on `double_torus({nm})` ({len(V):,} vertices; "
        "`cylinder_atlas(basis, best_periodic_form, n)`, cone charts by `add_cone_charts`): "
        "max over the eigenvalues 2..11 of |grid / FEM - 1| and of |mu_n - mu_2n|.",
        "",
        "| n | before: max rel. diff to FEM | after: max rel. diff to FEM | after: cells "
        "(cylinders + cones) | seconds (eigs after) |",
        "|---|---|---|---|---|",
    ]
    fem = fem_eigenvalues(V, F, K + 1)[1:]
    mus = {"before": {}, "after": {}}
    for n in grids:
        base = cylinder_atlas(b, x, n=n)
        at = add_cone_charts(base, V, F, b.area)
        mus["before"][n] = laplace_beltrami_eigenvalues(base, K + 1)[1:]
        t0 = time.perf_counter()
        mus["after"][n] = laplace_beltrami_eigenvalues(at, K + 1)[1:]
        dt = time.perf_counter() - t0
        cells = sum(int(c.owned.sum()) for c in at.charts)
        rows.append(
            f"| {n} | {np.abs(mus['before'][n] / fem - 1).max():.3%} | "
            f"{np.abs(mus['after'][n] / fem - 1).max():.3%} | {cells:,} | {dt:.1f} |"
        )
        print(f"spectra double_torus({nm}) n {n} done", flush=True)
    text = []
    for key in ("before", "after"):
        m = mus[key]
        d = [np.abs(m[grids[i]] - m[grids[i + 1]]).max() for i in range(len(grids) - 1)]
        o = [np.log2(d[i] / d[i + 1]) for i in range(len(d) - 1)]
        e = [np.abs(m[n] / fem - 1).max() for n in grids]
        text.append(
            f"{key}: |mu_n - mu_2n| " + ", ".join(f"{v:.3g}" for v in d)
            + " (order " + ", ".join(f"{v:.2f}" for v in o) + "), against FEM order "
            + ", ".join(f"{np.log2(e[i] / e[i + 1]):.2f}" for i in range(len(e) - 1))
        )  # fmt: skip
    return rows + ["", "Observed orders: " + "; ".join(text) + ".", ""]


#: the CDD part's meshes: the tests' (tuned: the cone charts' lam blend was chosen on it) and
#: two held out
CDD_MESHES = {
    "double_torus(24)": lambda: double_torus(24),
    "double_torus(24, jitter=0.3, seed=1) (held out)": lambda: double_torus(24, jitter=0.3, seed=1),
    "double_torus(32, jitter=0.25) (held out)": lambda: double_torus(32, jitter=0.25),
}


def cdd_rows(mesh: str = "double_torus(24)") -> list[str]:
    from corticonf.conformal.genus import holomorphic_basis
    from corticonf.testing.cdd_cases import cdd_patch, genus2_inpaint_setup

    V, F, _ = CDD_MESHES[mesh]()
    b = holomorphic_basis(F, V=V)
    at, tr, cut_vertices, zeros = genus2_inpaint_setup(V, F, b)
    base = at.gluing.base
    rng = np.random.default_rng(1)
    d_cut = np.linalg.norm(V[:, None] - V[cut_vertices][None], axis=2).min(axis=1)
    away = rng.choice(np.flatnonzero(d_cut > 1.0), 6, replace=False)
    f = V[:, 1]
    shapes = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in at.charts)
    rows = [
        f"Mesh `{mesh}`; atlas (the `inpaint` stage's): {shapes}"
        " cells (cylinders, then the cone charts); `f = y`, patches of radius 0.3.",
        "",
        "| patch | vertices | range | rms harmonic / range | before: rms CDD / range | "
        "after: rms CDD / range | after: max change outside | seconds after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    import dataclasses

    tr_base = dataclasses.replace(
        tr, atlas=base, _rasters=tr._rasters[: len(base.charts)],
        _charts=tr._charts[: len(base.charts)], cone=tr.cone.base,
    )  # fmt: skip
    for label, v in [(f"at zero {int(z)}", int(z)) for z in zeros] + [
        (f"away {i}", int(v)) for i, v in enumerate(away)
    ]:
        reg, fb, harm = cdd_patch(V, F, f, v, base, tr_base, radius=0.3)
        t0 = time.perf_counter()
        reg, fa, _ = cdd_patch(V, F, f, v, at, tr, radius=0.3)
        dt = time.perf_counter() - t0
        rg = float(np.ptp(f[reg]))

        def rel(x, reg=reg, rg=rg):
            return np.sqrt(np.mean((x - f)[reg] ** 2)) / rg

        rows.append(
            f"| {label} | {int(reg.sum())} | {rg:.3f} | {rel(harm):.1%} | {rel(fb):.1%} | "
            f"{rel(fa):.1%} | {np.abs(fa - f)[~reg].max():.1e} | {dt:.1f} |"
        )
        print(f"cdd {label} done", flush=True)
    rows.append("")
    return rows


def speed_rows(n_minor: int = 76, repeats: int = 3) -> list[str]:
    """``build_atlas`` (default resolution, cone charts included) and ``add_cone_charts`` alone
    on ``double_torus(n_minor)``: median of ``repeats`` wall and CPU seconds."""
    from corticonf.conformal import parametrize
    from corticonf.grid.cone_charts import add_cone_charts
    from corticonf.transfer import build_atlas

    V, F, _ = double_torus(n_minor)
    p = parametrize((V, F))
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    runs = {"build_atlas (with cone charts)": [], "add_cone_charts alone": []}
    loads = []
    for _ in range(repeats):
        loads.append(os.getloadavg()[0])
        w0, c0 = time.perf_counter(), time.process_time()
        at, _ = build_atlas(V, F, p)
        runs["build_atlas (with cone charts)"].append(
            (time.perf_counter() - w0, time.process_time() - c0)
        )
        base = at.gluing.base
        w0, c0 = time.perf_counter(), time.process_time()
        add_cone_charts(base, V, F, area)
        runs["add_cone_charts alone"].append((time.perf_counter() - w0, time.process_time() - c0))
    shapes = ", ".join(f"{c.shape[0]}x{c.shape[1]}" for c in at.charts)
    rows = [
        f"Speed on `double_torus({n_minor})` ({len(V):,} vertices; charts {shapes}); median of "
        f"{repeats}, load average (1 min) at the runs: "
        + ", ".join(f"{x:.1f}" for x in loads) + ".",
        "",
        "| stage | wall s (median) | CPU s (median) | wall runs |",
        "|---|---|---|---|",
    ]  # fmt: skip
    for k, v in runs.items():
        w = [a for a, _ in v]
        c = [b for _, b in v]
        rows.append(
            f"| {k} | {np.median(w):.2f} | {np.median(c):.2f} | "
            + ", ".join(f"{x:.2f}" for x in w) + " |"
        )  # fmt: skip
    return rows + [""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spectra", action="store_true")
    ap.add_argument("--cdd", action="store_true")
    ap.add_argument("--speed", action="store_true")
    ap.add_argument(
        "--held-out", action="store_true", help="the CDD part also on the two held-out meshes"
    )
    args = ap.parse_args()
    every = not (args.spectra or args.cdd or args.speed)
    lines = [
        "Command: `.venv/bin/python -m benchmarks.bench_topology_cones` "
        f"(machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; load at start {os.getloadavg()[0]:.2f}).",
        "",
    ]
    if every or args.spectra:
        lines += spectra_rows()
    if every or args.cdd:
        for mesh in list(CDD_MESHES)[: 3 if args.held_out else 1]:
            lines += cdd_rows(mesh)
    if every or args.speed:
        lines += speed_rows()
    lines.append(f"Load at end {os.getloadavg()[0]:.2f}.")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
