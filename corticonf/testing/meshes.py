"""Meshes for validation at native resolution: irregular spheres and native-like cortex.

Everything here is built in code or read from an installed package (no download), so tests and
benchmarks can use it on a machine without network:

- :func:`jittered_icosphere`, :func:`uv_sphere`, :func:`marching_cubes_sphere`: a *round* unit
  sphere meshed irregularly (moved vertices, thin pole triangles, marching-cubes slivers). Every
  vertex lies exactly on the unit sphere, so a conformal map onto the sphere must be a rotation
  (up to a Moebius map, which area balancing removes) and the chart factor is the stereographic
  ``4 / (1 + |z|^2)^2``: an exact answer on irregular triangles.
- :func:`loop_fsaverage5`: the bundled fsaverage5 white surface refined by Loop subdivision (a
  smooth surface at the vertex count of a native subject, 163,842 after two levels), with its
  FreeSurfer maps carried along by the same (linear) subdivision.
- :func:`tvb_cortex`: the native-resolution cortical hemisphere that the PyPI package
  ``tvb-data`` ships (131,342 vertices, a third of the faces obtuse; anisotropically scaled
  coordinates, so use it for mesh quality and speed, not for curvature in mm).
- :func:`voxelised_cortex`: fsaverage5 white voxelised at ``pitch`` mm, re-meshed by marching
  cubes and lightly smoothed: the staircase-and-sliver triangles of volume-based pipelines.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = [
    "hopf_torus",
    "jittered_icosphere",
    "loop_fsaverage5",
    "marching_cubes_sphere",
    "median_edge",
    "pushed_vertex_icosphere",
    "ring_torus_test_field",
    "tangent_jitter",
    "tvb_cortex",
    "uv_sphere",
    "voxelised_cortex",
]


def _largest_component(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.Trimesh(V, F, process=True)
    parts = mesh.split(only_watertight=False)
    if len(parts) > 1:
        mesh = max(parts, key=lambda m: len(m.faces))
    mesh.fix_normals()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def jittered_icosphere(
    subdivisions: int = 4, jitter: float = 0.1, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere whose vertices moved tangentially by up to ``jitter`` times the mean edge
    length (uniformly random direction and size), then projected back onto the sphere."""
    import trimesh

    if not 0 <= jitter < 0.5:
        raise ValueError(f"jitter must be in [0, 0.5) (a fraction of an edge), got {jitter}")
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    V = np.asarray(s.vertices, dtype=np.float64)
    F = np.asarray(s.faces, dtype=np.int64)
    edge = float(np.mean(s.edges_unique_length))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=V.shape)
    d -= np.einsum("ij,ij->i", d, V)[:, None] * V
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    V = V + d * (jitter * edge * rng.uniform(size=(len(V), 1)))
    return V / np.linalg.norm(V, axis=1, keepdims=True), F


