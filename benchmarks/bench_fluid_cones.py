"""The genus-2 surface fluid next to a zero of the form (issue 22 point 3(c)): the error in the
cells within a fixed surface distance of a zero, under refinement, on the cylinder charts alone
(``cylinder_atlas``) and with the cone charts at the zeros (``add_cone_charts``;
``SurfaceFluid(..., cone_charts=True)``). It prints the tables of the section "The fluid next
to a zero (issue 22 point 3c)" of ``reports/fluid.md``: first the before / after table (the
same runs on both atlases, to ``T_AFTER``; at n = 32 no cone chart is built on these meshes:
a zero's disk is under one cell), then, unless ``--skip-diagnostics``, the cylinders' table
with one ingredient swapped at a time.

The flow has a known answer: an eigenmode ``x`` of the atlas's own tied Laplacian
(``-L x = mu lam x``, :func:`corticonf.fluid.cone_diagnostics.steady_mode`) as vorticity, no
harmonic part. Its stream function is ``-x / mu`` exactly (the same discrete operator; checked
in the last column), its velocity is tangent
to its level sets, so ``u . grad omega = 0``: at ``nu = 0`` it is a steady solution of Euler,
and under ``nu > 0`` it decays at the Crank-Nicolson rate ``r = (1 - dt nu mu / 2) / (1 + dt
nu mu / 2)`` per step. Whatever moves it otherwise is the transport: the departure points
(velocity from ``psi``, the bilinear backtrace across the cuts) and the cubic reads of the
cylinder sampler (``grid/cylinder_sampling.py``).

Runs, each to ``T = 0.2`` with ``dt = 0.01 * 32 / n`` (CFL ~0.5 at the zero):

* ``steady``: ``nu = 0``, both limiters off (the scheme's own transport error);
* ``steady, bilinear reads``: the same with the advected reads bilinear (one ingredient
  swapped: is it the cubic stencil crossing the cone's fan?);
* ``steady, Euler departures``: the departure points ``x - dt u`` (no midpoint backtrace);
* ``steady, cone cells frozen`` / ``cut rows next to the zero frozen``: no transport in the
  owned cells within twice the smallest cell-to-zero distance (a few cells at the cone) / in
  the two owned rows each side of a cut within ``R`` of a zero (their exact answer: a steady
  flow stays put), to see where the error is born;
* ``default``: ``nu = 0.01``, limiters on (the defaults), against ``r^steps x``.

Mode 1 (the first non-constant one, fast next to the zeros), both signs (``-x`` is the same
flow backwards), and mode 2 (slow there). The first mode is the energy maximum at its
enstrophy, so with the default energy limiter every step is infeasible and its fallback keeps
the state exactly (the ``default`` rows of mode 1: round-off, not accuracy).

Error: ``|omega(T) - omega_exact|`` over ``max |omega_0| = 1``; "near": the owned cells whose
centre (on the mesh, through its face and barycentric coordinates) is within 3D distance
``R = 0.8`` of a zero vertex (fixed across ``n``; the double tori are 7.4 x 3.4 x 1);
"far": beyond ``2 R``. Max and area-weighted RMS, and the observed order between successive
``n``. Also the largest surface speed ``sqrt(lam) |u|`` near and far (the state is the same
field at every ``n``, so it should converge), and where the largest near error sits.

Meshes: ``double_torus(24)`` (the tests' mesh: the cone charts' reads and ties were chosen
on it, so its rows are tuned) and the held-out ``double_torus(32, jitter=0.25)``.

Run: ``.venv/bin/python -m benchmarks.bench_fluid_cones [--sizes 32 64 128]
[--after-sizes 64 128 256] [--skip-diagnostics]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from corticonf.conformal.genus import best_periodic_form, holomorphic_basis
from corticonf.fluid import SurfaceFluid
from corticonf.fluid.cone_diagnostics import steady_mode, zero_distance
from corticonf.grid.cone_charts import add_cone_charts
from corticonf.grid.cylinders import cylinder_atlas
from corticonf.testing.meshes import double_torus

MESHES = {
    "double_torus(24)": lambda: double_torus(24),
    "double_torus(32, jitter=0.25) (held out)": lambda: double_torus(32, jitter=0.25),
}
R_NEAR = 0.8
T_END = 0.2
#: "at the cone": the owned cells within this many times the smallest owned cell's
#: distance to a zero (a few cells, shrinking with the grid)
CONE_CELLS = 2.0


def swap_departures(fl, euler: bool, frozen: np.ndarray | None) -> None:
    """One ingredient swapped in the fluid's transport: Euler departure points ``x - dt u``
    instead of the midpoint backtrace (``euler``), and/or no transport at all in the
    ``frozen`` cells (unknowns; their departure point is their own centre, the exact answer
    of a steady flow)."""
    tr = fl.transport
    own = tr.departures

    def departures(vel_mid, dt, midpoint=True):
        kk, du, dv = own(vel_mid, dt, midpoint=midpoint and not euler)
        if frozen is not None:
            _, U, V = tr.cells
            du, dv = np.where(frozen, U, du), np.where(frozen, V, dv)
        return kk, du, dv

    tr.departures = departures


def run(
    atlas,
    basis,
    dist,
    n: int,
    nu: float,
    limiters: bool,
    bilinear: bool = False,
    euler: bool = False,
    freeze: str | None = None,
    j: int = 1,
    sign: float = 1.0,
    t_end: float = T_END,
):
    """One run (module docstring): errors near / far, speeds, where the largest near error is."""
    cones = bool(getattr(atlas.gluing, "cones", None))
    fl = SurfaceFluid(
        atlas,
        nu=nu,
        dt=0.01 * 32 / n,
        basis=basis,
        limiter=limiters,
        energy_limiter=limiters,
        cone_charts=cones,
    )
    if bilinear:
        # one ingredient swapped: the advected reads by the bilinear sampler
        fl.transport.sampler = fl.linear_sampler
    mu, x = steady_mode(fl.system, j)
    x = sign * x
    fl.set_vorticity(fl.system.scatter(x))
    # the Poisson solve reproduces the mode's stream function -x / mu (the same operator),
    # up to the constant it pins
    res = (fl.system.gather(fl.psi) + x / mu) * mu
    psi_err = float(res.max() - res.min())
    om0 = [w.copy() for w in fl.omega]
    charts = atlas.charts
    d_min = min(float(d[c.owned].min()) for c, d in zip(charts, dist, strict=True))
    cone = [c.owned & (d < CONE_CELLS * d_min) for c, d in zip(charts, dist, strict=True)]
    if euler or freeze:
        frozen = None
        if freeze is not None:
            # "cone": the cells at the cone; "cut": the two owned rows each side of the cuts
            # within R_NEAR of a zero (where the largest error sits)
            rows = [np.arange(c.shape[0])[:, None] for c in charts]
            cut = [
                c.owned & (d < R_NEAR) & ((r <= 2) | (r >= c.shape[0] - 3))
                for c, d, r in zip(charts, dist, rows, strict=True)
            ]
            mask = cone if freeze == "cone" else cut
            frozen = fl.system.gather([m.astype(float) for m in mask]) > 0.5
        swap_departures(fl, euler, frozen)
    annulus = [c.owned & (d < R_NEAR) & ~m for c, d, m in zip(charts, dist, cone, strict=True)]
    near = [c.owned & (d < R_NEAR) for c, d in zip(charts, dist, strict=True)]
    far = [c.owned & (d > 2 * R_NEAR) for c, d in zip(charts, dist, strict=True)]
    speed = [np.hypot(a, b) * np.sqrt(c.lam) for (a, b), c in zip(fl.velocity, charts, strict=True)]
    steps = int(round(t_end / fl.dt))
    for _ in range(steps):
        fl.step()
    r = (1 - 0.5 * fl.dt * nu * mu) / (1 + 0.5 * fl.dt * nu * mu)
    err = [np.abs(w - r**steps * w0) for w, w0 in zip(fl.omega, om0, strict=True)]

    def norms(mask):
        e = np.concatenate([a[m] for a, m in zip(err, mask, strict=True)])
        if e.size == 0:
            return float("nan"), float("nan"), 0
        cw = atlas.cell_weights()  # the partition of unity with cone charts
        w = np.concatenate([wk[m] for wk, m in zip(cw, mask, strict=True)])
        return float(e.max()), float(np.sqrt((e**2 * w).sum() / w.sum())), int(e.size)

    k = int(np.argmax([a[m].max(initial=-1.0) for a, m in zip(err, near, strict=True)]))
    iy, ix = np.unravel_index(np.argmax(np.where(near[k], err[k], -1)), err[k].shape)
    ny = charts[k].shape[0]
    ncyl = len(charts) - len(getattr(atlas.gluing, "cones", None) or [])
    rows_from_cut = int(min(iy - 1, ny - 2 - iy)) if k < ncyl else -1
    cone_err = [float(err[i][charts[i].owned].max()) for i in range(ncyl, len(charts))]
    return {
        "cone chart": max(cone_err) if cone_err else float("nan"),
        "psi": psi_err,
        "near": norms(near),
        "annulus": norms(annulus),
        "cone cells": int(sum(int(m.sum()) for m in cone)),
        "far": norms(far),
        "speed": tuple(
            max(float(s[m].max(initial=0.0)) for s, m in zip(speed, mask, strict=True))
            for mask in (near, far)
        ),
        "where": (float(dist[k][iy, ix]), rows_from_cut),
        "steps": steps,
        "limited": fl.energy_limited_steps,
        "infeasible": fl.energy_infeasible_steps,
    }


def order(a: float, b: float) -> str:
    return f"{np.log2(a / b):.2f}" if a > 0 and b > 0 else "-"


#: the runs of the before / after table
AFTER_VARIANTS = {
    "mode 1, steady": dict(nu=0.0, limiters=False),
    "mode 1 reversed (-x), steady": dict(nu=0.0, limiters=False, sign=-1.0),
    "mode 2, steady": dict(nu=0.0, limiters=False, j=2),
}
#: the before / after table's runs end here (a quarter of T_END: its n = 256 rows are the cost)
T_AFTER = 0.05


def face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """3D area of every face."""
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def after_table(sizes) -> list[str]:
    """Before (the cylinder charts alone) and after (with the cone charts of
    :func:`corticonf.grid.cone_charts.add_cone_charts`, the fluid's reads next to a zero on
    them: :class:`corticonf.grid.cone_sampling.ConeAtlasSampler`), the same runs."""
    lines = [
        "| mesh | run | n | before: near max (order) | after: near max (order) "
        "| after: near RMS (order) | after: far max (order) | after: max on the cone charts' "
        "owned cells (order) | after: largest near error: 3D dist, rows from cut (-1: cone "
        "chart) | after: mu psi + x |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, make in MESHES.items():
        V, F, _ = make()
        basis = holomorphic_basis(F, V=V)
        form = best_periodic_form(basis)
        area = face_areas(V, F)
        pairs = {}
        for n in sizes:
            base = cylinder_atlas(basis, form["x"], n=n)
            cone = add_cone_charts(base, V, F, area)
            pairs[n] = [
                (a, zero_distance(a, V, F)) if a is not None else None for a in (base, cone)
            ]
        for label, kw in AFTER_VARIANTS.items():
            prev = None
            for n in sizes:
                before = run(pairs[n][0][0], basis, pairs[n][0][1], n, t_end=T_AFTER, **kw)
                if pairs[n][1] is None:
                    lines.append(
                        f"| {name} | {label} | {n} | {before['near'][0]:.2e} | no cone chart "
                        "built (a zero's disk under one cell) | | | | | |"
                    )
                    print(lines[-1], flush=True)
                    continue
                after = run(pairs[n][1][0], basis, pairs[n][1][1], n, t_end=T_AFTER, **kw)
                now = (before["near"][0], after["near"][0], after["near"][1], after["far"][0],
                       after["cone chart"])  # fmt: skip
                o = [""] * 5
                if prev is not None:
                    o = [f" ({order(p, q)})" for p, q in zip(prev, now, strict=True)]
                prev = now
                lines.append(
                    f"| {name} | {label} | {n} | {now[0]:.2e}{o[0]} | {now[1]:.2e}{o[1]} | "
                    f"{now[2]:.2e}{o[2]} | {now[3]:.2e}{o[3]} | {now[4]:.2e}{o[4]} | "
                    f"{after['where'][0]:.3f}, {after['where'][1]} | {after['psi']:.0e} |"
                )
                print(lines[-1], flush=True)
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument(
        "--after-sizes",
        type=int,
        nargs="+",
        default=[64, 128, 256],
        help="grid sizes of the before / after table (cone charts need n >= 64 here)",
    )
    ap.add_argument(
        "--skip-diagnostics",
        action="store_true",
        help="only the before / after table (not the table of swapped ingredients)",
    )
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = [
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; load at start {os.getloadavg()[0]:.2f}",
        "",
        "| mesh | run | n | near cells (at the cone) | near max (order) | near RMS (order) "
        "| near but not at the cone: max (order) | far max (order) | far RMS (order) "
        "| speed near / far | largest near error: 3D dist, rows from cut "
        "| mu psi + x (peak to peak) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    variants = {
        "mode 1, steady": dict(nu=0.0, limiters=False),
        "mode 1 reversed (-x), steady": dict(nu=0.0, limiters=False, sign=-1.0),
        "mode 1, steady, bilinear reads": dict(nu=0.0, limiters=False, bilinear=True),
        "mode 1, steady, Euler departures": dict(nu=0.0, limiters=False, euler=True),
        "mode 1, steady, cone cells frozen": dict(nu=0.0, limiters=False, freeze="cone"),
        "mode 1, steady, cut rows next to the zero frozen": dict(
            nu=0.0, limiters=False, freeze="cut"
        ),
        "mode 1, default (nu=0.01, limiters on)": dict(nu=0.01, limiters=True),
        "mode 2, steady": dict(nu=0.0, limiters=False, j=2),
        "mode 2, default (nu=0.01, limiters on)": dict(nu=0.01, limiters=True, j=2),
    }
    after_lines = after_table(args.after_sizes)
    for name, make in MESHES.items():
        if args.skip_diagnostics:
            break
        V, F, _ = make()
        basis = holomorphic_basis(F, V=V)
        form = best_periodic_form(basis)
        atlases = {}
        for n in args.sizes:
            atlas = cylinder_atlas(basis, form["x"], n=n)
            atlases[n] = (atlas, zero_distance(atlas, V, F))
        for label, kw in variants.items():
            prev = None
            for n in args.sizes:
                res = run(atlases[n][0], basis, atlases[n][1], n, **kw)
                nm, nr, cells = res["near"]
                am = res["annulus"][0]
                fm, fr, _ = res["far"]
                now = (nm, nr, am, fm, fr)
                o = [""] * 5
                if prev is not None:
                    o = [f" ({order(p, q)})" for p, q in zip(prev, now, strict=True)]
                prev = now
                lines.append(
                    f"| {name} | {label} | {n} | {cells} ({res['cone cells']}) | "
                    f"{nm:.2e}{o[0]} | {nr:.2e}{o[1]} | {am:.2e}{o[2]} | {fm:.2e}{o[3]} | "
                    f"{fr:.2e}{o[4]} | {res['speed'][0]:.2f} / {res['speed'][1]:.2f} | "
                    f"{res['where'][0]:.3f}, {res['where'][1]} | {res['psi']:.0e} |"
                )
                print(lines[-1], flush=True)
    if args.skip_diagnostics:
        lines = lines[:1]
    lines += ["", *after_lines]
    lines.append(f"\nload at end {os.getloadavg()[0]:.2f}; total {time.perf_counter() - t0:.0f} s")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
