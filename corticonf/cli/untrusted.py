"""``corticonf untrusted``: mark the vertices of a map that inpainting should refill."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser(
        "untrusted",
        help="mask of vertices whose map value is a spike or was not measured (for inpaint)",
        description="Writes a .label.gii (1 = untrusted) marking vertices whose value has a "
        "robust z-score above --z-threshold, and input vertices that cleaning merged or "
        "removed (from --vertex-map).",
    )
    p.add_argument("map", help="per-vertex map in the input vertex order")
    p.add_argument("-o", "--output", required=True, help="output mask (.label.gii)")
    p.add_argument("--report", help="JSON report")
    p.add_argument("--vertex-map", help="vertex map (.npz) from corticonf clean")
    p.add_argument("--z-threshold", type=float, default=6.0)
    p.set_defaults(func=run)
    return p


def run(args) -> None:
    from corticonf import sidecars
    from corticonf.errors import InputError
    from corticonf.io import guess_hemi, load_map, save_mask
    from corticonf.trust import untrusted_vertices
    from corticonf.vertexmap import VertexMap

    if not args.z_threshold > 0:
        raise InputError(f"--z-threshold must be > 0, got {args.z_threshold}")
    values = load_map(args.map)
    dropped = None
    if args.vertex_map:
        vmap = VertexMap.load(args.vertex_map)
        if vmap.n_input != values.shape[0]:
            from corticonf.errors import SurfaceInputError

            raise SurfaceInputError(
                args.map,
                f"map has {values.shape[0]} values but the vertex map expects "
                f"{vmap.n_input} input vertices",
            )
        dropped = vmap.dropped
    mask = untrusted_vertices(values, dropped, args.z_threshold)
    save_mask(args.output, mask, name="untrusted", hemi=guess_hemi(args.map))
    if args.report:
        sidecars.write(
            args.report,
            "untrusted",
            Sources=[args.map] + ([args.vertex_map] if args.vertex_map else []),
            parameters={"z_threshold": args.z_threshold},
            metrics={
                "n_untrusted": int(mask.sum()),
                "n_dropped": int(dropped.sum()) if dropped is not None else 0,
                "fraction": float(mask.mean()),
            },
        )