def uv_sphere(n_lat: int = 48, n_lon: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere as latitude rings (``n_lat - 1`` rings of ``n_lon`` vertices) and two poles:
    long thin triangles near the poles, near-right ones at the equator (a "UV sphere")."""
    if n_lat < 3 or n_lon < 3:
        raise ValueError(f"need n_lat >= 3 and n_lon >= 3, got {n_lat}, {n_lon}")
    theta = np.pi * np.arange(1, n_lat) / n_lat
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    T, P = np.meshgrid(theta, phi, indexing="ij")
    ring = np.column_stack(
        [(np.sin(T) * np.cos(P)).ravel(), (np.sin(T) * np.sin(P)).ravel(), np.cos(T).ravel()]
    )
    V = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    south = len(V) - 1

    def idx(i, j):
        return 1 + i * n_lon + (j % n_lon)

    faces = []
    j = np.arange(n_lon)
    faces.append(np.column_stack([np.zeros(n_lon, int), idx(0, j), idx(0, j + 1)]))
    for i in range(n_lat - 2):
        a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
        faces.append(np.column_stack([a, b, c]))
        faces.append(np.column_stack([a, c, d]))
    last = n_lat - 2
    faces.append(np.column_stack([np.full(n_lon, south), idx(last, j + 1), idx(last, j)]))
    F = np.vstack(faces).astype(np.int64)
    return V, F


def marching_cubes_sphere(cells_per_radius: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere from marching cubes of its distance field on a grid with
    ``cells_per_radius`` voxels per radius (slivers and valence-3..9 vertices), vertices
    projected onto the sphere."""
    from skimage.measure import marching_cubes

    if cells_per_radius < 4:
        raise ValueError(f"cells_per_radius must be >= 4, got {cells_per_radius}")
    h = 1.0 / cells_per_radius
    # an offset grid, so no vertex falls exactly on a grid point of symmetry
    x = np.arange(-1.3, 1.3 + h, h) + 0.37 * h
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    verts, faces, _, _ = marching_cubes(np.sqrt(X**2 + Y**2 + Z**2) - 1.0, 0.0, spacing=(h, h, h))
    V = verts + x[0]
    V, F = _largest_component(V, faces)
    return V / np.linalg.norm(V, axis=1, keepdims=True), F


def loop_fsaverage5(hemi: str = "lh", levels: int = 2) -> dict:
    """fsaverage5 white refined by ``levels`` Loop subdivisions (10,242 -> 40,962 -> 163,842
    vertices), with ``curv``, ``sulc`` and ``thickness`` subdivided by the same linear rule.

    Returns ``{"white": (V, F), "curv": ..., "sulc": ..., "thickness": ...}``.
    """
    import trimesh

    from corticonf.io.sample import fsaverage5

    if hemi not in ("lh", "rh"):
        raise ValueError(f"hemi must be 'lh' or 'rh', got {hemi!r}")
    data = fsaverage5()[hemi]
    V, F = data["white"]
    out = {}
    if levels == 0:
        out["white"] = (V, F)
        out.update({k: data[k] for k in ("curv", "sulc", "thickness")})
        return out
    V2, F2 = trimesh.remesh.subdivide_loop(V, F, iterations=levels)
    # Loop weights depend only on connectivity: subdividing the maps as if they were
    # coordinates gives the values of the same limit-surface rule, in the same vertex order
    maps = np.column_stack([data["curv"], data["sulc"], data["thickness"]])
    M2, F3 = trimesh.remesh.subdivide_loop(maps, F, iterations=levels)
    if not np.array_equal(F2, F3):  # pragma: no cover - guards a change in trimesh
        raise RuntimeError("trimesh's Loop subdivision gave different faces for the maps")
    out["white"] = (np.asarray(V2, dtype=np.float64), np.asarray(F2, dtype=np.int64))
    out["curv"], out["sulc"], out["thickness"] = (np.asarray(M2[:, k]) for k in range(3))
    return out


def tvb_cortex() -> tuple[np.ndarray, np.ndarray]:
    """The native cortical mesh of ``tvb-data`` (``tvb_data/gifti/sample.cortex.gii``)."""
    try:
        import tvb_data
    except ImportError as exc:
        raise ImportError(
            "tvb_cortex needs the PyPI package tvb-data (pip install 'corticonf[test]')"
        ) from exc
    import nibabel as nib

    path = os.path.join(os.path.dirname(tvb_data.__file__), "gifti", "sample.cortex.gii")
    img = nib.load(path)
    V = np.asarray(img.darrays[0].data, dtype=np.float64)
    F = np.asarray(img.darrays[1].data, dtype=np.int64)
    return V, F


def voxelised_cortex(
    hemi: str = "lh", pitch: float = 1.0, smoothing_iterations: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """fsaverage5 white filled on a ``pitch``-mm voxel grid, marching cubes, Taubin smoothing;
    the largest component, outward oriented. May have handles where folds touch: check the
    genus before using it as a sphere-type surface."""
    import trimesh
    from skimage.measure import marching_cubes

    from corticonf.io.sample import fsaverage5

    V, F = fsaverage5()[hemi]["white"]
    vox = trimesh.Trimesh(V, F, process=False).voxelized(pitch).fill()
    grid = np.pad(vox.matrix.astype(np.float32), 2)
    verts, faces, _, _ = marching_cubes(grid, 0.5)
    verts = (verts - 2) * pitch + vox.translation
    mesh = trimesh.Trimesh(verts, faces, process=True)
    trimesh.smoothing.filter_taubin(mesh, iterations=smoothing_iterations)
    return _largest_component(np.asarray(mesh.vertices), np.asarray(mesh.faces))


def ring_torus_test_field(
    R: float = 3.0, r: float = 1.0, major_sections: int = 192, minor_sections: int = 64
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A ring torus mesh with a smooth field and its exact Laplace-Beltrami.

    ``f = cos(theta) + cos(2 phi) / 2`` (``phi`` around the axis, ``theta`` around the tube),
    ``Delta f = (-cos(theta) + r sin(theta)^2 / rho) / r^2 - 2 cos(2 phi) / rho^2`` with
    ``rho = R + r cos(theta)``. Returns ``(V, F, f, exact)``.
    """
    import trimesh

    if not R > r > 0:
        raise ValueError(f"a ring torus needs R > r > 0, got R={R}, r={r}")
    t = trimesh.creation.torus(
        major_radius=R, minor_radius=r, major_sections=major_sections, minor_sections=minor_sections
    )
    V, F = np.asarray(t.vertices, dtype=np.float64), np.asarray(t.faces, dtype=np.int64)
    phi = np.arctan2(V[:, 1], V[:, 0])
    th = np.arctan2(V[:, 2], np.hypot(V[:, 0], V[:, 1]) - R)
    f = np.cos(th) + 0.5 * np.cos(2 * phi)
    rho = R + r * np.cos(th)
    exact = (-np.cos(th) + r * np.sin(th) ** 2 / rho) / r**2 - 2.0 * np.cos(2 * phi) / rho**2
    return V, F, f, exact


def octagon_translation_surface(
    n: int = 6, jitter: float = 0.0, seed: int = 0, grading: float = 1.0
) -> dict:
    """The regular octagon with opposite sides glued: a genus-2 translation surface.

    The octagon has corners ``zeta^k`` (``zeta = exp(i pi / 4)``), side ``k`` from ``zeta^k`` to
    ``zeta^(k+1)`` is glued to side ``k + 4`` by the translation ``T_k = -(zeta^k + zeta^(k+1))``;
    all eight corners become one cone point of angle ``6 pi`` (the double zero of ``dz``). It is
    the Bolza curve ``y^2 = x^5 - x``. Each of the eight centre-to-side fan triangles is cut into
    ``n^2`` triangles; ``jitter`` moves the interior vertices by up to that fraction of ``1/n``.

    The mesh is abstract: its metric is the flat one given by the side lengths ``ell``; ``face_z``
    are each face's corners in the octagon's plane (complex), so ``dz`` on a side is the
    difference of its ends there (the same from both faces, up to the gluing translation).

    Returns
    -------
    dict
        ``F`` (m, 3), ``ell`` (m, 3) side lengths opposite each corner, ``face_z`` (m, 3)
        complex, ``cone_vertex`` the id of the glued corner.
    """
    if n < 3:
        raise ValueError(f"n must be >= 3 (fewer leave multiple edges after gluing), got {n}")
    if not 0 <= jitter < 0.4:
        raise ValueError(f"jitter must be in [0, 0.4), got {jitter}")
    zeta = np.exp(1j * np.pi / 4)
    pts: dict[tuple[int, int], int] = {}
    pos: list[complex] = []

    def pid(z: complex) -> int:
        key = (round(z.real * 1e9), round(z.imag * 1e9))
        if key not in pts:
            pts[key] = len(pos)
            pos.append(z)
        return pts[key]

    idx = {}
    for k in range(8):
        A, B = zeta**k, zeta ** (k + 1)
        for i in range(n + 1):
            for j in range(n + 1 - i):
                idx[k, i, j] = pid((i * A + j * B) / n)
    tris = []
    for k in range(8):
        for i in range(n):
            for j in range(n - i):
                tris.append((idx[k, i, j], idx[k, i + 1, j], idx[k, i, j + 1]))
                if i + j < n - 1:
                    tris.append((idx[k, i + 1, j], idx[k, i + 1, j + 1], idx[k, i, j + 1]))
    P = np.array(pos)
    T = np.array(tris, dtype=np.int64)
    # glue side k (i + j = n, parameter j / n) to side k + 4 at parameter 1 - j / n
    parent = np.arange(len(P))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for k in range(4):
        for j in range(n + 1):
            a, b = find(idx[k, n - j, j]), find(idx[k + 4, j, n - j])
            if a != b:
                parent[max(a, b)] = min(a, b)
    root = np.array([find(a) for a in range(len(P))])
    uniq, vid = np.unique(root, return_inverse=True)
    # a point is on the boundary when it lies on a side: its class has more than one member
    boundary = np.bincount(vid, minlength=len(uniq))[vid] > 1
    if jitter > 0:
        rng = np.random.default_rng(seed)
        move = (rng.uniform(-1, 1, len(P)) + 1j * rng.uniform(-1, 1, len(P))) * (jitter / n)
        P = np.where(boundary, P, P + move * (np.abs(P) > 1e-12))
    if grading != 1.0:
        # move points radially towards their nearest corner inside a disk of radius rho0:
        # rho -> rho0 (rho / rho0)^grading (keeps sides straight and the gluing consistent)
        corners = zeta ** np.arange(8)
        dist = np.abs(P[:, None] - corners[None, :])
        near = np.argmin(dist, axis=1)
        rho = dist[np.arange(len(P)), near]
        rho0 = 0.5 * abs(zeta - 1)
        inside = rho < rho0
        scale = np.where(inside, (np.minimum(rho, rho0) / rho0) ** (grading - 1.0), 1.0)
        P = corners[near] + (P - corners[near]) * scale
    F = vid[T]
    Z = P[T]
    ell = np.abs(np.column_stack([Z[:, 2] - Z[:, 1], Z[:, 0] - Z[:, 2], Z[:, 1] - Z[:, 0]]))
    return {"F": F, "ell": ell, "face_z": Z, "cone_vertex": int(vid[idx[0, n, 0]])}


def double_torus(
    n_minor: int = 24,
    R: float = 1.2,
    r: float = 0.5,
    gap: float = 0.6,
    hole: float = 0.35,
    jitter: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Two ring tori joined by a straight tube: a closed genus-2 mesh with known cycles.

    Torus 1 (centre ``x = -(R + r + gap / 2)``, axis z) and its mirror image in ``x = 0``; on
    each, the quads of a window of half-size ``hole`` (arc length) around the point nearest the
    other torus are removed, and the two square holes are joined by a tube of ``gap`` length.
    ``n_minor`` vertices go round each tube circle, about as many per unit length the other way;
    ``jitter`` moves the torus vertices in their parameters by up to that fraction of a step.

    Returns
    -------
    V, F : ndarrays
        Consistently oriented closed mesh.
    loops : dict
        Vertex walks ``a1``, ``b1``, ``a2``, ``b2``: the meridian (round the tube) and the
        longitude (round the axis, on the inner equator) of torus 1 and of torus 2, away from
        the holes (oriented arbitrarily; intersection numbers are +-1 between ``ai`` and ``bi``).
    """
    import trimesh

    if not (R > r > 0 and gap > 0 and 0 < hole < r and n_minor >= 8):
        raise ValueError(
            f"need R > r > hole > 0, gap > 0, n_minor >= 8; got R={R}, r={r}, hole={hole}, "
            f"gap={gap}, n_minor={n_minor}"
        )
    nv = int(n_minor)
    nu = int(round(nv * (R + r) / r))
    ku = max(1, int(round(hole / (2 * np.pi * (R + r) / nu))))
    kv = max(1, int(round(hole / (2 * np.pi * r / nv))))
    cx = -(R + r + gap / 2)
    rng = np.random.default_rng(seed)
    ii, jj = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    # signed offsets from the hole centre (index 0, 0)
    si = (ii + nu // 2) % nu - nu // 2
    sj = (jj + nv // 2) % nv - nv // 2
    removed = (np.abs(si) < ku) & (np.abs(sj) < kv)

    def torus_vertices(mirror: bool) -> np.ndarray:
        du = jitter * rng.uniform(-1, 1, nu * nv) * (np.abs(si) > ku + 1)
        dv = jitter * rng.uniform(-1, 1, nu * nv) * (np.abs(sj) > kv + 1)
        u = 2 * np.pi * (ii + du) / nu
        v = 2 * np.pi * (jj + dv) / nv
        X = np.column_stack(
            [(R + r * np.cos(v)) * np.cos(u) + cx, (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)]
        )
        if mirror:
            X[:, 0] *= -1
        return X

    def vid(i, j):
        return (np.asarray(i) % nu) * nv + (np.asarray(j) % nv)

    quads = []
    for i in range(nu):
        for j in range(nv):
            oi = (i + nu // 2) % nu - nu // 2
            oj = (j + nv // 2) % nv - nv // 2
            if -ku <= oi < ku and -kv <= oj < kv:
                continue
            quads.append((vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)))
    Q = np.array(quads, dtype=np.int64)
    tri1 = np.vstack([Q[:, [0, 1, 2]], Q[:, [0, 2, 3]]])
    # hole boundary walk
    ring = (
        [(i, -kv) for i in range(-ku, ku)]
        + [(ku, j) for j in range(-kv, kv)]
        + [(i, kv) for i in range(ku, -ku, -1)]
        + [(-ku, j) for j in range(kv, -kv, -1)]
    )
    L = np.array([vid(i, j) for i, j in ring], dtype=np.int64)
    N1 = nu * nv
    X1, X2 = torus_vertices(False), torus_vertices(True)
    n_rings = max(1, int(round(gap / (2 * np.pi * r / nv))))
    rings = [L]
    Vt = []
    base = 2 * N1
    for s in range(1, n_rings):
        t = s / n_rings
        Vt.append((1 - t) * X1[L] + t * X2[L])
        rings.append(base + (s - 1) * len(L) + np.arange(len(L)))
    rings.append(N1 + L)
    tube = []
    q = np.arange(len(L))
    for a, b in zip(rings[:-1], rings[1:], strict=True):
        tube.append(np.column_stack([a[q], a[(q + 1) % len(L)], b[(q + 1) % len(L)]]))
        tube.append(np.column_stack([a[q], b[(q + 1) % len(L)], b[q]]))
    F = np.vstack([tri1, tri1[:, ::-1] + N1] + tube)
    V = np.vstack([X1, X2] + Vt)
    keep = np.ones(len(V), dtype=bool)
    keep[np.flatnonzero(removed)] = False
    keep[N1 + np.flatnonzero(removed)] = False
    new = np.cumsum(keep) - 1
    V, F = V[keep], new[F]
    mesh = trimesh.Trimesh(V, F, process=False)
    mesh.fix_normals()
    F = np.asarray(mesh.faces, dtype=np.int64)
    a1 = vid(nu // 2, np.arange(nv))
    b1 = vid(np.arange(nu), nv // 2)
    loops = {"a1": new[a1], "b1": new[b1], "a2": new[N1 + a1], "b2": new[N1 + b1]}
    return np.asarray(mesh.vertices, dtype=np.float64), F, loops


def hopf_torus(
    n_t: int = 64,
    n_theta: int = 48,
    alpha0: float = 1.2,
    wiggle: tuple[float, float] = (0.35, 0.25),
    jitter: float = 0.0,
    random_diagonals: bool = False,
    seed: int = 0,
) -> dict:
    """A torus in R^3 with a sheared conformal lattice known exactly: a Hopf torus (Pinkall 1985).

    The preimage in ``S^3`` of a closed curve ``gamma`` on ``S^2`` under the Hopf map is a
    *flat* torus (Pinkall, "Hopf tori in S^3", Invent. Math. 81, 1985); stereographic projection
    ``S^3 -> R^3`` is conformal, so the embedded torus in ``R^3`` has the same conformal modulus.
    With ``gamma(t)`` at polar angle ``alpha(t) = alpha0 + w1 cos t + w2 sin 2t`` and azimuth
    ``t``, its lift ``sigma(t) = (cos(alpha/2) e^{it}, sin(alpha/2))`` and the torus
    ``X(t, theta) = e^{i theta} sigma(t)``, the metric is
    ``(|gamma'|/2)^2 dt^2 + (d theta + cos^2(alpha/2) dt)^2``: flat in
    ``w = s(t) + i (theta + C(t))`` (``s' = |gamma'| / 2``, ``C' = cos^2(alpha/2)``), with periods
    ``omega1 = 2 pi i`` (the fibre) and ``omega2 = L + i C_tot`` (once around ``gamma``),
    ``L = int |gamma'| / 2 dt``, ``C_tot = int cos^2(alpha/2) dt``: a sheared lattice unless
    ``gamma`` is a circle of latitude. ``L`` and ``C_tot`` are integrals of smooth periodic
    functions, computed by the trapezoidal rule on 4096 points (exponentially accurate).

    Parameters
    ----------
    n_t, n_theta : int
        Vertices along ``t`` and around the fibre ``theta``.
    alpha0 : float
        Mean polar angle of ``gamma``, in ``(0, pi)``.
    wiggle : (w1, w2)
        Amplitudes of ``cos t`` and ``sin 2t`` in ``alpha``; ``alpha`` must stay in ``(0, pi)``.
    jitter : float
        Move every vertex in ``(t, theta)`` by up to this fraction of a grid step (< 0.5).
    random_diagonals : bool
        Split each grid quad along a random diagonal (an irregular triangulation); default
        the shorter one.
    seed : int

    Returns
    -------
    dict
        ``V`` (n, 3), ``F`` (m, 3) (counter-clockwise in ``(t, theta)``), ``periods`` (2,)
        complex ``(omega1, omega2)`` in the orientation of ``F``, ``tau`` the modulus
        ``omega2 / omega1`` reduced to the fundamental domain
        (:func:`corticonf.mesh.lattice.reduce_modulus`).
    """
    from corticonf.mesh.lattice import reduce_modulus

    w1, w2 = (float(w) for w in wiggle)
    if n_t < 8 or n_theta < 8:
        raise ValueError(f"n_t and n_theta must be >= 8, got {n_t}, {n_theta}")
    if not 0 <= jitter < 0.5:
        raise ValueError(f"jitter must be in [0, 0.5), got {jitter}")

    def alpha(t):
        return alpha0 + w1 * np.cos(t) + w2 * np.sin(2 * t)

    def dalpha(t):
        return -w1 * np.sin(t) + 2 * w2 * np.cos(2 * t)

    tq = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)
    aq = alpha(tq)
    if aq.min() <= 0.05 or aq.max() >= np.pi - 0.05:
        raise ValueError("alpha(t) must stay inside (0, pi): reduce wiggle or move alpha0")
    L = float(np.mean(0.5 * np.sqrt(dalpha(tq) ** 2 + np.sin(aq) ** 2)) * 2 * np.pi)
    C = float(np.mean(np.cos(aq / 2) ** 2) * 2 * np.pi)
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(n_t), np.arange(n_theta), indexing="ij")
    t = (i + jitter * rng.uniform(-1, 1, i.shape)) * (2 * np.pi / n_t)
    th = (j + jitter * rng.uniform(-1, 1, j.shape)) * (2 * np.pi / n_theta)
    a = alpha(t)
    z1 = np.exp(1j * (th + t)) * np.cos(a / 2)
    z2 = np.exp(1j * th) * np.sin(a / 2)
    X4 = np.stack([z1.real, z1.imag, z2.real, z2.imag], axis=-1).reshape(-1, 4)
    V = X4[:, :3] / (1.0 - X4[:, 3:4])  # stereographic projection from (0, 0, 0, 1)
    vid = np.arange(n_t * n_theta).reshape(n_t, n_theta)
    a00 = vid
    a10 = np.roll(vid, -1, axis=0)
    a11 = np.roll(np.roll(vid, -1, axis=0), -1, axis=1)
    a01 = np.roll(vid, -1, axis=1)
    if random_diagonals:
        flip = rng.random(vid.shape) < 0.5
    else:  # the shorter diagonal of each quad (the grid is sheared in the flat metric)
        d11 = np.linalg.norm(V[a00] - V[a11], axis=-1)
        d01 = np.linalg.norm(V[a10] - V[a01], axis=-1)
        flip = d01 < d11
    f1 = np.where(flip[..., None], np.stack([a00, a10, a01], -1), np.stack([a00, a10, a11], -1))
    f2 = np.where(flip[..., None], np.stack([a10, a11, a01], -1), np.stack([a00, a11, a01], -1))
    F = np.concatenate([f1.reshape(-1, 3), f2.reshape(-1, 3)])
    omega1, omega2 = 2j * np.pi, complex(L, C)
    return {
        "V": V,
        "F": F,
        "periods": np.array([omega1, omega2]),
        "tau": reduce_modulus(omega2 / omega1),
    }


def tangent_jitter(V: np.ndarray, F: np.ndarray, distance: float, seed: int = 0) -> np.ndarray:
    """Every vertex moved by ``distance`` (mesh units) in a uniformly random direction of its
    tangent plane (the area-weighted vertex normal's orthogonal complement): a remeshing-free
    perturbation of a mesh's triangles that keeps its shape."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = np.zeros_like(V)
    for k in range(3):
        np.add.at(N, F[:, k], n)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    d = np.random.default_rng(seed).normal(size=V.shape)
    d -= np.einsum("ij,ij->i", d, N)[:, None] * N
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return V + float(distance) * d


def median_edge(V: np.ndarray, F: np.ndarray) -> float:
    """The median length of the faces' first edges."""
    V = np.asarray(V, dtype=np.float64)
    return float(np.median(np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1)))


def pushed_vertex_icosphere(subdivisions: int = 3, vertex: int = 7):
    """An icosphere on the unit sphere ``(V, F)`` and a sphere map ``S`` of it that is the
    identity (the exact conformal map: every chord triangle is its own mesh triangle) but
    for one vertex pushed across its ring, which folds its fan of faces over."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    S = V.copy()
    nb = np.unique(F[np.any(F == vertex, axis=1)])
    j = nb[nb != vertex][0]
    S[vertex] = 2.5 * S[j] - 1.5 * S[vertex]
    S[vertex] /= np.linalg.norm(S[vertex])
    return V, F, S
