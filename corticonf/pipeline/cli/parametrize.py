"""``corticonf parametrize``: global conformal parametrization of a cleaned surface."""

from __future__ import annotations

from corticonf.pipeline.parameters import add_option


def add_parser(sub):
    p = sub.add_parser(
        "parametrize",
        help="conformal parametrization (sphere / disk / torus / cylinder charts) with "
        "distortion metrics",
        description="Choose the conformal map from the topology of the (masked) cleaned surface: "
        "closed genus 0 (a whole hemisphere, the default for cortex) -> spherical conformal map "
        "and two stereographic charts; open with one boundary loop (e.g. --mask "
        "?h.cortex.label, medial wall removed) -> one conformal chart on the unit disk; genus 1 -> "
        "one periodic chart; closed genus >= 2 -> one periodic chart per cylinder of a "
        "holomorphic 1-form, glued across the cuts. Writes per-vertex chart, u, v and "
        "conformal factor lambda (.npz) and a JSON report with the distortion metrics and the "
        "chart-grid resolution.",
    )
    p.add_argument("surface", help="cleaned surface (e.g. *_desc-clean_white.surf.gii)")
    p.add_argument("-o", "--output", required=True, help="parametrization (.npz)")
    p.add_argument("--report", help="JSON report (default: beside the output, extension .json)")
    p.add_argument("--mask", help="vertex mask (.label / .label.gii) of the part to parametrize")
    p.add_argument(
        "--vertex-map",
        help="vertex map .npz from `corticonf clean`, when --mask is in the input vertex order",
    )
    add_option(p, "parametrize", "--method")
    add_option(p, "parametrize", "--resolution")
    add_option(p, "parametrize", "--max-cells")
    add_option(p, "parametrize", "--transfer")
    p.set_defaults(func=run)
    return p


def run(args) -> None:

    from corticonf.conformal import parametrize
    from corticonf.errors import InputError
    from corticonf.io import load_surface, provenance
    from corticonf.io.atomic import atomic_group, atomic_path
    from corticonf.io.bids import source_uris
    from corticonf.io.vertexmap import VertexMap
    from corticonf.pipeline import sidecars
    from corticonf.transfer import build_atlas

    if args.resolution is not None and args.resolution < 4:
        raise InputError(f"--resolution must be >= 4, got {args.resolution}")
    if args.max_cells is not None and args.max_cells < 1024:
        raise InputError(f"--max-cells must be >= 1024, got {args.max_cells}")
    surface = load_surface(args.surface)
    fingerprint = provenance.of_surface(surface)
    mask = None
    if args.mask:
        provenance.check_file(args.mask, fingerprint, args.surface)
        vmap = VertexMap.for_surface(args.vertex_map, surface)
        from corticonf.pipeline.cli._masks import load_binary_mask

        mask = vmap.to_clean(load_binary_mask(args.mask, vmap.n_input, "mask"))
    try:
        param = parametrize(surface, mask=mask, method=args.method)
    except InputError as exc:  # the surface's topology; any other error is a bug
        raise exc.about(args.surface) from None
    import time

    t0 = time.perf_counter()
    try:
        atlas, transfer = build_atlas(
            surface.vertices,
            surface.faces,
            param,
            args.resolution,
            transfer_mode=getattr(args, "transfer", "average"),
            max_cells=args.max_cells,
        )
    except InputError as exc:  # e.g. a thin cylinder the memory budget cannot resolve
        raise exc.about(args.surface) from None
    build_seconds = time.perf_counter() - t0
    param.metrics["grid"] = {
        "kind": atlas.kind,
        # the grid specification every later stage (sulci, denoise, inpaint) rebuilds its atlas
        # from (corticonf.pipeline.cli._models.build): the resolution is stored resolved, not None
        "spec": transfer.spec,
        "resolution": transfer.spec["resolution"],
        "requested_resolution": args.resolution,
        "build_seconds": build_seconds,
        "charts": [
            {
                "name": c.name,
                "shape": list(c.shape),
                "h": [c.hx, c.hy],
                "n_inside": int(c.inside.sum()),
            }
            for c in atlas.charts
        ],
    }
    sources = [args.surface] + [x for x in (args.mask, args.vertex_map) if x]
    # the .npz records the surface it belongs to; the sidecar says it at its top level
    metrics = dict(param.metrics)
    param.metrics[provenance.NPZ_KEY] = fingerprint
    with atomic_group():  # the map and its report: both or neither
        with atomic_path(args.output) as tmp, open(tmp, "wb") as fh:
            param.save(fh)
        _report(args, sidecars, param, transfer, source_uris(sources, args.report), metrics)


def _report(args, sidecars, param, transfer, sources, metrics) -> None:
    sidecars.write(
        args.report,
        "parametrize",
        SurfaceFingerprint=param.metrics["surface_fingerprint"],
        Sources=sources,
        parameters={
            "method": param.method,
            "requested_method": args.method,
            "resolution": args.resolution,
            "transfer": transfer.spec["transfer_mode"],
            "max_cells": transfer.spec.get("max_cells", args.max_cells),
            "maps": {
                "sphere": "spherical conformal map on the intrinsic Delaunay cotangent "
                "Laplacian: smooth-dipole Poisson solve and pole-cap re-solve (after "
                "Angenent et al. 1999 and Choi, Lam & Lui 2015), Moebius area balancing, "
                "local re-solve of any flipped or collapsed face in a patch of at most 16 "
                "rings (cotangent weights where all positive, mean value weights elsewhere; "
                "metrics.sphere_repair says what moved); charts z=(X+iY)/(1+Z) "
                "(north), w=(X-iY)/(1-Z) (south)",
                "disk": "LSCM, then the Riemann map to the unit disk through the Green's "
                "function (Dirichlet + Neumann cotangent solves), Moebius area balancing",
                "rectangle": "two mixed Dirichlet-Neumann harmonic solves onto [0, 1] x "
                "[0, M] between four boundary corners (extremal length; M the conformal "
                "modulus)",
                "torus": "holomorphic 1-form (Gu & Yau 2003)",
                "cylinders": "genus >= 2: tree-cotree homology, harmonic 1-forms and their "
                "Hodge star, the holomorphic form with integer imaginary periods of best "
                "balance, cut along the critical horizontal leaves into cylinders (one "
                "periodic chart each, ghost rows tied across the cuts)",
            }[param.method],
        },
        metrics=metrics,
    )
