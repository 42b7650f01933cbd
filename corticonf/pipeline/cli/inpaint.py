"""``corticonf inpaint``: CDD inpainting of a per-vertex map inside a region, on the charts."""

from __future__ import annotations

import logging

from corticonf.pipeline.parameters import add_option

logger = logging.getLogger(__name__)


def _last(value) -> float | None:
    """A float of a scalar or the last of a history; None when absent or empty."""
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        return float(value[-1]) if value else None
    return float(value)


def add_parser(sub):
    p = sub.add_parser(
        "inpaint",
        help="CDD (curvature-driven diffusion) inpainting of a map inside a region",
        description="Curvature-driven diffusion inpainting (Lui, Wang & Chan 2005, eq. 25-31; "
        "Chan & Shen 2001) on the conformal chart grids of --param, started from the mesh "
        "harmonic fill. Vertices outside --region keep their input values exactly. MAP, "
        "--region and the output are in the INPUT vertex order when --vertex-map is given; "
        "--region may also be on the cleaned surface (corticonf untrusted's mask, "
        "--region-space). An empty region passes the map through unchanged (the report says "
        "refilled: false).",
    )
    p.add_argument("surface", help="cleaned surface (e.g. *_desc-clean_white.surf.gii)")
    p.add_argument("map", help="per-vertex map to inpaint")
    p.add_argument("--param", required=True, help="parametrization .npz (`corticonf parametrize`)")
    p.add_argument("--region", required=True, help="region to inpaint (.label or a 0/1 .label.gii)")
    p.add_argument(
        "--region-space",
        choices=("auto", "input", "clean"),
        default="auto",
        help="vertex order of --region: 'clean' (one value per cleaned vertex, as `corticonf "
        "untrusted` writes it), 'input', or 'auto' (by its length; default)",
    )
    p.add_argument(
        "--region-report",
        help="the region's JSON report (`corticonf untrusted --report`): its counts per source "
        "are copied into this report",
    )
    p.add_argument("-o", "--output", required=True, help="inpainted map (*.shape.gii)")
    p.add_argument("--report", help="JSON report (default: beside the output, extension .json)")
    p.add_argument("--vertex-map", help="vertex map .npz from `corticonf clean`")
    add_option(p, "inpaint", "--p")
    add_option(p, "inpaint", "--dt")
    add_option(p, "inpaint", "--tol")
    add_option(p, "inpaint", "--max-num-iter")
    add_option(p, "inpaint", "--kappa-scale")
    add_option(p, "inpaint", "--cell-fraction")
    p.set_defaults(func=run)
    return p


