"""Distortion of a parametrization: how far a map is from conformal, and how much it squeezes.

These are the measures used in the conformal-parametrization literature (Choi, Lam & Lui 2015;
Lui, Wang & Chan 2005 section 3.1): corner-angle differences, the Beltrami coefficient, the log
area ratio and the conformal factor ``lam`` of ``ds^2 = lam |du|^2``.
"""

from __future__ import annotations

import numpy as np

from corticonf.conformal.sphere import SphereMap


def _complex_corner_angles(Z: np.ndarray) -> np.ndarray:
    """Unsigned interior angles (m, 3) of plane triangles with complex corners ``Z`` (m, 3)."""
    out = np.empty(Z.shape)
    for k in range(3):
        with np.errstate(invalid="ignore", divide="ignore"):
            r = (Z[:, (k + 2) % 3] - Z[:, k]) * np.conj(Z[:, (k + 1) % 3] - Z[:, k])
        out[:, k] = np.abs(np.angle(r))
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (twice as fast as ``np.cross`` here)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def flatten_triangles(P: np.ndarray, sign: np.ndarray | None = None) -> np.ndarray:
    """Isometric complex coordinates of 3D triangles in the plane.

    Parameters
    ----------
    P : (m, 3, 3) ndarray
        Corner positions.
    sign : (m,) ndarray, optional
        Where negative, the triangle is mirrored (a flipped face keeps its negative
        orientation).

    Returns
    -------
    (m, 3) complex ndarray
        Corner 0 at 0, corner 1 on the positive real axis, corner 2 above it (below where
        mirrored).
    """
    e1 = P[:, 1] - P[:, 0]
    e2 = P[:, 2] - P[:, 0]
    l1 = np.maximum(np.sqrt(np.einsum("ij,ij->i", e1, e1)), 1e-300)
    x2 = np.einsum("ij,ij->i", e1, e2) / l1
    cr = _cross(e1, e2)
    y2 = np.sqrt(np.einsum("ij,ij->i", cr, cr)) / l1
    if sign is not None:
        y2 = np.where(sign < 0, -y2, y2)
    return np.column_stack([np.zeros(len(P)), l1, x2 + 1j * y2])


