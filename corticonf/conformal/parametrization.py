"""The result of a global conformal parametrization, and its ``.npz`` file.

Kept apart from the maps so that reading a parametrization (every model stage, QC) imports
numpy only, not the sparse solvers the maps need.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from corticonf.errors import SurfaceInputError


@dataclass
class Parametrization:
    """A global conformal parametrization of a mesh (Lui, Wang & Chan 2005, section 3.1).

    Per-vertex arrays have one row per vertex of the parametrized mesh; vertices outside the
    mask hold ``chart == -1`` and NaN coordinates.

    Attributes
    ----------
    method : str
        ``"sphere"`` (two stereographic charts), ``"disk"`` (one chart, the unit disk),
        ``"rectangle"`` (one chart ``[0, 1] x [0, M]``, the surface's conformal modulus ``M``) or
        ``"torus"`` (one periodic chart).
    F : (m, 3) int ndarray
        The faces that were parametrized (the masked, cleaned surface).
    uv : (n, 2) ndarray
        Each vertex's coordinates in its own chart. Sphere: chart 0 (``north``, ``Z >= 0``)
        ``z = (X + iY) / (1 + Z)``, chart 1 (``south``) ``w = (X - iY) / (1 - Z) = 1 / z``,
        exactly as :mod:`corticonf.grid`. Torus: reduced into the fundamental cell.
    chart : (n,) int8 ndarray
    face_lambda : (m,) ndarray
        Conformal factor ``lam = mesh area / parameter area`` per face (``ds^2 = lam |du|^2``);
        sphere: in the chart of the face (north when its mean ``Z >= 0``).
    vertex_lambda : (n,) ndarray
        Per-vertex factor: one-ring mesh area / one-ring parameter area; sphere: mesh area over
        unit-sphere (chord) area around the vertex, over the faces within two rings (the second
        ring weighted 1/2), times the exact ``4 / (1 + |z|^2)^2`` at the vertex's chart point.
    sphere : (n, 3) ndarray or None
        Points on the unit sphere (sphere method).
    sphere_lambda : (m,) ndarray or None
        Mesh area / unit-sphere (chord) area per face, the chart-free part of the factor.
    face_uv : (m, 3, 2) ndarray or None
        Per-corner coordinates (torus: continuous across the seam).
    face_chart : (m,) int ndarray or None
        Genus >= 2 (``method="cylinders"``): the cylinder (chart) of every face; then
        ``face_uv`` holds each face's corners in its cylinder's flat frame and ``periods`` is
        (k, 3), ``[circumference, v_lo, height]`` per cylinder
        (:mod:`corticonf.conformal.genus_atlas`).
    periods : (2, 2) ndarray or None
        Torus lattice vectors (rows).
    metrics : dict
        :func:`corticonf.conformal.metrics.distortion` plus topology and timings.
    """

    method: str
    F: np.ndarray
    uv: np.ndarray
    chart: np.ndarray
    face_lambda: np.ndarray
    vertex_lambda: np.ndarray
    sphere: np.ndarray | None = None
    sphere_lambda: np.ndarray | None = None
    face_uv: np.ndarray | None = None
    periods: np.ndarray | None = None
    metrics: dict = field(default_factory=dict)
    face_chart: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.uv.shape[0])

    @property
    def vertex_mask(self) -> np.ndarray:
        """Vertices that carry coordinates (inside the mask)."""
        return self.chart >= 0

    _ARRAYS = (
        "F",
        "uv",
        "chart",
        "face_lambda",
        "vertex_lambda",
        "sphere",
        "sphere_lambda",
        "face_uv",
        "periods",
        "face_chart",
    )

    def save(self, path: str | os.PathLike) -> None:
        """Write an ``.npz`` atomically (metrics as a JSON string).

        Uncompressed: zlib made the file a third smaller (11 against 17 MB at 131k vertices)
        but took 1.2 s, a tenth of the parametrize stage; reading is as fast either way.
        """
        from corticonf.io.atomic import _jsonable, atomic_path

        arrays = {k: getattr(self, k) for k in self._ARRAYS if getattr(self, k) is not None}
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(
                fh,
                method=np.array(self.method),
                metrics=np.array(json.dumps(self.metrics, default=_jsonable)),
                **arrays,
            )

    @classmethod
    def load(cls, path: str | os.PathLike) -> Parametrization:
        """Read a file written by :meth:`save`; raises :class:`SurfaceInputError` if invalid."""
        try:
            with np.load(path, allow_pickle=False) as z:
                kw = {k: z[k] for k in cls._ARRAYS if k in z.files}
                method = str(z["method"])
                metrics = json.loads(str(z["metrics"]))
        except (OSError, KeyError, ValueError) as exc:
            raise SurfaceInputError(path, f"not a corticonf parametrization: {exc}") from exc
        return cls(method=method, metrics=metrics, **kw)