def run(args) -> None:
    import time

    import numpy as np

    from corticonf.errors import InputError
    from corticonf.io import guess_hemi, provenance, save_map
    from corticonf.io.atomic import atomic_group
    from corticonf.io.bids import source_uris
    from corticonf.models import cdd_on_surface
    from corticonf.models.surface import CDD_CELL_FRACTION, default_kappa_scale
    from corticonf.pipeline import sidecars
    from corticonf.pipeline.cli._masks import load_region
    from corticonf.pipeline.cli._models import build, grid_summary, load_model_inputs

    if args.cell_fraction is None:
        args.cell_fraction = CDD_CELL_FRACTION
    if args.max_num_iter < 0:
        raise InputError(f"--max-num-iter must be >= 0, got {args.max_num_iter}")
    if not args.cell_fraction > 0:
        raise InputError(f"--cell-fraction must be > 0, got {args.cell_fraction}")
    if args.kappa_scale is not None and not args.kappa_scale >= 0:
        raise InputError(f"--kappa-scale must be >= 0, got {args.kappa_scale}")
    if not (np.isfinite(args.dt) and args.dt > 0):
        raise InputError(f"--dt must be > 0, got {args.dt}")
    if not (np.isfinite(args.tol) and args.tol >= 0):
        raise InputError(f"--tol must be >= 0, got {args.tol}")
    if not (np.isfinite(args.p) and args.p >= 0):
        raise InputError(f"--p must be >= 0, got {args.p}")
    surface, vmap, param, values = load_model_inputs(args)
    logger.info(
        "read %s (%d vertices), %s, %s and %s",
        args.surface,
        surface.n_vertices,
        args.param,
        args.map,
        args.vertex_map or "no vertex map",
    )
    fingerprint = provenance.of_surface(surface)
    provenance.check_file(args.region, fingerprint, args.surface)
    region = load_region(args.region, vmap, args.region_space)
    hemi = surface.meta.get("hemi") or guess_hemi(args.output)
    metrics = {"n_region_vertices": int(region.sum()), "refilled": bool(region.any())}
    if args.region_report:
        region_sources = sidecars.read(args.region_report, "untrusted").metrics.sources
        if region_sources is not None:
            metrics["region_sources"] = dict(region_sources)
    energy: list[float] = []
    kappa_scale = args.kappa_scale
    if kappa_scale is None:
        kappa_scale = default_kappa_scale(surface.vertices, surface.faces)
    start = time.perf_counter()
    if not region.any():
        # nothing untrusted: the map passes through unchanged (a valid, common case)
        out_clean = values
        metrics.update({"iterations": 0, "converged": True})
        logger.info("the region is empty: nothing to refill, the map passes through unchanged")
    elif region.all():
        raise InputError("the region covers every vertex; nothing to inpaint from", args.region)
    else:
        # the stored grid, refined by --cell-fraction; CDD's region and start stay piecewise
        # linear on cells (the cheap transfer: the region indicator must not be smoothed)
        atlas, transfer = build(
            surface, param, args.param, cell_fraction=args.cell_fraction, transfer_mode="linear"
        )
        res = cdd_on_surface(
            surface.vertices,
            surface.faces,
            values,
            region,
            atlas=atlas,
            transfer=transfer,
            p=args.p,
            dt=args.dt,
            tol=args.tol,
            max_num_iter=args.max_num_iter,
            kappa_scale=kappa_scale,
        )
        out_clean = res.values
        energy = res.grid.energy
        logger.info(
            "CDD on %d region vertices (%d by the grid solve): %d iterations, %s",
            int(region.sum()),
            res.grid.info["n_cdd_vertices"],
            res.grid.n_iter,
            "converged" if res.grid.converged else f"not converged (tol {args.tol})",
        )
        harm = res.grid.info["harmonic_start"]
        metrics.update(
            {
                "n_cdd_vertices": res.grid.info["n_cdd_vertices"],
                "iterations": res.grid.n_iter,
                "converged": res.grid.converged,
                "max_change_outside_region": float(
                    np.abs(out_clean - values)[~region].max(initial=0.0)
                ),
                "rms_change_from_harmonic_in_region": float(
                    np.sqrt(np.mean((out_clean - harm)[region] ** 2))
                ),
                **grid_summary(atlas),
            }
        )
        # absent when the mesh fill set every region vertex (no grid solve)
        for key, value in (("kappa_reg", "kappa_reg"), ("final_residual", "residual")):
            if _last(res.grid.info.get(value)) is not None:
                metrics[key] = _last(res.grid.info[value])
    metrics["seconds"] = time.perf_counter() - start
    metrics["n_changed_vertices"] = int((out_clean != values).sum())
    logger.info(
        "inpaint took %.2f s; %d vertices changed",
        metrics["seconds"],
        metrics["n_changed_vertices"],
    )
    sources = [args.surface, args.map, args.param, args.region] + [
        p for p in (args.vertex_map, args.region_report) if p
    ]
    with atomic_group():  # the map and its report: both or neither
        save_map(
            args.output,
            vmap.to_input(out_clean),
            hemi=hemi,
            meta={provenance.GIFTI_KEY: fingerprint},
        )
        sidecars.write(
            args.report,
            "inpaint",
            Sources=source_uris(sources, args.report),
            SurfaceFingerprint=fingerprint,
            parameters={
                "model": "CDD on conformal charts (Lui, Wang & Chan 2005, eq. 25-31), "
                "linearly implicit lagged-diffusivity steps from the mesh harmonic fill, "
                "isophote curvature of the map smoothed over kappa_scale_mm",
                "p": args.p,
                "dt": args.dt,
                "tol": args.tol,
                "max_num_iter": args.max_num_iter,
                "kappa_scale_mm": kappa_scale,
                "cell_fraction": args.cell_fraction,
                "region_space": args.region_space,
            },
            metrics=metrics,
            energy=energy,
        )
