"""Input loading shared by the model stages (``sulci``, ``denoise``, ``inpaint``)."""

from __future__ import annotations


def load_model_inputs(args, need_map: bool = True):
    """Surface, vertex map, parametrization and (clean-order) map of a model stage."""
    from corticonf.conformal import Parametrization
    from corticonf.errors import SurfaceInputError
    from corticonf.io import load_map, load_surface
    from corticonf.vertexmap import VertexMap

    surface = load_surface(args.surface)
    vmap = VertexMap.for_surface(args.vertex_map, surface)
    param = Parametrization.load(args.param)
    if param.n_vertices != surface.n_vertices:
        raise SurfaceInputError(
            args.param,
            f"parametrization is for {param.n_vertices} vertices but {args.surface} has "
            f"{surface.n_vertices}",
        )
    values = None
    if need_map:
        values = vmap.to_clean(load_map(args.map, n_vertices=vmap.n_input))
    return surface, vmap, param, values


def build(surface, param, path, **atlas_options):
    """Atlas and transfer of a stage's parametrization (bad files become SurfaceInputError);
    ``atlas_options`` go to :func:`corticonf.transfer.build_atlas`."""
    from corticonf.errors import SurfaceInputError
    from corticonf.transfer import build_atlas

    try:
        return build_atlas(surface.vertices, surface.faces, param, **atlas_options)
    except ValueError as exc:
        raise SurfaceInputError(path, str(exc)) from exc


def grid_summary(atlas) -> dict:
    return {
        "atlas_kind": atlas.kind,
        "grid_shapes": [list(c.shape) for c in atlas.charts],
        "grid_cells_inside": int(sum(int(c.inside.sum()) for c in atlas.charts)),
    }
