"""Chan-Vese two-phase segmentation on a surface through its conformal charts (eq. 15-18).

Energy (paper eq. 15, with the area term of Getreuer's formulation)::

    F(c1, c2, psi) = lambda1 int_M (u0 - c1)^2 H(psi) dS + lambda2 int_M (u0 - c2)^2 (1 - H(psi)) dS
                     + nu int_M H(psi) dS + mu length({psi = 0})

On a chart ``dS = lam dx dy`` and ``length = int sqrt(lam) |grad H(psi)| dx dy`` (eq. 3). For fixed
``psi`` the minimising constants are the ``lam``-weighted region means (eq. 16-17).

The flow
--------
The first variation of ``F`` in the chart's Euclidean ``L^2(dx dy)`` is
``delta(psi) [lam lambda1 (u0-c1)^2 - lam lambda2 (u0-c2)^2 + lam nu - mu div(sqrt(lam) grad psi
/ |grad psi|)]``. The *surface* ``L^2(M)`` gradient divides it by ``lam`` (because
``<a, b>_M = int a b lam dx dy``), giving the intrinsic flow::

    d psi / dt = delta(psi) [mu kappa - nu - lambda1 (u0 - c1)^2 + lambda2 (u0 - c2)^2],
    kappa = (1 / lam) div(sqrt(lam) grad psi / |grad psi|)      (geodesic curvature, eq. 11)

This differs from the text copy of eq. 18, which multiplies the whole bracket by ``lam`` and
leaves ``lam`` off the divergence's ``1/lam``: that is neither the Euclidean nor the surface
gradient of eq. 15 (the Euclidean one would put ``lam`` on the data terms only). Both correct
forms are descent directions; the surface form makes ``dt`` mean the same thing everywhere on
``M`` whatever the chart's ``lam``.

The scheme
----------
Getreuer's semi-implicit scheme (IPOL 2012), exactly as :func:`skimage.segmentation.chan_vese`
implements it, generalised by the metric: per cell ``kappa = sum_d W_d (psi_d - psi)`` over the
four neighbours with ``W_d = sqrt(lam)_d / (lam h_d^2 G_d)`` (``sqrt(lam)_d`` the face average,
``G_d`` Getreuer's one-sided gradient norm at the face), and

    psi_new = (psi + dt delta(psi) (mu sum_d W_d psi_d + F)) / (1 + dt delta(psi) mu sum_d W_d)

with ``delta(x) = eps / (eps^2 + x^2)``, ``eps = 1`` (scikit-image's delta, which is ``pi`` times
the derivative of its ``H``: a constant rescaling of time). With ``lam == 1`` and unit spacing
this is scikit-image's update bit for bit. Neighbours outside ``inside`` take the centre value
(Neumann, :func:`corticonf.operators.neighbours`); a sphere atlas exchanges its overlap after
every step, so the two charts carry one level set with no seam.

Units and resolution
--------------------
On a chart ``lam`` carries mm^2 (cell areas ``lam hx hy`` in mm^2, lengths ``sqrt(lam) |grad|``
in mm), so eq. 15 is a continuum energy whatever the grid. With ``rescale='std'`` the intensity
is a surface z-score, the data terms are dimensionless per mm^2, ``mu`` is a length in mm and
``nu`` is dimensionless: the same numbers give the same segmentation on a coarse or fine grid
(``tests/test_chan_vese.py``) and on a 10k or a 160k mesh (``reports/sulci_scale.md``).
scikit-image's ``[0, 1]`` rescaling instead ties ``mu`` to the two most extreme cells.

Stopping
--------
scikit-image stops when the RMS change of ``psi`` in one step is below ``tol``. On a fine grid
each step is small because it moves the front by about a cell, not because the segmentation has
settled (a native-resolution run stopped after 36 steps with its energy still falling
linearly). ``energy_tol`` stops on the energy instead: its mean relative change per iteration
over a window. The flow can still freeze without reaching the energy minimum: without
reinitialisation ``|psi|`` grows where the data agree and ``delta(psi)`` then slows the front
(a small region that a large ``mu`` should remove can survive).
"""

