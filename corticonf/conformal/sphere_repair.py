"""Repairs of a sphere map (flips, corner angles): one concern, long as both share patch solves.

:func:`repair_flips` re-solves small, bounded patches around flipped or collapsed chord
triangles with positive weights (cotangent where they are, mean value elsewhere), which unfolds
them, then lowers the corner-angle distortion of the patch's faces by Gauss-Newton steps that
move only the re-solved vertices and never flip or collapse a face; it records what it did
(:class:`FlipRepair`). :func:`refine_angles` runs the same kind of steps (:func:`angle_jacobian`)
on the whole map without flipping a triangle (:func:`n_flipped`).
Both are steps 5 and 6 of :func:`corticonf.conformal.sphere.sphere_map`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.sparse as sp

from corticonf.conformal.sphere_projection import inverse_stereographic, stereographic
from corticonf.mesh.linalg import SPDSolver
from corticonf.mesh.ops import corner_angles

__all__ = [
    "REPAIR_WEIGHTS",
    "FlipRepair",
    "angle_jacobian",
    "n_flipped",
    "refine_angles",
    "repair_flips",
]

logger = logging.getLogger(__name__)


def _mean_value_weights(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Floater's (2003) mean value weights ``w_ij = (tan(a/2) + tan(b/2)) / |v_i - v_j|`` on
    the mesh edges (a, b the angles at ``v_i`` beside edge ij): strictly positive, so a
    harmonic map with them and a convex boundary is an embedding (Tutte; Floater 2003)."""
    n = V.shape[0]
    ang = corner_angles(V, F)
    t = np.tan(0.5 * ang)
    rows, cols, vals = [], [], []
    for k in range(3):
        i = F[:, k]
        for j in (F[:, (k + 1) % 3], F[:, (k + 2) % 3]):
            rows.append(i)
            cols.append(j)
            vals.append(t[:, k] / np.maximum(np.linalg.norm(V[i] - V[j], axis=1), 1e-300))
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )


def _shape(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twice the area and ``2 A / sum l^2`` (1 / (2 sqrt 3) for an equilateral triangle) of
    3D triangles ``P`` (m, 3, 3); the cross products are returned for orientation tests."""
    a = P[:, 1] - P[:, 0]
    b = P[:, 2] - P[:, 0]
    c = P[:, 2] - P[:, 1]
    cr = np.cross(a, b)
    dbl = np.sqrt(np.einsum("ij,ij->i", cr, cr))
    l2 = np.einsum("ij,ij->i", a, a) + np.einsum("ij,ij->i", b, b) + np.einsum("ij,ij->i", c, c)
    return cr, dbl / np.maximum(l2, 1e-300)


def _bad_faces(
    V: np.ndarray, F: np.ndarray, S: np.ndarray, min_shape_ratio: float
) -> tuple[np.ndarray, np.ndarray]:
    """Faces whose chord triangle is flipped or nearly degenerate: its shape quality
    ``2 A / sum l^2`` below ``min_shape_ratio`` times the mesh triangle's (an affine map with
    Beltrami coefficient ``|mu| = k`` keeps at least ``(1 - k) / (1 + k)`` of it). Returns the
    bad faces and, among them, the flipped ones (m,) bool."""
    T = S[F]
    cr, q = _shape(T)
    flipped = _flipped(T, cr)
    bad = flipped.copy()
    # the mesh quality is at most that of an equilateral triangle: test only the candidates
    cand = np.flatnonzero(~bad & ~(q >= min_shape_ratio / (2.0 * np.sqrt(3.0))))
    if len(cand):
        bad[cand] = ~(q[cand] >= min_shape_ratio * _shape(V[F[cand]])[1])
    return bad, flipped


#: what :attr:`FlipRepair.weights` says about how a re-solved patch got its positions
REPAIR_WEIGHTS = (
    "unfolded by a positive solve (mesh cotangent weights on every patch vertex whose cotangent "
    "weights are all positive, Floater's mean value weights, positive but not conformal, on the "
    "others), then Gauss-Newton steps on the corner-angle error of the patch's faces that move "
    "only the re-solved vertices and never flip or collapse a face"
)


@dataclass
class FlipRepair:
    """What :func:`repair_flips` did: the record ``sphere_map`` attaches to its result and
    :func:`corticonf.conformal.metrics.distortion` reports as ``sphere_repair``.

    Attributes
    ----------
    n_bad_before, n_flipped_before, n_bad_after, n_flipped_after : int
        Bad (flipped or collapsed) and flipped chord triangles before and after the repair.
    n_vertices, n_vertices_moved : int
        Vertices of the map; those whose position changed.
    n_vertices_mean_value : int
        Of the moved, those whose unfolding solve used mean value (non-conformal) weights; the
        others used the mesh's cotangent weights. The angle steps then move them on.
    n_vertices_refined : int
        Of the moved, those the angle steps moved.
    refine_steps : int
        Angle steps taken (each lowers the smoothed corner-angle error of the patch's faces).
    patch_angle_deg_given, patch_angle_deg_unfolded, patch_angle_deg_after : float
        Mean corner-angle distortion (degrees, as in
        :func:`corticonf.conformal.metrics.distortion`) over the faces at moved vertices: in
        the map given, after the unfolding solve, and returned (0 when nothing moved).
    max_rings : int
        Largest patch radius tried, in rings of vertices around a bad face.
    rounds : list of dict
        Per re-solve round: ``rings`` (largest radius), ``n_patches``, ``n_vertices`` (free
        vertices re-solved), ``n_mean_value``, ``n_bad_after``.
    kept_round : int
        The round whose result is returned (the fewest flipped, then bad faces; 0: none
        helped, the map is returned unchanged).
    stopped : str
        Why it stopped: ``"nothing to repair"``, ``"repaired"`` (by the re-solves or by the
        angle steps after them), ``"patch limit"`` (a bad face remains at ``max_rings`` or the
        patch would exceed ``max_patch_fraction``) or ``"round limit"``.
    seconds : float
        Wall time of the repair.
    """

    n_bad_before: int = 0
    n_flipped_before: int = 0
    n_bad_after: int = 0
    n_flipped_after: int = 0
    n_vertices: int = 0
    n_vertices_moved: int = 0
    n_vertices_mean_value: int = 0
    n_vertices_refined: int = 0
    refine_steps: int = 0
    patch_angle_deg_given: float = 0.0
    patch_angle_deg_unfolded: float = 0.0
    patch_angle_deg_after: float = 0.0
    max_rings: int = 0
    rounds: list[dict] = field(default_factory=list)
    kept_round: int = 0
    stopped: str = "nothing to repair"
    seconds: float = 0.0

    @property
    def repaired(self) -> bool:
        """No bad face is left."""
        return self.n_bad_after == 0

    @property
    def angle_not_raised(self) -> bool:
        """The repair left the faces it touched no further from conformal than it found them
        (mean corner-angle distortion over the faces at moved vertices)."""
        return self.patch_angle_deg_after <= self.patch_angle_deg_given

    @property
    def fraction_moved(self) -> float:
        """Fraction of the mesh's vertices that the repair moved."""
        return self.n_vertices_moved / self.n_vertices if self.n_vertices else 0.0

    def to_dict(self) -> dict:
        """JSON-able form (the ``sphere_repair`` metrics record of ``parametrize``)."""
        out = asdict(self)
        out.update(
            repaired=self.repaired,
            angle_not_raised=self.angle_not_raised,
            fraction_moved=self.fraction_moved,
            weights=REPAIR_WEIGHTS if self.n_vertices_moved else "",
        )
        return out


def _patch_solve(V, F, S, vf, A, free, inside):
    """Re-solve the positions of the patch vertices ``free`` with their one-ring rim fixed.

    Harmonic in the stereographic chart centred on the patch, row by row: the mesh's own
    cotangent weights (the discrete conformal map; Pinkall & Polthier 1993) on every vertex
    whose cotangent weights are all positive, Floater's mean value weights on the others. All
    rows are then convex combinations of the mesh neighbours, so with a convex rim the patch
    is embedded (Floater 2003: the theorem needs positive weights, not symmetric ones).
    Returns the new sphere points of ``free`` and which rows used mean value weights."""
    from scipy.sparse.linalg import splu

    from corticonf.mesh.ops import cotangent_laplacian

    rim = np.unique(A[free].indices)
    rim = rim[~inside[rim]]
    if len(rim) < 3:
        return None, None
    # chart centred on the patch: rotate its mean direction to the north pole
    m = S[free].mean(axis=0)
    m /= np.linalg.norm(m)
    axis = np.cross(m, [0.0, 0.0, 1.0])
    sa, ca = np.linalg.norm(axis), m[2]
    if sa > 1e-12:
        K = np.cross(np.eye(3), axis / sa)
        Rm = np.eye(3) + sa * K + (1.0 - ca) * (K @ K)
    else:
        Rm = np.eye(3) if ca > 0 else np.diag([1.0, -1.0, -1.0])
    sub = np.concatenate([free, rim])
    Z = stereographic(S[sub] @ Rm.T, 0)
    Fl = F[np.unique(vf[free].indices)]
    loc = np.full(V.shape[0], -1, dtype=np.int64)
    used = np.unique(Fl)
    loc[used] = np.arange(len(used))
    Vl, Fll = V[used], loc[Fl]
    # every face at a free vertex is in Fl, so its rows are complete
    Wc = -cotangent_laplacian(Vl, Fll)
    Wc.setdiag(0.0)
    Wc.eliminate_zeros()
    Wc = Wc.tocsr()[loc[free]][:, loc[sub]]
    Wm = _mean_value_weights(Vl, Fll)[loc[free]][:, loc[sub]]
    # a row with a non-positive cotangent weight (a non-Delaunay edge at the vertex) is not a
    # convex combination: mean value weights there
    Ab = sp.csr_matrix(A[free][:, sub])
    neg = np.asarray((Ab - (Wc > 0).multiply(Ab)).sum(axis=1)).ravel() > 0
    W = (sp.diags((~neg).astype(np.float64)) @ Wc + sp.diags(neg.astype(np.float64)) @ Wm).tocsr()
    deg = np.asarray(W.sum(axis=1)).ravel()
    nf = len(free)
    M = (sp.diags(deg) - W[:, :nf]).tocsc()
    rhs = W[:, nf:] @ Z[nf:]
    zf = splu(M).solve(np.column_stack([rhs.real, rhs.imag]))
    return inverse_stereographic(zf[:, 0] + 1j * zf[:, 1]) @ Rm, neg


def _patch_angle_deg(V: np.ndarray, F: np.ndarray, S: np.ndarray) -> float:
    """Mean ``|chord corner angle - mesh corner angle|`` (degrees) over the faces ``F``."""
    return float(np.degrees(np.abs(corner_angles(S, F) - corner_angles(V, F))).mean())


def _refine_patch(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    free: np.ndarray,
    steps: int,
    min_shape_ratio: float,
    *,
    eps_deg: float = 0.5,
    eps_decay: float = 0.8,
    eps_min_deg: float = 0.003,
    damping: float = 1e-4,
    max_freezes: int = 6,
) -> tuple[np.ndarray, int, int]:
    """Gauss-Newton steps on the corner-angle error of the faces at the vertices ``free``.

    The objective and its smoothing are those of :func:`refine_angles` (a smoothed L1 norm of
    ``theta_c(S) - theta_c(V)`` over the corners of the faces at ``free``), but only the
    vertices ``free`` move, so the repair stays inside its patch. A step may not flip a face
    or make one bad (:func:`_bad_faces`) that was not: the vertices of the faces it would spoil
    are held where they are and the step is solved again (an active set, at most
    ``max_freezes`` times a step; then the steps stop). Near a sharp cone of the mesh metric
    the conformal optimum itself collapses faces, so these constraints are active there and
    the steps stop short of it. Returns the map with the best state (fewest bad faces, then
    lowest mean angle error), the steps taken and the vertices that moved."""
    n = V.shape[0]
    isfree = np.zeros(n, dtype=bool)
    isfree[free] = True
    fl = np.flatnonzero(isfree[F].any(axis=1))
    used = np.unique(F[fl])
    loc = np.full(n, -1, dtype=np.int64)
    loc[used] = np.arange(len(used))
    Fl, Vl, Sl = loc[F[fl]], V[used], S[used].copy()
    target = corner_angles(Vl, Fl)
    movable = isfree[used]
    bad0, flip0 = _bad_faces(Vl, Fl, Sl, min_shape_ratio)
    best = (int(bad0.sum()), _patch_angle_deg(Vl, Fl, Sl), Sl.copy(), 0)
    taken = 0
    for it in range(steps):
        eps = np.radians(max(eps_min_deg, eps_deg * eps_decay**it))
        r, J, t1, t2 = angle_jacobian(Sl, Fl, target)
        w = 1.0 / np.sqrt(r**2 + eps**2)
        act = movable.copy()
        for _try in range(max_freezes):
            cols = np.flatnonzero(np.repeat(act, 2))
            if len(cols) == 0:
                break
            Jc = J[:, cols]
            A = (Jc.T @ sp.diags(w) @ Jc).tocsr()
            A = A + (damping * A.diagonal().mean() + 1e-300) * sp.identity(len(cols), format="csr")
            d = np.zeros(2 * len(used))
            d[cols] = SPDSolver(A).solve(-(Jc.T @ (w * r)))
            # only the movable rows change (a renormalised fixed point would differ in bits)
            Sn = Sl.copy()
            mv = np.flatnonzero(act)
            P = Sl[mv] + d[2 * mv, None] * t1[mv] + d[2 * mv + 1, None] * t2[mv]
            Sn[mv] = P / np.linalg.norm(P, axis=1, keepdims=True)
            bad, flip = _bad_faces(Vl, Fl, Sn, min_shape_ratio)
            worse = (bad & ~bad0) | (flip & ~flip0)
            if not worse.any():
                break
            act[Fl[worse].ravel()] = False
        else:
            break
        if len(cols) == 0:
            break
        Sl, bad0, flip0 = Sn, bad, flip
        taken = it + 1
        state = (int(bad0.sum()), _patch_angle_deg(Vl, Fl, Sl))
        logger.debug(
            "flip repair angle step %d: %.4f deg over %d faces, %d held of %d, %d bad faces",
            taken, state[1], len(Fl), int((movable & ~act).sum()), int(movable.sum()), state[0],
        )  # fmt: skip
        if state < best[:2]:
            best = (*state, Sl.copy(), taken)
    out = S.copy()
    out[used] = best[2]
    return out, best[3], int(np.any(best[2] != S[used], axis=1).sum())


def repair_flips(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    *,
    min_shape_ratio: float = 0.025,
    rings: int = 2,
    max_rings: int = 16,
    max_rounds: int = 8,
    max_patch_fraction: float = 0.25,
    refine_steps: int = 10,
) -> tuple[np.ndarray, FlipRepair]:
    """Remove flipped (and nearly degenerate) chord triangles of a sphere map by local re-solves.

    Around the bad faces (flipped, or with an image nearly collinear, which makes a spike in
    ``lambda``: shape quality ``2 A / sum l^2`` under ``min_shape_ratio`` times the mesh
    triangle's, i.e. about Beltrami ``|mu| > 0.95``) take the ``rings``-ring patch of their
    vertices, keep the vertices just outside it fixed, and re-solve the patch as a discrete
    harmonic map in the stereographic chart centred on it (:func:`_patch_solve`): cotangent
    weights (conformal) where they are all positive, Floater's mean value weights only on the
    vertices with a non-Delaunay edge. A patch that still holds a bad face is grown (twice the
    rings) and solved again, up to ``max_rings`` rings and ``max_patch_fraction`` of the
    vertices: the repair stays local. What it could not repair within these bounds it leaves
    as it is and says so (``FlipRepair.stopped``, ``n_bad_after``); faces far from the bad
    ones keep their (conformal) positions.

    Positive weights unfold a patch (Floater 2003) but mean value weights are not conformal.
    So ``refine_steps`` Gauss-Newton steps then lower the corner-angle distortion of the
    patch's faces, the measure of conformality of :func:`corticonf.conformal.metrics.distortion`
    (:func:`refine_angles`' objective, with only the re-solved vertices free and no face
    allowed to flip or collapse). The intrinsic Delaunay weights of the map itself cannot do
    this: the linear map is already harmonic for them, and a patch re-solved with them lands
    back on the folded faces. ``FlipRepair.patch_angle_deg_*`` say how conformal the patch
    was, is after the unfolding solve and is returned.

    Parameters
    ----------
    V : (n, 3) ndarray
        Mesh vertices.
    F : (m, 3) ndarray of int
        Faces.
    S : (n, 3) ndarray
        Map onto the unit sphere.
    min_shape_ratio : float
        Faces whose image keeps less of the mesh triangle's shape quality count as bad.
    rings : int
        Initial patch size, in rings of vertices around the bad faces.
    max_rings : int
        Largest patch size, in rings (>= ``rings``).
    max_rounds : int
        Limit on the number of re-solve rounds.
    max_patch_fraction : float
        Largest patch, as a fraction of the vertices: a bigger one is not solved.
    refine_steps : int
        Angle steps after the unfolding solve (0: the positive solve's positions are kept).

    Returns
    -------
    S : (n, 3) ndarray
        The repaired map (``S`` itself when nothing was bad).
    report : FlipRepair
        What was done (vertices moved, with which weights, what is left).

    Raises
    ------
    ValueError
        On parameters out of range.
    """
    from scipy.sparse.csgraph import connected_components

    from corticonf.mesh.ops import vertex_adjacency

    if not (rings >= 1 and max_rings >= rings and max_rounds >= 1):
        raise ValueError(
            f"need 1 <= rings <= max_rings and max_rounds >= 1; got {rings}, {max_rings}, "
            f"{max_rounds}"
        )
    if not 0.0 < max_patch_fraction <= 1.0:
        raise ValueError(f"max_patch_fraction must be in (0, 1], got {max_patch_fraction}")
    if refine_steps < 0:
        raise ValueError(f"refine_steps must be >= 0, got {refine_steps}")
    t0 = time.perf_counter()
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = V.shape[0]
    bad, flipped = _bad_faces(V, F, S, min_shape_ratio)
    report = FlipRepair(n_vertices=n)
    report.n_bad_before = report.n_bad_after = int(bad.sum())
    report.n_flipped_before = report.n_flipped_after = int(flipped.sum())
    if not bad.any():
        report.seconds = time.perf_counter() - t0
        return S, report
    S0 = S
    S = S.copy()
    A = vertex_adjacency(F, n)
    # faces around each vertex, to build the weights and re-check only where S moved
    vf = sp.csr_matrix(
        (np.ones(3 * len(F)), (F.ravel(), np.repeat(np.arange(len(F)), 3))), shape=(n, len(F))
    )
    k = np.zeros(n, dtype=np.int64)  # rings used around each vertex of a bad face
    mean_value = np.zeros(n, dtype=bool)  # the final position came from a mean value row
    # the best state so far (fewest flipped, then fewest bad faces; the earlier on a tie):
    # a round that does not help is undone
    best = (report.n_flipped_before, report.n_bad_before, S0, mean_value.copy(), 0)
    report.stopped = "round limit"
    for rnd in range(max_rounds):
        seeds = np.unique(F[bad])
        grown = np.minimum(np.maximum(k[seeds] * 2, rings), max_rings)
        if rnd > 0 and np.array_equal(grown, k[seeds]):
            report.stopped = "patch limit"
            break
        k[seeds] = grown
        patch = np.zeros(n, dtype=bool)
        for kk in np.unique(grown):
            grow = np.zeros(n, dtype=bool)
            grow[seeds[grown == kk]] = True
            for _r in range(int(kk)):
                grow |= (A @ grow.astype(np.float64)) > 0
            patch |= grow
        idx = np.flatnonzero(patch)
        ncomp, lab = connected_components(A[idx][:, idx], directed=False)
        sizes = np.bincount(lab, minlength=ncomp)
        solved, n_mv = 0, 0
        for c in np.flatnonzero(sizes <= max_patch_fraction * n):
            free = idx[lab == c]
            inside = np.zeros(n, dtype=bool)
            inside[free] = True
            Sf, neg = _patch_solve(V, F, S, vf, A, free, inside)
            if Sf is None:
                continue
            S[free] = Sf
            mean_value[free] = neg
            solved += len(free)
            n_mv += int(neg.sum())
        near = np.unique(vf[idx].indices)
        bad = np.zeros(len(F), dtype=bool)
        flipped = np.zeros(len(F), dtype=bool)
        bad[near], flipped[near] = _bad_faces(V, F[near], S, min_shape_ratio)
        report.rounds.append(
            dict(rings=int(grown.max()), n_patches=int(ncomp), n_vertices=solved,
                 n_mean_value=n_mv, n_bad_after=int(bad.sum()))
        )  # fmt: skip
        logger.info(
            "flip repair round %d: %d patches (%d vertices, up to %d rings), %d bad faces left",
            rnd + 1, ncomp, solved, grown.max(), bad.sum(),
        )  # fmt: skip
        if (int(flipped.sum()), int(bad.sum())) < best[:2]:
            best = (int(flipped.sum()), int(bad.sum()), S.copy(), mean_value.copy(), rnd + 1)
        if (sizes > max_patch_fraction * n).any():
            report.stopped = "patch limit"
            break
        if not bad.any():
            report.stopped = "repaired"
            break
    report.n_flipped_after, report.n_bad_after, S, mean_value, report.kept_round = best
    # everything the repair touched, against what it was given
    moved = np.any(S != S0, axis=1)
    report.max_rings = int(k.max())
    if moved.any():
        at_moved = F[moved[F].any(axis=1)]
        report.patch_angle_deg_given = _patch_angle_deg(V, at_moved, S0)
        report.patch_angle_deg_unfolded = _patch_angle_deg(V, at_moved, S)
        if refine_steps:
            S, report.refine_steps, report.n_vertices_refined = _refine_patch(
                V, F, S, np.flatnonzero(moved), refine_steps, min_shape_ratio
            )
            # the steps never spoil a face, so only faces they mended change the counts
            bad, flipped = _bad_faces(V, F, S, min_shape_ratio)
            report.n_bad_after, report.n_flipped_after = int(bad.sum()), int(flipped.sum())
            if not report.n_bad_after:
                report.stopped = "repaired"
        report.patch_angle_deg_after = _patch_angle_deg(V, at_moved, S)
        logger.info(
            "flip repair: angle distortion of the %d faces it touched %.3f deg (given) -> "
            "%.3f (unfolded) -> %.3f deg after %d angle steps",
            len(at_moved), report.patch_angle_deg_given, report.patch_angle_deg_unfolded,
            report.patch_angle_deg_after, report.refine_steps,
        )  # fmt: skip
    moved = np.any(S != S0, axis=1)
    report.n_vertices_moved = int(moved.sum())
    report.n_vertices_mean_value = int((moved & mean_value).sum())
    report.seconds = time.perf_counter() - t0
    if report.n_bad_after:
        logger.warning(
            "flip repair stopped (%s) with %d bad faces (%d flipped) left of %d; it moved %d "
            "vertices (%d with mean value weights)",
            report.stopped, report.n_bad_after, report.n_flipped_after, report.n_bad_before,
            report.n_vertices_moved, report.n_vertices_mean_value,
        )  # fmt: skip
    if not report.angle_not_raised:
        logger.warning(
            "flip repair raised the angle distortion of the faces it touched: %.3f -> %.3f deg "
            "(%d vertices moved)",
            report.patch_angle_deg_given, report.patch_angle_deg_after, report.n_vertices_moved,
        )  # fmt: skip
    return S, report


def angle_jacobian(
    S: np.ndarray, F: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, sp.csr_matrix, np.ndarray, np.ndarray]:
    """Corner-angle residuals of the chord triangles and their Jacobian for tangent moves.

    Parameters
    ----------
    S : (n, 3) ndarray
        Points on the unit sphere.
    F : (m, 3) ndarray of int
        Faces.
    target : (m, 3) ndarray
        Target corner angles (radians), e.g. the mesh's own.

    Returns
    -------
    r : (3m,) ndarray
        Chord-triangle corner angle minus target, corner ``k`` of face ``f`` at ``3 f + k``.
    J : (3m, 2n) scipy.sparse.csr_matrix
        Derivative of ``r`` for moves ``d[2 i] t1[i] + d[2 i + 1] t2[i]`` of vertex ``i``.
    t1, t2 : (n, 3) ndarray
        The orthonormal tangent bases of the moves.
    """
    n, m = S.shape[0], F.shape[0]
    P = [S[F[:, k]] for k in range(3)]
    nrm = np.cross(P[1] - P[0], P[2] - P[0])
    nu = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    helper = np.where(np.abs(S[:, [2]]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    t1 = np.cross(S, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(S, t1)
    rows, cols, vals = [], [], []
    r = np.empty((m, 3))
    for k in range(3):
        a = P[(k + 1) % 3] - P[k]
        b = P[(k + 2) % 3] - P[k]
        ang = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
        r[:, k] = ang - target[:, k]
        # d(angle)/d(p_{k+1}) = -(n x a)/|a|^2, d/d(p_{k+2}) = (n x b)/|b|^2
        ga = -np.cross(nu, a) / np.einsum("ij,ij->i", a, a)[:, None]
        gb = np.cross(nu, b) / np.einsum("ij,ij->i", b, b)[:, None]
        row = 3 * np.arange(m) + k
        for idx, g in ((F[:, (k + 1) % 3], ga), (F[:, (k + 2) % 3], gb), (F[:, k], -ga - gb)):
            for d, t in enumerate((t1, t2)):
                rows.append(row)
                cols.append(2 * idx + d)
                vals.append(np.einsum("ij,ij->i", g, t[idx]))
    J = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * m, 2 * n)
    )
    return r.ravel(), J, t1, t2


def _flipped(T: np.ndarray, cr: np.ndarray) -> np.ndarray:
    """Chord triangles ``T`` (m, 3, 3) on the unit sphere whose normal ``cr`` points inward."""
    return np.einsum("ij,ij->i", cr, T.sum(axis=1)) <= 0


def n_flipped(S: np.ndarray, F: np.ndarray) -> int:
    """Number of chord triangles of the sphere map ``S`` (n, 3) whose normal points inward."""
    T = S[F]
    return int(_flipped(T, np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])).sum())