def beltrami_coefficient(Q: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Beltrami coefficient ``mu = f_zbar / f_z`` (m,) of the affine maps ``Q -> W``.

    ``Q`` and ``W`` are (m, 3) complex corner coordinates of source and image triangles. With
    the hat-function gradients ``g_k = i (q_{k+2} - q_{k+1}) / (2A)`` (as ``d_x + i d_y``),
    ``f_zbar = 1/2 sum w_k g_k`` and ``f_z = 1/2 sum w_k conj(g_k)``. ``|mu| = 0`` exactly
    when the map is a similarity (conformal); ``|mu| < 1`` when it keeps orientation.
    """
    g = np.empty_like(Q)
    for k in range(3):
        g[:, k] = 1j * (Q[:, (k + 2) % 3] - Q[:, (k + 1) % 3])
    fzb = np.sum(W * g, axis=1)
    fz = np.sum(W * np.conj(g), axis=1)
    return fzb / np.where(np.abs(fz) > 0, fz, 1e-300)


def _corners(mapped: np.ndarray, F: np.ndarray, face_uv: np.ndarray | None) -> np.ndarray:
    if face_uv is not None:
        return np.asarray(face_uv, dtype=np.float64)
    return np.asarray(mapped, dtype=np.float64)[F]


def _layouts(V, F, mapped, face_uv):
    """Complex corner layouts ``Q`` of the mesh triangles and ``W`` of their images (m, 3), and
    the signed image areas (m,) (a chord triangle's sign: outward normal > 0)."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise ValueError(f"V must be (n, 3) and F (m, 3); got {V.shape} and {F.shape}")
    if face_uv is None:
        if mapped is None:
            raise ValueError("give either mapped (per-vertex) or face_uv (per-corner)")
        mapped = np.asarray(mapped)
        if mapped.ndim != 2 or mapped.shape[0] != V.shape[0] or mapped.shape[1] not in (2, 3):
            raise ValueError(f"mapped must be (n, 2) or (n, 3) with n={len(V)}; got {mapped.shape}")
    elif np.shape(face_uv) != (len(F), 3, 2):
        raise ValueError(f"face_uv must be (m, 3, 2) with m={len(F)}; got {np.shape(face_uv)}")
    P = V[F]
    T = _corners(mapped, F, face_uv)
    # isometric complex layouts of the mesh triangles and of the image triangles
    Q = flatten_triangles(P)
    if T.shape[2] == 2:
        W = T[..., 0] + 1j * T[..., 1]
        d1, d2 = W[:, 1] - W[:, 0], W[:, 2] - W[:, 0]
        signed = 0.5 * (np.conj(d1) * d2).imag
    else:
        a = T[:, 1] - T[:, 0]
        b = T[:, 2] - T[:, 0]
        cr = _cross(a, b)
        # a chord triangle is flipped when its normal points into the sphere
        signed = (
            0.5
            * np.sqrt(np.einsum("ij,ij->i", cr, cr))
            * np.sign(np.einsum("ij,ij->i", cr, T.sum(1)))
        )
        W = flatten_triangles(T, signed)
    return Q, W, signed


def _angle_errors(Q: np.ndarray, W: np.ndarray) -> np.ndarray:
    """|image corner angle - mesh corner angle| (m, 3) in degrees."""
    return np.degrees(np.abs(_complex_corner_angles(W) - _complex_corner_angles(Q)))


def corner_angle_distortion(
    V: np.ndarray,
    F: np.ndarray,
    mapped: np.ndarray | None,
    *,
    face_uv: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-corner angle distortion of a parametrization, the numbers :func:`distortion` sums up.

    Parameters are those of :func:`distortion`. Returns ``|map corner angle - mesh corner
    angle|`` in degrees (m, 3) and the flipped faces (m,) bool (image area <= 0; on the
    sphere: a chord triangle whose normal points inwards).
    """
    Q, W, signed = _layouts(V, F, mapped, face_uv)
    ang = _angle_errors(Q, W)
    return ang, signed <= 0


def distortion(
    V: np.ndarray,
    F: np.ndarray,
    mapped: np.ndarray | None,
    *,
    face_uv: np.ndarray | None = None,
    face_lambda: np.ndarray | None = None,
    vertex_lambda: np.ndarray | None = None,
) -> dict:
    """Distortion metrics of a parametrization of the mesh ``(V, F)``.

    Parameters
    ----------
    V : (n, 3) ndarray
        Mesh vertices.
    F : (m, 3) ndarray of int
        Faces (counter-clockwise seen from outside).
    mapped : (n, 2) or (n, 3) ndarray or None
        Per-vertex image: plane coordinates ``(u, v)`` or points on the unit sphere (then
        triangles are the chords, as in Choi, Lam & Lui 2015). ``None`` when ``face_uv`` is given.
    face_uv : (m, 3, 2) ndarray, optional
        Per-corner plane coordinates (a torus chart, continuous across its seam).
    face_lambda, vertex_lambda : ndarray, optional
        Conformal factors ``lam = mesh area / parameter area`` (``ds^2 = lam |du|^2``, paper
        section 3) whose range is reported; by default the per-face ratio is used.

    Returns
    -------
    dict
        ``angle_distortion_deg_mean`` / ``_sd`` / ``_p99`` / ``_max`` (``|map corner angle -
        mesh corner angle|`` over all ``3 m`` corners), ``angle_distortion_face_deg_max`` (the worst
        face's mean over its corners), ``beltrami_abs_mean`` / ``_max``,
        ``log_area_ratio_abs_mean`` / ``_sd`` (``log(map area / mesh area)`` after scaling both
        to unit total),
        ``n_flipped_faces``, ``lambda_min`` / ``_p01`` / ``_p99`` / ``_max``; for a
        :class:`~corticonf.conformal.sphere.SphereMap` with a repair record also
        ``sphere_repair`` (:meth:`~corticonf.conformal.sphere_repair.FlipRepair.to_dict`:
        vertices the flip repair moved, how conformal it left the faces it touched, what it
        left); any other array, even one with a ``repair`` attribute, gives no record.

    Raises
    ------
    ValueError
        On inconsistent shapes.
    """
    Q, W, signed = _layouts(V, F, mapped, face_uv)
    ang = _angle_errors(Q, W)
    area_mesh = 0.5 * Q[:, 1].real * Q[:, 2].imag
    mu = np.abs(beltrami_coefficient(Q, W))
    area_map = np.abs(signed)
    ok = (area_map > 0) & (area_mesh > 0)
    lar = np.log((area_map[ok] / area_map[ok].sum()) / (area_mesh[ok] / area_mesh[ok].sum()))
    lam = face_lambda if face_lambda is not None else area_mesh[ok] / area_map[ok]
    lam = np.asarray(lam, dtype=np.float64)
    lam = lam[np.isfinite(lam)]
    out = {
        "n_vertices": int(V.shape[0]),
        "n_faces": int(F.shape[0]),
        "angle_distortion_deg_mean": float(ang.mean()),
        "angle_distortion_deg_sd": float(ang.std()),
        "angle_distortion_deg_p99": float(np.percentile(ang, 99)),
        "angle_distortion_deg_max": float(ang.max()),
        "angle_distortion_face_deg_max": float(ang.mean(axis=1).max()),
        "beltrami_abs_mean": float(mu.mean()),
        "beltrami_abs_max": float(mu.max()),
        "log_area_ratio_abs_mean": float(np.abs(lar).mean()),
        "log_area_ratio_sd": float(lar.std()),
        "n_flipped_faces": int((signed <= 0).sum()),
        "lambda_min": float(lam.min()),
        "lambda_p01": float(np.percentile(lam, 1)),
        "lambda_p99": float(np.percentile(lam, 99)),
        "lambda_max": float(lam.max()),
    }
    if vertex_lambda is not None:
        vl = np.asarray(vertex_lambda, dtype=np.float64)
        vl = vl[np.isfinite(vl)]
        out["vertex_lambda_min"] = float(vl.min())
        out["vertex_lambda_max"] = float(vl.max())
    if isinstance(mapped, SphereMap) and mapped.repair is not None:
        out["sphere_repair"] = mapped.repair.to_dict()
    return out


def round_sphere_errors(V: np.ndarray, param) -> tuple[float, float]:
    """Errors of a sphere parametrization of a mesh whose vertices lie on the unit sphere.

    There the exact conformal map is a rotation and the chart factor the stereographic
    ``4 / (1 + |z|^2)^2``. Returns the largest relative vertex-lambda error against that factor
    (percent) and the largest angle (degrees) between a mapped vertex and the mesh vertex under
    the best rotation (Procrustes fit).
    """
    S = param.sphere
    U, _, Wt = np.linalg.svd(S.T @ V)
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Wt))]) @ Wt
    cos = np.clip(np.einsum("ij,ij->i", V @ R.T, S), -1.0, 1.0)
    r2 = np.sum(param.uv**2, axis=1)
    ratio = param.vertex_lambda / (4.0 / (1.0 + r2) ** 2)
    return 100.0 * float(np.abs(ratio - 1.0).max()), float(np.degrees(np.arccos(cos)).max())