from __future__ import annotations

import numpy as np

from corticonf import operators
from corticonf.grid import ChartAtlas
from corticonf.models._common import (
    ModelResult,
    atlas_sum,
    cell_area,
    check_atlas,
    check_fields,
    check_iter,
    check_nonnegative,
    check_positive,
)

__all__ = ["chan_vese", "chan_vese_energy"]

_ETA = 1e-16  # scikit-image's guard against 0/0 in the face gradient norms
_EPS = 1.0  # scikit-image's width of the regularised delta / Heaviside


def _delta(x: np.ndarray) -> np.ndarray:
    return _EPS / (_EPS**2 + x**2)


def _heaviside(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + (2.0 / np.pi) * np.arctan(x / _EPS))


def _region_means(atlas, image, psi, areas) -> tuple[float, float]:
    """``lam``-weighted means of the image where ``psi > 0`` and elsewhere (eq. 16-17)."""
    H = [(p > 0).astype(np.float64) for p in psi]
    a_in = atlas_sum(atlas, H, areas)
    a_all = sum(float(a.sum()) for a in areas)
    s_in = atlas_sum(atlas, [u * h for u, h in zip(image, H, strict=True)], areas)
    s_all = atlas_sum(atlas, image, areas)
    # scikit-image convention: an empty region has mean 0 rather than NaN
    c1 = s_in / a_in if a_in > 0 else 0.0
    c2 = (s_all - s_in) / (a_all - a_in) if a_all - a_in > 0 else 0.0
    return c1, c2


def chan_vese_energy(
    atlas: ChartAtlas,
    image_fields: list[np.ndarray],
    psi_fields: list[np.ndarray],
    mu: float = 0.25,
    nu: float = 0.0,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
) -> float:
    """Discrete Chan-Vese energy (eq. 15) of a level set on an atlas.

    ``sum_owned lam h^2 [lambda1 (u-c1)^2 H + lambda2 (u-c2)^2 (1-H) + nu H] + mu L`` with the
    sharp ``H = [psi > 0]``, its region means ``c1, c2`` (eq. 16-17) and ``L`` the length of the
    region's boundary on the surface, ``sum sqrt(lam) |grad H| h^2`` with forward differences
    (eq. 3 for a sharp ``H``). This is the piecewise-constant Mumford-Shah energy of the current
    segmentation; unlike the smoothed-``H`` energy it does not depend on the scale of ``psi``
    (which the scheme, having no reinitialisation, lets drift). The image is used as given
    (:func:`chan_vese` passes its rescaled copy).

    Parameters
    ----------
    atlas : ChartAtlas
    image_fields, psi_fields : list of (ny, nx) ndarray
        Intensity and level set per chart.
    mu, nu, lambda1, lambda2 : float
        As in :func:`chan_vese`.

    Returns
    -------
    float
        The energy, in intensity^2 x surface area (mm^2 on a cortex).
    """
    atlas = check_atlas(atlas)
    image = check_fields(atlas, image_fields, "image_fields")
    psi = check_fields(atlas, psi_fields, "psi_fields")
    areas = [cell_area(c) for c in atlas.charts]
    c1, c2 = _region_means(atlas, image, psi, areas)
    return _energy(atlas, image, psi, areas, c1, c2, mu, nu, lambda1, lambda2)


def _energy(atlas, image, psi, areas, c1, c2, mu, nu, lambda1, lambda2) -> float:
    total = 0.0
    for c, u, p, a in zip(atlas.charts, image, psi, areas, strict=True):
        H = (p > 0).astype(np.float64)
        data = lambda1 * (u - c1) ** 2 * H + lambda2 * (u - c2) ** 2 * (1.0 - H) + nu * H
        total += float(np.sum(a * data))
        if mu:
            total += mu * _boundary_length(H, c)
    return total


