"""Generic mesh formats (PLY, OBJ, STL) through trimesh, without any processing."""

from __future__ import annotations

import os

import numpy as np

from corticonf.errors import SurfaceInputError
from corticonf.io.atomic import atomic_path

EXTENSIONS = (".ply", ".obj", ".stl", ".off")


def read_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict]:
    # imported here: trimesh costs most of a stage's start-up and GIFTI/FreeSurfer need none
    import trimesh

    try:
        # process=False keeps the file's vertex order and duplicates: cleaning is our job
        mesh = trimesh.load(path, force="mesh", process=False, maintain_order=True)
    except Exception as exc:
        raise SurfaceInputError(path, f"unreadable mesh file: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise SurfaceInputError(path, "file does not hold a triangle mesh")
    return (
        np.asarray(mesh.vertices, dtype=np.float64),
        np.asarray(mesh.faces),
        {"format": os.path.splitext(os.fspath(path))[1].lstrip(".").lower()},
    )


def write_mesh(path, V: np.ndarray, F: np.ndarray) -> None:
    import trimesh

    ext = os.path.splitext(os.fspath(path))[1].lstrip(".").lower()
    mesh = trimesh.Trimesh(V, F, process=False)
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type=ext)
