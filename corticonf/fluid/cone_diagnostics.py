"""Measuring the genus >= 2 fluid next to the zeros of the form (issue 22 point 3(c)).

Two pieces the benchmark ``benchmarks/bench_fluid_cones.py`` and ``tests/fluid/test_cones.py``
share:

:func:`zero_distance`
    The 3D distance of every cell centre of a ``"cylinders"`` atlas to the nearest zero of the
    form (a cone vertex of the developed mesh, flat angle sum ``2 pi (k + 1)``), through the
    cell's face and barycentric coordinates on the mesh: a region "within distance ``R`` of a
    zero" is then the same piece of the surface at every grid resolution.
:func:`steady_mode`
    An eigenpair ``-L x = mu lam x`` of the atlas's tied grid Laplacian (the fluid's own
    operator). As vorticity it is an exact steady state of the discrete Euler equations up to
    the transport: its stream function is ``-x / mu`` (the same operator), its velocity is
    tangent to its level sets, so ``u . grad omega = 0`` and at ``nu = 0`` nothing should move.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigs

from corticonf.grid.cone_development import cone_orders

__all__ = ["steady_mode", "zero_distance"]


def zero_distance(atlas, V: np.ndarray, F: np.ndarray) -> list[np.ndarray]:
    """3D distance of every cell centre (ghost rows included) to the nearest zero of the form.

    Parameters
    ----------
    atlas : ChartAtlas
        A ``"cylinders"`` atlas (its ``gluing`` has ``cell_face``, ``cell_bary`` and
        ``face_z``; :func:`corticonf.grid.cylinders.cylinder_atlas`), with or without cone
        charts (:func:`corticonf.grid.cone_charts.add_cone_charts`; their cells through their
        ``cell_face`` and ``cell_bary``).
    V : (n, 3) ndarray
        The mesh's vertices.
    F : (m, 3) int ndarray
        Its faces (the ones the atlas was cut from).

    Returns
    -------
    list of (ny, nx) ndarray
        Per chart, the distance of each cell's point on the mesh to the nearest zero.

    Raises
    ------
    ValueError
        When the atlas has no cylinder gluing, the mesh does not match it, or the form has no
        zero (genus 1).
    """
    g = atlas.gluing
    if g is None or not hasattr(g, "cell_face"):
        raise ValueError("zero_distance needs a 'cylinders' atlas (cylinder_atlas)")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"V must be (n, 3) and F (m, 3), got {V.shape} and {F.shape}")
    if len(F) != len(g.face_z):
        raise ValueError(f"the atlas was cut from {len(g.face_z)} faces, F has {len(F)}")
    cones, _ = cone_orders(F, np.asarray(g.face_z), len(V))
    if cones.size == 0:
        raise ValueError("the form has no zero on this mesh")
    out = []
    # the cylinders' cells, then the cone charts' (their w triangles' mesh points)
    cells = list(zip(g.cell_face, g.cell_bary, strict=True))
    cells += [(cc.cell_face, cc.cell_bary) for cc in (getattr(g, "cones", None) or [])]
    for fm, bc in cells:
        p = np.einsum("yxk,yxkd->yxd", bc, V[F[fm]])
        out.append(np.linalg.norm(p[:, :, None, :] - V[cones][None, None], axis=-1).min(-1))
    return out


def steady_mode(system, j: int = 1) -> tuple[float, np.ndarray]:
    """The ``j``-th eigenpair of ``-L x = mu lam x`` (``j = 0`` the constant), sign fixed.

    Parameters
    ----------
    system : AtlasLinearSystem
        The fluid's linear system (:attr:`corticonf.fluid.SurfaceFluid.system`).
    j : int
        Which eigenpair, counted from the smallest ``mu``; ``>= 1``.

    Returns
    -------
    mu : float
    x : (N,) ndarray
        Unknowns, scaled so that the entry of largest modulus is ``+1`` (``-x`` is the same
        flow run backwards, whose transport error differs).
    """
    if int(j) != j or j < 1:
        raise ValueError(f"j must be an integer >= 1 (0 is the constant), got {j!r}")
    j = int(j)
    M = sp.diags(system.lam).tocsc()
    mu, vec = eigs((-system.L).tocsc(), k=j + 2, M=M, sigma=-1e-3, which="LM")
    o = np.argsort(mu.real)[j]
    x = vec[:, o].real
    return float(mu.real[o]), x / x[np.argmax(np.abs(x))]