def _boundary_length(H: np.ndarray, c) -> float:
    """Length of the boundary of the binary region ``H`` over owned cells (eq. 3 for sharp H).

    Isotropic forward-difference total variation ``sum sqrt(lam) |grad H| hx hy``: exact for
    boundaries along the axes and along the diagonals of the grid.
    """
    E, _, N, _ = operators.neighbours(H, c)
    g = np.sqrt(((E - H) / c.hx) ** 2 + ((N - H) / c.hy) ** 2)
    return float(np.sum((np.sqrt(c.lam) * g)[c.owned])) * c.hx * c.hy


def _checkerboard(shape: tuple[int, int]) -> np.ndarray:
    # scikit-image's 'checkerboard': squares of 5 cells, in cell indices
    yv = np.arange(shape[0], dtype=np.float64)[:, None] * (np.pi / 5)
    xv = np.arange(shape[1], dtype=np.float64) * (np.pi / 5)
    return np.sin(yv) * np.sin(xv)


def chan_vese(
    atlas: ChartAtlas,
    image_fields: list[np.ndarray],
    mu: float = 0.25,
    nu: float = 0.0,
    lambda1: float = 1.0,
    lambda2: float = 1.0,
    tol: float = 1e-3,
    max_num_iter: int = 500,
    dt: float = 0.5,
    init_level_set: str | list[np.ndarray] = "checkerboard",
    rescale: bool | str = True,
    energy_tol: float | None = None,
    energy_window: int = 10,
) -> ModelResult:
    """Chan-Vese segmentation of a surface image on its conformal charts (eq. 15-18).

    Parameters follow :func:`skimage.segmentation.chan_vese`; with one ``lam == 1`` chart of
    unit spacing (:func:`corticonf.grid.flat_atlas`) the iterates are scikit-image's.

    Parameters
    ----------
    atlas : ChartAtlas
        Charts of the surface (flat, disk, sphere or torus).
    image_fields : list of (ny, nx) ndarray
        The intensity ``u0`` on each chart (values outside ``inside`` are ignored).
    mu : float, optional
        Weight of the boundary length (eq. 15's ``nu`` in the paper's notation), in units of
        (rescaled intensity)^2 x surface length: larger gives smoother, rounder regions. With
        ``rescale='std'`` it is a length in mm (see "Units and resolution" above).
    nu : float, optional
        Weight of the area of ``{psi > 0}`` (Getreuer's ``nu``; scikit-image fixes it to 0).
        Negative values reward that area; the energy stays bounded below (by ``nu`` times the
        surface area), so any finite value is allowed. With equal ``lambda1 = lambda2`` the
        boundary sits where ``u = (c1 + c2) / 2 + nu / (2 (c1 - c2))``: ``nu`` shifts the
        threshold (in intensity^2 units; dimensionless with ``rescale='std'``).
    lambda1, lambda2 : float, optional
        Weights of the fit inside (``psi > 0``) and outside.
    tol : float, optional
        Stop when the area-weighted RMS change of ``psi`` over owned cells is ``<= tol``
        (scikit-image's criterion; on a flat chart the plain RMS). Not used when ``energy_tol``
        is given: a per-step change of ``psi`` is small whenever the flow is slow, which on a
        fine grid happens long before the segmentation stops moving.
    max_num_iter : int, optional
        Iteration limit.
    dt : float, optional
        Pseudo-time step of the semi-implicit scheme.
    init_level_set : {'checkerboard', 'image'} or list of (ny, nx) ndarray, optional
        ``'checkerboard'``: ``sin(pi iy / 5) sin(pi ix / 5)`` per chart (scikit-image's);
        ``'image'``: the rescaled intensity minus its surface mean, scaled to amplitude 1
        (a threshold at the mean);
        or one initial level set per chart.
    rescale : {True, 'range', 'std', False}, optional
        ``True`` / ``'range'``: rescale the intensity to [0, 1] over the inside cells first, as
        scikit-image does (``mu`` is then relative to a unit intensity range, which depends on
        the image's two most extreme cells). ``'std'``: standardise it, ``(u - mean) / sd`` with
        the surface (``lam``-weighted) mean and standard deviation; the data terms are then
        dimensionless per unit area, so ``mu`` is a length in the surface's unit (mm on a
        cortex): a boundary of length ``L`` costs as much as misfitting an area ``mu L`` by one
        standard deviation, whatever the mesh or grid resolution. ``False``: use it as given.
    energy_tol : float, optional
        When given, stop (``converged = True``) once the energy changed by at most
        ``energy_tol`` of its current value per iteration on average over the last
        ``energy_window`` iterations: ``|E[k - w] - E[k]| <= w energy_tol |E[k]|``. A window,
        because Getreuer's scheme is not monotone in the sharp energy (a few cells can flip
        back and forth once the flow has settled).
    energy_window : int, optional
        The window ``w`` of ``energy_tol`` (iterations, >= 1).

    Returns
    -------
    ModelResult
        ``fields``: the final level set per chart (the segmentation is ``psi > 0``);
        ``energy``: :func:`chan_vese_energy` of the initial and every iterate;
        ``info``: ``c1``, ``c2`` (region means, in input units), ``rms_change`` history,
        ``criterion`` (``'rms'`` or ``'energy'``), ``relative_energy_change`` (per iteration,
        averaged over the last ``energy_window`` iterations, or fewer if fewer were run),
        ``intensity_shift`` and ``intensity_scale`` (the rescaling, ``u' = (u - shift) / scale``).

    Notes
    -----
    The energy history is that of the segmentation ``psi > 0`` (:func:`chan_vese_energy`).
    scikit-image's ``_cv_energy`` instead evaluates the smoothed-``H`` energy of ``psi``, whose
    data part grows as the scheme shrinks ``|psi|`` towards 0 (no reinitialisation), so it is not
    a useful progress measure.
    """
    atlas = check_atlas(atlas)
    image = check_fields(atlas, image_fields, "image_fields")
    check_nonnegative(mu=mu, lambda1=lambda1, lambda2=lambda2, tol=tol)
    if not np.isfinite(nu):
        raise ValueError(f"nu must be a finite number, got {nu}")
    check_positive(dt=dt)
    max_num_iter = check_iter(max_num_iter)
    if energy_tol is not None:
        check_nonnegative(energy_tol=energy_tol)
    if (
        isinstance(energy_window, bool)
        or not isinstance(energy_window, int | np.integer)
        or energy_window < 1
    ):
        raise ValueError(f"energy_window must be an integer >= 1, got {energy_window!r}")
    if rescale is True:
        rescale = "range"
    if rescale not in (False, "range", "std"):
        raise ValueError(f"rescale must be True, False, 'range' or 'std', got {rescale!r}")
    charts = atlas.charts
    inside_vals = np.concatenate([u[c.inside] for u, c in zip(image, charts, strict=True)])
    if inside_vals.size == 0:
        raise ValueError("the atlas has no inside cells")
    areas = [cell_area(c) for c in charts]
    lo, span = 0.0, 1.0
    if rescale == "range":
        lo = float(inside_vals.min())
        hi = float(inside_vals.max())
        span = hi - lo if hi > lo else 1.0
    elif rescale == "std":
        a_all = sum(float(a.sum()) for a in areas)
        lo = atlas_sum(atlas, image, areas) / a_all
        var = atlas_sum(atlas, [(u - lo) ** 2 for u in image], areas) / a_all
        span = float(np.sqrt(var)) if var > 0 else 1.0
    if rescale:
        image = [(u - lo) / span for u in image]

    if isinstance(init_level_set, str):
        if init_level_set == "checkerboard":
            psi = [_checkerboard(c.shape) for c in charts]
        elif init_level_set == "image":
            mean = atlas_sum(atlas, image, areas) / sum(float(a.sum()) for a in areas)
            # amplitude 1, like scikit-image's presets: the delta width (1) and tol assume it
            amp = max(
                float(np.abs(u - mean)[c.inside].max()) for u, c in zip(image, charts, strict=True)
            )
            psi = [(u - mean) / (amp if amp > 0 else 1.0) for u in image]
        else:
            raise ValueError(
                f"init_level_set must be 'checkerboard', 'image' or a list of arrays, "
                f"got {init_level_set!r}"
            )
    else:
        psi = check_fields(atlas, init_level_set, "init_level_set")
    psi = atlas.exchange(psi)

    # metric weights of the four faces: sqrt(lam) face average over (lam h_d^2)
    sq = [np.sqrt(c.lam) for c in charts]
    face_w = []
    for c, s in zip(charts, sq, strict=True):
        e, w, n, so = operators.neighbours(s, c)
        face_w.append(
            (
                0.5 * (s + e) / (c.lam * c.hx**2),
                0.5 * (s + w) / (c.lam * c.hx**2),
                0.5 * (s + n) / (c.lam * c.hy**2),
                0.5 * (s + so) / (c.lam * c.hy**2),
            )
        )
    total_area = sum(float(a.sum()) for a in areas)

    c1, c2 = _region_means(atlas, image, psi, areas)
    energy = [_energy(atlas, image, psi, areas, c1, c2, mu, nu, lambda1, lambda2)]
    rms = []
    converged = False
    n_iter = 0
    while n_iter < max_num_iter:
        new = []
        for c, u, p, (we, ww, wn, ws) in zip(charts, image, psi, face_w, strict=True):
            E, W, N, S = operators.neighbours(p, c)
            ix, iy = c.hx, c.hy
            xp, xn, x0 = (E - p) / ix, (p - W) / ix, (E - W) / (2 * ix)
            yp, yn, y0 = (N - p) / iy, (p - S) / iy, (N - S) / (2 * iy)
            # scikit-image's eta is in pixel units; keep it so when h == 1
            eta = _ETA / (ix * iy)
            C1 = we / np.sqrt(eta + xp**2 + y0**2)
            C2 = ww / np.sqrt(eta + xn**2 + y0**2)
            C3 = wn / np.sqrt(eta + x0**2 + yp**2)
            C4 = ws / np.sqrt(eta + x0**2 + yn**2)
            K = E * C1 + W * C2 + N * C3 + S * C4
            force = -nu - lambda1 * (u - c1) ** 2 + lambda2 * (u - c2) ** 2
            d = dt * _delta(p)
            q = (p + d * (mu * K + force)) / (1.0 + mu * d * (C1 + C2 + C3 + C4))
            new.append(np.where(c.inside, q, p))
        new = atlas.exchange(new)
        change = np.sqrt(
            atlas_sum(atlas, [(a - b) ** 2 for a, b in zip(new, psi, strict=True)], areas)
            / total_area
        )
        psi = new
        n_iter += 1
        rms.append(float(change))
        c1, c2 = _region_means(atlas, image, psi, areas)
        energy.append(_energy(atlas, image, psi, areas, c1, c2, mu, nu, lambda1, lambda2))
        if energy_tol is None:
            if change <= tol:
                converged = True
                break
        elif n_iter >= energy_window and _relative_change(energy, energy_window) <= energy_tol:
            converged = True
            break
    return ModelResult(
        fields=psi,
        energy=energy,
        n_iter=n_iter,
        converged=converged,
        info={
            "c1": c1 * span + lo,
            "c2": c2 * span + lo,
            "rms_change": rms,
            "criterion": "rms" if energy_tol is None else "energy",
            "relative_energy_change": _relative_change(energy, energy_window),
            "intensity_shift": lo,
            "intensity_scale": span,
        },
    )


def _relative_change(energy: list[float], window: int) -> float:
    """``|E[k - w] - E[k]| / (w |E[k]|)`` over the last ``w <= window`` iterations (0 if none)."""
    w = min(window, len(energy) - 1)
    if w < 1:
        return 0.0
    ref = abs(energy[-1])
    diff = abs(energy[-1 - w] - energy[-1])
    if ref == 0:
        return 0.0 if diff == 0 else float("inf")
    return float(diff / (w * ref))
