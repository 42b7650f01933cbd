"""The house drawn from the imports: no module imports from a layer above its own.

Layers as in docs/ARCHITECTURE.md (0 = imported by everything). A new top-level module must be
placed in LAYERS, so that its position in the house is a decision, not an accident.
"""

import ast
from collections import defaultdict
from pathlib import Path

import corticonf

PACKAGE = Path(corticonf.__file__).parent

LAYERS = {
    "errors": 0,
    # 1 meshes: the triangle mesh, files, mesh-level geometry, sparse solves, test meshes
    "surface": 1,
    "io": 1,
    "vertexmap": 1,
    "provenance": 1,
    "lattice": 1,
    "meshops": 1,
    "linalg": 1,
    "stats": 1,
    "clean": 1,
    "curvature": 1,
    "sample": 1,
    "meshgen": 1,
    # 2 maps, 3 atlas, 4 mesh <-> atlas, 5 operators, 6 models and solvers
    "conformal": 2,
    "grid": 3,
    "transfer": 4,
    "operators": 5,
    "models": 6,
    "trust": 6,
    "fluid": 6,
    # 7 stages: commands, sidecars, discovery, QC
    "cli": 7,
    "__main__": 7,
    "sidecars": 7,
    "dataset": 7,
    "qc": 7,
    # the package facade re-exports (lazily) from any layer
    "__init__": 8,
}
NUMERICS = {name for name, layer in LAYERS.items() if 1 <= layer <= 6}


def _top(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "corticonf" else None


def _imports() -> dict[str, set[tuple[str, str]]]:
    """top-level module -> {(imported top-level module, importing file)}."""
    out: dict[str, set[tuple[str, str]]] = defaultdict(set)
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        me = rel.parts[0].removesuffix(".py")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                other = _top(name)
                if other and other != me and other != "__version__":
                    out[me].add((other, str(rel)))
    return out


def test_every_module_has_a_layer():
    found = {p.name.removesuffix(".py") for p in PACKAGE.iterdir() if not p.name.startswith(".")}
    found = {f for f in found if f != "__pycache__" and f != "py.typed"}
    assert found <= set(LAYERS), f"place these in LAYERS: {sorted(found - set(LAYERS))}"


def test_no_import_points_upwards():
    upward = [
        f"{where}: {me} (layer {LAYERS[me]}) imports {other} (layer {LAYERS[other]})"
        for me, deps in _imports().items()
        for other, where in deps
        if other in LAYERS and LAYERS[other] > LAYERS[me]
    ]
    assert not upward, "\n".join(sorted(upward))


def test_numerics_import_nothing_from_stages():
    stages = {"cli", "qc", "sidecars", "dataset", "__main__"}
    bad = [
        f"{where}: {me} imports {other}"
        for me, deps in _imports().items()
        if me in NUMERICS
        for other, where in deps
        if other in stages
    ]
    assert not bad, "\n".join(sorted(bad))