def refine_angles(
    V: np.ndarray,
    F: np.ndarray,
    S: np.ndarray,
    steps: int = 3,
    eps_deg: float = 0.5,
    *,
    eps_decay: float = 0.8,
    eps_min_deg: float = 0.003,
    damping: float = 1e-4,
) -> np.ndarray:
    """Decrease the mean corner-angle distortion of a sphere map by Gauss-Newton steps.

    Minimises ``sum_c sqrt((theta_c(S) - theta_c(V))^2 + eps^2)``, a smoothed L1 norm of the
    corner-angle error over all ``3 m`` corners of the chord triangles, i.e. exactly the
    angle distortion reported by :func:`corticonf.conformal.metrics.distortion` (Lui, Wang &
    Chan 2005 section 3.1 ask for a conformal map; the linear steps of :func:`sphere_map` only
    minimise a Dirichlet energy). Iteratively reweighted Gauss-Newton on tangent-plane moves of
    the sphere points with a small Levenberg damping; the smoothing width ``eps`` starts at
    ``eps_deg`` and shrinks by ``eps_decay`` per step down to ``eps_min_deg`` (a continuation
    towards the non-smooth L1 objective: a wide ``eps`` gives long, safe first steps, a narrow
    one lets many corners reach zero error, which is what an L1 optimum looks like). A step
    that would flip a triangle is halved (up to 5 times) or the iteration stops. Each step
    costs one sparse factorisation of a (2n, 2n) matrix.

    Parameters
    ----------
    V : (n, 3) ndarray
        Mesh vertices.
    F : (m, 3) ndarray of int
        Faces.
    S : (n, 3) ndarray
        Flip-free starting map onto the unit sphere (e.g. the linear :func:`sphere_map`).
    steps : int
        Number of Gauss-Newton steps (0 returns ``S`` unchanged).
    eps_deg : float
        Initial smoothing width of the L1 norm, degrees.
    eps_decay : float
        Factor in (0, 1] applied to the width after each step (1: fixed width).
    eps_min_deg : float
        Smallest smoothing width, degrees.
    damping : float
        Levenberg damping, relative to the mean diagonal of the Gauss-Newton matrix.

    Returns
    -------
    S : (n, 3) ndarray
        Refined points on the unit sphere, still free of flipped chord triangles.

    Raises
    ------
    ValueError
        On inconsistent shapes or parameters out of range.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    S = np.asarray(S, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3 or S.shape != V.shape:
        raise ValueError(
            f"V and S must be (n, 3) and F (m, 3); got {V.shape}, {S.shape} and {F.shape}"
        )
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    if not (eps_deg > 0 and eps_min_deg > 0 and 0 < eps_decay <= 1 and damping >= 0):
        raise ValueError(
            "need eps_deg > 0, eps_min_deg > 0, 0 < eps_decay <= 1 and damping >= 0; got "
            f"{eps_deg}, {eps_min_deg}, {eps_decay}, {damping}"
        )
    target = corner_angles(V, F)
    n = S.shape[0]
    for it in range(steps):
        eps = np.radians(max(eps_min_deg, eps_deg * eps_decay**it))
        r, J, t1, t2 = angle_jacobian(S, F, target)
        w = 1.0 / np.sqrt(r**2 + eps**2)
        A = (J.T @ sp.diags(w) @ J).tocsr()
        A = A + (damping * A.diagonal().mean() + 1e-300) * sp.identity(2 * n, format="csr")
        d = SPDSolver(A).solve(-(J.T @ (w * r)))
        D = d[0::2, None] * t1 + d[1::2, None] * t2
        for _try in range(6):
            Sn = S + D
            Sn /= np.linalg.norm(Sn, axis=1, keepdims=True)
            if n_flipped(Sn, F) == 0:
                break
            D = 0.5 * D
        else:
            break
        S = Sn
    return S
