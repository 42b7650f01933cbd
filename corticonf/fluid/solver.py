"""Incompressible Navier-Stokes on the conformal charts of an atlas (paper section 4, eq. 12-14).

Two schemes, selected by ``scheme``:

``"vorticity"`` (default): exact for incompressible flow on a surface in conformal coordinates
    The state is the vorticity ``omega`` (a scalar) and, on a torus, the harmonic part
    ``a du + b dv`` of the velocity 1-form (the flow through the two cycles). With the stream
    function ``psi``, ``Delta_M psi = (1/lam) L psi = omega`` (eq. 8), the chart velocity is
    ``u^1 = (-psi_v + a)/lam``, ``u^2 = (psi_u + b)/lam``: divergence-free under eq. 7 by
    construction, and at round-off with central differences. One step (``dt``):

    1. departure points by a midpoint (RK2) backtrace in chart coordinates with the velocity
       extrapolated to ``t + dt/2``, ``(3 u^n - u^{n-1})/2`` (the first step after a start: a
       predictor step gives ``u^{n+1}``, then ``(u^n + u^{n+1})/2``); a backtrace that leaves
       the chart continues in the other
       one (:meth:`corticonf.grid.AtlasSampler.backtrace`: one compiled pass with numba, the
       ``fluid`` extra; :func:`scipy.ndimage.map_coordinates` without it, the same points);
    2. ``omega* = omega(x_dep)`` by cubic B-splines (semi-Lagrangian advection of the scalar
       vorticity: no Christoffel symbols are needed, the scalar is transported as is),
       clamped to the range of ``omega`` at the four nodes of the departure cell (``limiter``,
       default on: no new extrema; Fedkiw, Stam & Jensen 2001, appendix B);
       with the **energy limiter** (``energy_limiter``, default on) this read ``omega_H`` is
       blended towards a low-order one, ``omega = omega_L + theta (omega_H - omega_L)``, with
       the largest ``theta`` in ``[0, 1]`` whose kinetic energy is not above the energy before
       the step (class docstring); this is the *advection sub-step*, and at ``nu = 0``
       without a force it is the whole step;
    3. viscosity, Crank-Nicolson (``theta = 1/2``) on the Hodge operator of the vorticity,
       ``(lam - theta dt nu L) omega^{n+1} = lam omega* + (1 - theta) dt nu L omega*
       + dt lam curl f``;
    4. ``L psi = lam omega^{n+1}`` (one Poisson solve, factorised once), then the velocity;
    5. torus: ``d a/dt = <omega u_2> / |P| + <f_1> / |P|``, ``d b/dt = -<omega u_1> / |P| +
       <f_2> / |P|`` (the harmonic projection of the Lamb form ``d_t u + i_u d u = -d(p +
       |u|^2/2) + ...``; ``<g> = int g du dv``, ``u_i = lam u^i`` covariant components),
       time-centred (Crank-Nicolson between the states before and after the step:
       :meth:`SurfaceFluid._harmonic_update`);
    6. particles by Heun's rule with the old and new velocities.

    Sub-steps and the energy limiter: the advection (steps 1-2, with the torus's exchange
    between the vorticity and the harmonic part, step 5 without the force) comes first and is
    the sub-step the energy limiter constrains, whatever ``nu`` and the force; viscosity and
    the force's curl (step 3) act on the limited ``omega*`` after it, and the force's harmonic
    projection ``dt <f_i>/|P|`` is added to ``(a, b)`` after it (with the limiter off, the
    force sits in the Crank-Nicolson update of step 5, as before).

    Viscous operator: the **Hodge** Laplacian, ``d_t omega = nu Delta_M omega``. Why: it is the
    paper's ``(1/lam) nu Delta`` applied to the one scalar that carries the flow, it keeps the
    harmonic flows of a torus (both cycles) steady, as the uniform flows must be, and it needs no
    curvature of the mesh (the deformation operator of Navier-Stokes proper adds
    ``2 nu div(K grad psi)`` with the Gaussian curvature ``K``, which on a cortex is noisy and
    would need the velocity in the vorticity equation). Prediction on a sphere of radius ``R``:
    a ``Y_l^m`` vorticity decays at ``nu l(l+1)/R^2`` (deformation: ``nu (l(l+1) - 2)/R^2``);
    solid-body rotation (``l = 1``) decays at ``2 nu / R^2`` (deformation: steady).

``"paper"``: the paper's five steps as printed (section 4)
    The state is ``w``, the covariant components ``lam u^i`` (so that ``w / lam`` is the chart
    velocity the paper backtraces with). Step 1 ``w1 = w0 + dt f``; step 2
    ``(I - dt nu (1/lam) Delta) w2 = w1`` per component (on the sphere one coupled system, the
    ghosts tied through the chart change); step 3 ``w3(x) = w2(x - dt w2(x)/lam)`` componentwise
    (Euler backtrace, cubic B-splines); step 4 ``Delta phi = div w3`` (Euclidean), ``w4 = w3 -
    (1/lam) grad phi``; step 5 ``x_new = x_old + dt w/lam``. What it drops: the Christoffel
    terms of ``(u . grad_M) u`` in step 3 (components are transported as if the chart were
    flat), the curvature and ``grad lam`` terms of the vector Laplacian in step 2, and the metric
    in step 4 (``div w`` is ``lam div_M u``, so the projection is exact only with
    ``w4 = w3 - grad phi``; the printed ``1/lam`` leaves a divergence wherever ``lam`` varies).
    The printed step 5 reads ``x + w dt``; we move particles with ``w/lam``, the velocity of
    step 3, which is the same where ``lam = 1``.

Boundaries: sphere (two charts, coupled), periodic chart (torus, periodic square; a sheared
torus lattice wraps with its shift, :attr:`corticonf.grid.ChartGrid.shift`, in the differences,
the Laplacian and the sampler), or a single non-periodic chart with a free-slip wall (zero
stream function and vorticity at the wall ghosts). On a torus the harmonic part ``a du + b dv``
is the same on a sheared lattice: ``du`` and ``dv`` are translation-invariant, so they span
the harmonic 1-forms for any lattice, and ``<g> = int g du dv`` runs over the chart, one
fundamental domain of area ``P1 P2``.

Genus ``g >= 2`` (``"cylinders"`` atlases, :mod:`corticonf.grid.cylinders`; default scheme only,
``basis=`` the mesh's :func:`~corticonf.conformal.holomorphic.holomorphic_basis`): the charts
differ by translations across the cuts, so scalars and vector components carry over
unchanged. The linear systems tie the ghost rows across the cuts
(:class:`~corticonf.fluid.linear.AtlasLinearSystem`), backtraces and reads cross the cuts
(:class:`corticonf.grid.cylinder_sampling.CylinderSampler`: cubic Lagrange, two tied ghost
rows), curls exchange covariant components (:meth:`SurfaceFluid._curls`), and the harmonic
part has ``2g`` coefficients: ``du``, ``dv`` and ``2g - 2`` fields from the mesh's harmonic
forms, evolved by the same projected Lamb form with their Gram matrix
(:mod:`corticonf.fluid.harmonic`; on a torus it is step 5 above). Cone points (the zeros of
the form, on the cuts): ``lam`` is the mesh triangle's area ratio, finite in every cell; the
few cells next to a zero see an ``O(1)`` local error of the ghost rows (the tie reads the
neighbour at the vertical crossing), bounded by the energy limiter like any other.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from corticonf.fluid.diagnostics import energy_form, energy_weights
from corticonf.fluid.fields import _central, curl, divergence, stream_velocity
from corticonf.fluid.harmonic import (
    cayley_step,
    force_projection,
    harmonic_fields,
    harmonic_gram,
    harmonic_rates,
)
from corticonf.fluid.linear import AtlasLinearSystem
from corticonf.grid import ChartAtlas, atlas_sampler

__all__ = ["SCHEMES", "SurfaceFluid", "energy_blend"]

#: the selectable schemes (module docstring)
SCHEMES = ("vorticity", "paper")

Vector = tuple[np.ndarray, np.ndarray]
Force = Sequence[Vector] | Callable[[float], Sequence[Vector]] | None


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = value >= 0 if allow_zero else value > 0
    if not (np.isfinite(value) and ok):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {kind} finite number, got {value}")
    return value


def energy_blend(qa: float, qb: float, qc: float) -> float:
    """The largest ``theta`` in ``[0, 1]`` with ``q(theta) = qa + 2 qb theta + qc theta^2 <= 0``
    (the energy limiter's blend, :class:`SurfaceFluid`), given ``q(1) > 0`` and ``qc >= 0``.

    ``q(theta) = E(omega_L + theta (omega_H - omega_L)) - E_old``; ``qa = q(0)``. With
    ``qa <= 0`` the root in ``[0, 1)`` is the larger root of the convex quadratic, computed
    without cancellation; with ``qa > 0`` (even the low-order step raised the energy) 0.
    """
    if not qa <= 0:
        return 0.0
    disc = np.sqrt(max(qb * qb - qa * qc, 0.0))
    if qb >= 0:
        den = qb + disc
        theta = -qa / den if den > 0 else 0.0
    else:
        theta = (-qb + disc) / qc if qc > 0 else 1.0
    return float(min(max(theta, 0.0), 1.0))


class SurfaceFluid:
    """Incompressible flow on a surface given by a :class:`~corticonf.grid.ChartAtlas`.

    Parameters
    ----------
    atlas : ChartAtlas
        Sphere (two charts), torus (one periodic chart, rectangular or sheared lattice) or
        periodic square, or one non-periodic chart (rectangle, disk) with a free-slip wall.
        Or a genus >= 2 ``"cylinders"`` atlas (with ``basis``; default scheme only).
    nu : float
        Kinematic viscosity (surface length^2 per time), ``>= 0``.
    dt : float
        Time step (``> 0``); stable at any CFL number (semi-Lagrangian + implicit viscosity).
    scheme : {"vorticity", "paper"}, optional
        Module docstring; default the exact vorticity-stream function form.
    dye_diffusivity : float, optional
        Diffusivity of the passive dye (default 0: advected only).
    limiter : bool, optional
        Default scheme (default True): clamp each advected vorticity value to the range of
        the vorticity at the four nodes of its departure cell
        (:meth:`corticonf.grid.SamplePoints.scalar` with ``bounds``; the bound of the
        monotone cubic of Fedkiw, Stam & Jensen 2001, "Visual simulation of smoke",
        appendix B). At ``nu = 0`` without a force no step then makes a new extremum of the
        vorticity, so ``max |omega|`` never grows and the energy of the stream-function part
        stays below ``(1/2) |M| max omega_0^2 / mu_1`` (Poincare, ``mu_1`` the first non-zero
        eigenvalue of ``-Delta_M``) at any CFL number. Alone it does not make the energy of
        an unsteady flow monotone (reports/fluid.md, "Stability"); ``energy_limiter`` does.
        False: the plain cubic B-spline read.
    energy_limiter : bool, optional
        Default scheme (default True; the paper's scheme has none): an energy-stable blend of
        a high- and a low-order advection, in the spirit of flux-corrected transport (Boris &
        Book 1973, "Flux-corrected transport. I. SHASTA", J. Comput. Phys. 11, 38-69; Zalesak
        1979, "Fully multidimensional flux-corrected transport algorithms for fluids",
        J. Comput. Phys. 31, 335-362: the high-order solution limited towards a low-order
        one that satisfies the constraint; here the constraint is the energy, a global one,
        so the limiter is one scalar per step). Per step, at the advection sub-step:
        ``omega_H`` = the (clamped cubic, midpoint) advected vorticity; ``E`` =
        :func:`~corticonf.fluid.diagnostics.kinetic_energy`, the energy form
        ``(1/2) int lam |u|^2 dS`` of the velocity that the step would leave (central
        differences of ``psi``, exchanged, the atlas's quadrature;
        :func:`~corticonf.fluid.diagnostics.energy_form`). If ``E(omega_H) <= E_old`` it is
        kept (one Poisson solve, which at ``nu = 0`` without a force is the step's own).
        Otherwise ``omega_L`` = Stam's (1999, "Stable fluids", SIGGRAPH) first-order read of
        the same field: bilinear interpolation at Euler departure points ``x - dt u^n``
        (monotone and dissipative), and ``omega = omega_L + theta (omega_H - omega_L)``.
        ``psi`` and ``u`` are linear in ``omega`` (``psi = psi_L + theta psi_d``: one more
        Poisson solve with the factorisation already there), so
        ``E(theta) - E_old = qa + 2 qb theta + qc theta^2`` with ``qc >= 0``, and ``theta``
        is its larger root, exact (:func:`energy_blend`): the step's energy is then
        ``E_old`` to round-off. If even ``theta = 0`` raises the energy (``qa > 0``),
        the bilinear read at the step's own midpoint departure points is tried as the
        low-order field instead (one more Poisson solve; :attr:`energy_midpoint_steps`,
        :attr:`energy_low_order`), kept if its energy is lower: the Euler read raised the
        energy on the sample cortex at CFL ~8 and on a ring torus past CFL 80, the midpoint
        read is less dissipative elsewhere (smaller ``theta``). If it too raises the energy
        (the step is infeasible: :attr:`energy_infeasible`, :attr:`energy_infeasible_steps`;
        ``theta = 0``), the fallback takes the fraction ``s`` of that low-order step from the
        state before it, the largest ``s`` in ``[0, 1]`` with ``E <= E_old``
        (:meth:`_energy_fallback`, :attr:`energy_fraction`; on a torus the harmonic part's
        rotation, which keeps ``a^2 + b^2``, is taken whole and its exchange source scaled
        by ``s``): ``E(s)`` is again a quadratic, with ``E(0) = E_old``, so every step keeps
        the energy (measured on the ring torus at CFL 84 and 120, where both low-order reads
        raised the stream energy itself in 3 of 60 steps). :attr:`energy_theta` is the last
        step's ``theta`` (``corticonf fluid`` writes it, the flag and ``s`` per step in its
        TSV). The blend of two reads that each
        lie within the old range keeps the cubic limiter's bound (no new extrema). On a torus
        ``E = E_stream + (1/2) |P| (a^2 + b^2)``: the two parts are orthogonal in the energy
        form (discretely too: a central difference sums to zero over a period), and the
        vorticity exchanges energy with ``(a, b)`` (step 5, where ``lam`` varies). The
        harmonic part's sub-step is taken first, time-centred with ``omega_H`` as the new
        state (so it does not depend on ``theta``), and the blend constrains the total, i.e.
        the stream part gets the budget ``E_old - (1/2) |P| (a_new^2 + b_new^2)``. False:
        ``omega_H`` always (the scheme before; its energy drifts by ``O(h^2)`` of either sign
        on unsteady flows, reports/fluid.md "Stability").

    basis : HolomorphicBasis, optional
        Genus >= 2 only (required there): the mesh's harmonic forms
        (:func:`~corticonf.conformal.holomorphic.holomorphic_basis` of the mesh the
        ``"cylinders"`` atlas was cut from), for the ``2g`` harmonic velocity fields.

    Notes
    -----
    The linear systems are assembled and factorised on first use and reused every step
    (:class:`~corticonf.fluid.linear.AtlasLinearSystem`). Fields are lists with one (ny, nx)
    array per chart; velocities are pairs of contravariant (coordinate-basis) components.
    """

    def __init__(
        self,
        atlas: ChartAtlas,
        nu: float,
        dt: float,
        scheme: str = "vorticity",
        dye_diffusivity: float = 0.0,
        limiter: bool = True,
        energy_limiter: bool = True,
        basis=None,
    ) -> None:
        if not isinstance(atlas, ChartAtlas):
            raise ValueError(
                f"atlas must be a corticonf.grid.ChartAtlas, got {type(atlas).__name__}"
            )
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if atlas.kind == "cylinders" and scheme == "paper":
            raise ValueError(
                "the paper's scheme (covariant components, one coupled vector system) runs on "
                "sphere, torus and single-chart atlases; on a genus >= 2 'cylinders' atlas use "
                "scheme='vorticity'"
            )
        if atlas.kind == "cylinders" and basis is None:
            raise ValueError(
                "a genus >= 2 'cylinders' atlas needs basis= (the mesh's holomorphic_basis): "
                "the velocity's 2g harmonic fields come from its harmonic forms "
                "(corticonf.fluid.harmonic)"
            )
        self.nu = _positive("nu", nu, allow_zero=True)
        self.dt = _positive("dt", dt)
        self.dye_diffusivity = _positive("dye_diffusivity", dye_diffusivity, allow_zero=True)
        self.atlas = atlas
        self.scheme = scheme
        if not isinstance(limiter, (bool, np.bool_)):
            raise ValueError(f"limiter must be True or False, got {limiter!r}")
        self.limiter = bool(limiter)
        if not isinstance(energy_limiter, (bool, np.bool_)):
            raise ValueError(f"energy_limiter must be True or False, got {energy_limiter!r}")
        self.energy_limiter = bool(energy_limiter) and scheme == "vorticity"
        #: blend factor of the last step's advection (1: the high-order read kept; NaN: no
        #: energy limiter, e.g. the paper's scheme); :meth:`_energy_limit`
        self.energy_theta = np.nan
        #: whether the last step's low-order advection (theta = 0) still raised the energy
        self.energy_infeasible = False
        #: the energy limiter's fallback fraction of the last step (1 unless infeasible:
        #: :meth:`_energy_fallback`)
        self.energy_fraction = np.nan
        #: steps blended (theta < 1) and steps flagged infeasible since the start
        self.energy_limited_steps = 0
        self.energy_infeasible_steps = 0
        #: the low-order read of the last blended step ("euler" or "midpoint") and the steps
        #: in which the Euler read raised the energy, so that the midpoint read was tried
        self.energy_low_order = ""
        self.energy_midpoint_steps = 0
        self._energy_cache: tuple | None = None
        # the samplers first: they refuse the atlases whose seams the fluid cannot cross
        self.sampler = atlas_sampler(atlas, order=3)
        self.linear_sampler = atlas_sampler(atlas, order=1)
        self.system = AtlasLinearSystem(atlas)
        #: the weights of the energy form (diagnostics.energy_weights), kept
        self.energy_weights = energy_weights(atlas)
        #: whether the velocity has a harmonic part (torus, periodic square, genus >= 2)
        self.torus = (
            len(atlas.charts) == 1 and atlas.charts[0].periodic
        ) or atlas.kind == "cylinders"
        #: the harmonic 1-forms (corticonf.fluid.harmonic.harmonic_fields; torus: du, dv),
        #: their Gram matrix; the state's harmonic part is sum_k harmonic[k] h_k
        self.harmonic_fields = harmonic_fields(atlas, basis) if self.torus else []
        self.harmonic_gram = (
            harmonic_gram(atlas, self.harmonic_fields) if self.torus else np.zeros((0, 0))
        )
        self.t = 0.0
        self.n_steps = 0
        self.harmonic = np.zeros(len(self.harmonic_fields) if self.torus else 2)
        zeros = [np.zeros(c.shape) for c in atlas.charts]
        self.omega = [z.copy() for z in zeros]
        self.psi = [z.copy() for z in zeros]
        self.velocity: list[Vector] = [(z.copy(), z.copy()) for z in zeros]
        self._previous_velocity: list[Vector] | None = None
        self.w: list[Vector] = [(z.copy(), z.copy()) for z in zeros]  # paper: covariant state
        self.dye: list[np.ndarray] | None = None
        #: optional tangent field added to the flow for the dye only (a settling velocity)
        self.dye_drift: list[Vector] | None = None
        self.particles = None
        self._deps_points = None
        # evolved-cell coordinates, per chart
        self._cells = []
        for c, f in zip(atlas.charts, self.system.flat, strict=True):
            U, V = c.centres()
            self._cells.append((U.ravel()[f], V.ravel()[f]))
        self._cells_flat = (
            np.concatenate([np.full(U.shape, k, np.int64) for k, (U, _) in enumerate(self._cells)]),
            np.concatenate([U for U, _ in self._cells]),
            np.concatenate([V for _, V in self._cells]),
        )

    # ------------------------------------------------------------------ set-up

    def _fields(self, fields, name: str) -> list[np.ndarray]:
        if isinstance(fields, np.ndarray) and fields.ndim == 2 and len(self.atlas.charts) == 1:
            fields = [fields]
        if len(fields) != len(self.atlas.charts):
            raise ValueError(f"{name} needs one field per chart ({len(self.atlas.charts)})")
        out = []
        for f, c in zip(fields, self.atlas.charts, strict=True):
            f = np.asarray(f, dtype=np.float64)
            if f.shape != c.shape:
                raise ValueError(f"{name} for chart {c.name!r} has shape {f.shape}, not {c.shape}")
            if not np.isfinite(f[c.inside]).all():
                raise ValueError(f"{name} has NaN or infinite values inside chart {c.name!r}")
            out.append(f)
        return out

    def _vectors(self, fields, name: str) -> list[Vector]:
        if len(self.atlas.charts) == 1 and len(fields) == 2 and np.ndim(fields[0]) == 2:
            fields = [fields]
        if len(fields) != len(self.atlas.charts):
            raise ValueError(f"{name} needs one (X^1, X^2) pair per chart")
        out = []
        for k, X in enumerate(fields):
            if len(X) != 2:
                raise ValueError(f"{name}[{k}] must be a pair (X^1, X^2)")
            c = self.atlas.charts[k]
            pair = []
            for comp in X:
                a = np.asarray(comp, dtype=np.float64)
                if a.shape != c.shape:
                    raise ValueError(f"{name}[{k}] components must have shape {c.shape}")
                if not np.isfinite(a[c.inside]).all():
                    raise ValueError(f"{name}[{k}] has NaN or infinite values inside")
                pair.append(a)
            out.append((pair[0], pair[1]))
        return out

    def set_vorticity(self, omega, harmonic=None) -> None:
        """Start from a vorticity field (one per chart) and, on a torus, the harmonic part
        ``(a, b)`` of the velocity 1-form ``a du + b dv`` (chart velocity ``(a, b)/lam``); on
        genus ``g >= 2`` the ``2g`` coefficients of :attr:`harmonic_fields` (the first two
        are ``du``, ``dv``)."""
        omega = self._fields(omega, "omega")
        size = len(self.harmonic_fields) if self.torus else 2
        harmonic = np.zeros(size) if harmonic is None else np.asarray(harmonic, dtype=float)
        if not self.torus and np.any(harmonic != 0):
            raise ValueError("a harmonic velocity exists on a torus (or genus >= 2) only")
        if harmonic.shape != (size,) or not np.isfinite(harmonic).all():
            raise ValueError(f"harmonic must be {size} finite numbers, got {harmonic.tolist()}")
        self.harmonic = harmonic.copy()
        x = self.system.gather(omega)
        self._set_from_unknowns(x)
        if self.scheme == "paper":
            self.w = [
                (c.lam * u1, c.lam * u2)
                for (u1, u2), c in zip(self.velocity, self.atlas.charts, strict=True)
            ]
        self._previous_velocity = None

    def set_velocity(self, velocity) -> None:
        """Start from a tangent velocity (contravariant components per chart). The default
        scheme keeps its vorticity (and, on a torus, its harmonic part); the paper's scheme keeps
        the field as given (projected on its first step)."""
        velocity = self._vectors(velocity, "velocity")
        velocity = self.atlas.exchange_vectors(velocity)
        if self.scheme == "paper":
            self.w = [
                (c.lam * a, c.lam * b)
                for (a, b), c in zip(velocity, self.atlas.charts, strict=True)
            ]
            self.velocity = [(a.copy(), b.copy()) for a, b in velocity]
            self.omega = [
                curl(a, b, c) for (a, b), c in zip(velocity, self.atlas.charts, strict=True)
            ]
            return
        omega = self._curls(velocity)
        h = None
        if self.torus:
            # the harmonic part: the velocity's projection on the harmonic forms (the
            # stream part is orthogonal to them)
            proj = force_projection(self.atlas, self.harmonic_fields, velocity)
            h = np.linalg.solve(self.harmonic_gram, proj)
        self.set_vorticity(omega, h)

    def set_dye(self, dye, drift=None) -> None:
        """Passive dye (one scalar field per chart), advected with the flow.

        ``drift`` (a tangent field, contravariant components per chart), optional: a velocity
        of the dye relative to the fluid, e.g. the settling of snow down the surface; the dye
        then moves with ``u + drift`` (not divergence-free: it gathers where the drift
        converges, as falling snow does in valleys)."""
        self.dye = self.atlas.exchange(self._fields(dye, "dye"))
        self.dye_drift = (
            None if drift is None else self.atlas.exchange_vectors(self._vectors(drift, "drift"))
        )

    def _dye_departures(self, vel_mid, deps, midpoint=True):
        if self.dye_drift is None:
            return deps
        moved = [(a + da, b + db) for (a, b), (da, db) in zip(vel_mid, self.dye_drift, strict=True)]
        return self._departures(moved, midpoint=midpoint)

    def add_particles(self, chart, u, v):
        """Seed passive particles at ``(chart, u, v)`` (:class:`~corticonf.fluid.Particles`);
        they move with every :meth:`step`. Returns the particle set."""
        from corticonf.fluid.particles import Particles

        self.particles = Particles(self.linear_sampler, chart, u, v)
        return self.particles

    # ------------------------------------------------------------------ internals

    def _set_from_unknowns(
        self, x: np.ndarray, harmonic_update=None, psi: np.ndarray | None = None
    ) -> None:
        """State from the vorticity unknowns ``x``: ``omega``, ``psi`` (one Poisson solve,
        unless its solution ``psi`` (unknowns) is given), the velocity.
        ``harmonic_update(omega, psi)``, optional (a torus step): called between the Poisson
        solve and the velocity, it sets the new harmonic part."""
        sys_ = self.system
        self.omega = sys_.scatter(x)
        if psi is None:
            psi = sys_.poisson(sys_.lam * x)
        self.psi = sys_.scatter(psi)
        if harmonic_update is not None:
            harmonic_update(self.omega, self.psi)
        self.velocity = self._velocities(self.psi, self.harmonic)

    def _curls(self, fields: list[Vector]) -> list[np.ndarray]:
        """Scalar curl of a tangent field per chart (:func:`~corticonf.fluid.fields.curl`).
        On a genus >= 2 atlas the covariant components ``lam X`` are what crosses a cut
        unchanged (the charts differ by translations), so they are exchanged into the ghost
        rows before the differences: a chart's ``lam`` in its ghost rows is a copy of the
        row next to it (:mod:`corticonf.grid.cylinders`), not the surface's ``lam`` there."""
        charts = self.atlas.charts
        if self.atlas.kind != "cylinders":
            return [curl(a, b, c) for (a, b), c in zip(fields, charts, strict=True)]
        cov = self.atlas.exchange_vectors(
            [(c.lam * a, c.lam * b) for (a, b), c in zip(fields, charts, strict=True)]
        )
        out = []
        for (w1, w2), c in zip(cov, charts, strict=True):
            d2u, _ = _central(w2, c)
            _, d1v = _central(w1, c)
            out.append((d2u - d1v) / c.lam)
        return out

    def _force(self, force: Force, t: float) -> list[Vector] | None:
        if force is None:
            return None
        f = force(t) if callable(force) else force
        return self.atlas.exchange_vectors(self._vectors(f, "force"))

    def _departures(self, vel_mid: list[Vector], midpoint: bool = True):
        """Departure points ``(k, u, v)`` of every evolved cell (all charts, in unknown order)."""
        dt = self.dt
        kk, U, V = self._cells_flat
        u1 = self.system.gather([v[0] for v in vel_mid])
        u2 = self.system.gather([v[1] for v in vel_mid])
        # one set of departure points for all charts (cells of chart k start in chart k)
        if midpoint:
            ls = self.linear_sampler
            c1 = ls.prepare([v[0] for v in vel_mid])
            c2 = ls.prepare([v[1] for v in vel_mid])
            du, dv = ls.backtrace(kk, U, V, u1, u2, c1, c2, dt)
            return (kk, du, dv)
        return (kk, U - dt * u1, V - dt * u2)

    def _points(self, deps):
        """Cubic weights at departure points, built once per set of points (omega, dye)."""
        if self._deps_points is None or self._deps_points[0] is not deps:
            self._deps_points = (deps, self.sampler.at(*deps))
        return self._deps_points[1]

    def _advect(self, fields: list[np.ndarray], deps, limit: bool = False) -> np.ndarray:
        coeffs = self.sampler.prepare(fields)
        bounds = self.sampler.prepare(fields, prefilter=False) if limit else None
        return self._points(deps).scalar(coeffs, bounds=bounds)

    # ------------------------------------------------------------------ stepping

    def step(self, force: Force = None) -> None:
        """Advance one time step ``dt`` (module docstring: the chosen scheme's steps).

        Parameters
        ----------
        force : list of (f^1, f^2) per chart, or callable ``force(t)`` returning one, optional
            Body force per unit mass as a tangent field (contravariant components), held over
            the step (evaluated at the start).
        """
        f = self._force(force, self.t)
        old_velocity = self.velocity
        if self.scheme == "paper":
            self._step_paper(f)
        else:
            self._step_vorticity(f)
        if self.particles is not None:
            self.particles.advance(old_velocity, self.velocity, self.dt)
        self._previous_velocity = old_velocity
        self.t += self.dt
        self.n_steps += 1

    def _step_vorticity(self, f: list[Vector] | None) -> None:
        vel = self.velocity
        if self._previous_velocity is not None:
            # u^{n+1/2} ~ (3 u^n - u^{n-1}) / 2
            vel_mid = [
                (1.5 * a - 0.5 * pa, 1.5 * b - 0.5 * pb)
                for (a, b), (pa, pb) in zip(vel, self._previous_velocity, strict=True)
            ]
        else:
            # the first step after a start has no u^{n-1}: a predictor step with u^n gives
            # u^{n+1}, and u^{n+1/2} ~ (u^n + u^{n+1}) / 2, so that this step is second order
            # as the later ones are (with u^n alone its energy error was O(dt^2): +0.4 % for
            # an unsteady flow at CFL 3, more than the next 19 steps together)
            saved = (self.omega, self.psi, self.velocity, self.harmonic)
            self._vorticity_update(vel, f, dye=False, energy=False)
            vel_mid = [
                (0.5 * (a + pa), 0.5 * (b + pb))
                for (a, b), (pa, pb) in zip(vel, self.velocity, strict=True)
            ]
            self.omega, self.psi, self.velocity, self.harmonic = saved
        self._vorticity_update(vel_mid, f)

    def _vorticity_update(
        self, vel_mid: list[Vector], f, dye: bool = True, energy: bool = True
    ) -> None:
        """Steps 1-5 of the default scheme (module docstring) with the midpoint velocity
        ``vel_mid`` of the backtrace; replaces the state (``omega``, ``psi``, ``velocity``, the
        harmonic part and, with ``dye``, the dye) by that at ``t + dt``. ``energy``: apply the
        energy limiter (when on; not in the first step's predictor, whose state only gives the
        midpoint velocity)."""
        sys_, dt, nu = self.system, self.dt, self.nu
        deps = self._departures(vel_mid)
        om_star = self._advect(self.omega, deps, limit=self.limiter)
        limited = self.energy_limiter and energy
        if limited:
            om_star, psi_star, vel_star, h_adv = self._energy_limit(om_star, deps)
        if limited and nu == 0 and f is None:
            # the advection sub-step is the whole step: its state (psi and velocity of the
            # blend, no further solve) is the new one, with exactly the energy checked
            self.omega = sys_.scatter(om_star)
            self.psi = sys_.scatter(psi_star)
            self.harmonic = h_adv
            self.velocity = vel_star
        else:
            rhs = sys_.lam * om_star
            theta = 0.5
            if nu > 0:
                rhs = rhs + (1 - theta) * dt * nu * (sys_.L @ om_star)
            if f is not None:
                src = self._curls(f)
                rhs = rhs + dt * sys_.lam * sys_.gather(src)
            x = sys_.helmholtz(theta * dt * nu, rhs)
            update = None
            if self.torus and limited:
                update = self._harmonic_force(h_adv, f)
            elif self.torus:
                update = self._harmonic_update(self.omega, self.psi, f)
            psi = None
            if limited and f is None and nu > 0:
                # the viscous sub-step's psi without a Poisson solve: Crank-Nicolson is a
                # function of Delta_M = (1/lam) L, so it commutes with Delta_M^{-1}; the same
                # Helmholtz solve applied to psi* (the constant that the Poisson solve removes
                # from omega is kept by it: the same psi up to a constant)
                rp = sys_.lam * psi_star + (1 - theta) * dt * nu * (sys_.L @ psi_star)
                psi = sys_.helmholtz(theta * dt * nu, rp)
            self._set_from_unknowns(x, update, psi=psi)
        if dye and self.dye is not None:
            d = self._advect(self.dye, self._dye_departures(vel_mid, deps))
            if self.dye_diffusivity > 0:
                d = sys_.helmholtz(dt * self.dye_diffusivity, sys_.lam * d)
            self.dye = sys_.scatter(d)

    # ------------------------------------------------------------------ energy limiter

    def _velocities(self, psi: list[np.ndarray], harmonic) -> list[Vector]:
        """Chart velocities of a stream function (one field per chart) and a harmonic part,
        exchanged through the seam: :meth:`_set_from_unknowns`'s velocity."""
        charts = self.atlas.charts
        if len(self.harmonic_fields) == 2 and len(charts) == 1:
            # du, dv: constants (torus)
            vel = [stream_velocity(psi[0], charts[0], (harmonic[0], harmonic[1]))]
        else:
            vel = [stream_velocity(p, c) for p, c in zip(psi, charts, strict=True)]
            for k, hk in enumerate(self.harmonic_fields):
                if harmonic[k] != 0:
                    vel = [
                        (a + harmonic[k] * h1 / c.lam, b + harmonic[k] * h2 / c.lam)
                        for (a, b), (h1, h2), c in zip(vel, hk, charts, strict=True)
                    ]
        return self.atlas.exchange_vectors(vel)

    def _energy(self, a: list[Vector], b: list[Vector] | None = None) -> float:
        """The energy form ``(1/2) int_M <a, b> dS`` of two velocities
        (:func:`corticonf.fluid.diagnostics.energy_form`: ``kinetic_energy`` is ``a = b``)."""
        return energy_form(self.atlas, a, a if b is None else b, self.energy_weights)

    def _energy_now(self) -> float:
        """``kinetic_energy`` of the current state (kept for the state it was computed on)."""
        cache = self._energy_cache
        if cache is None or cache[0] is not self.velocity:
            self._energy_cache = (self.velocity, self._energy(self.velocity))
        return self._energy_cache[1]

    def _energy_limit(self, x_high: np.ndarray, deps):
        """The energy limiter of the advection sub-step (``energy_limiter``; class docstring).

        ``x_high`` is the high-order advected vorticity (unknowns), read at the midpoint
        departure points ``deps`` (used by the second low-order candidate). Returns the limited
        vorticity and its stream function (unknowns), its velocity (per chart, exchanged) and
        the harmonic part after the sub-step; sets :attr:`energy_theta`,
        :attr:`energy_infeasible` and the step counters.
        """
        sys_ = self.system
        e_old = self._energy_now()
        psi_h = sys_.poisson(sys_.lam * x_high)
        psi_hf = sys_.scatter(psi_h)
        h = self.harmonic
        h_rot = h
        if self.torus:
            om_hf = sys_.scatter(x_high)
            h, h_rot = self._harmonic_exchange(self.omega, self.psi, om_hf, psi_hf)
        vel_h = self._velocities(psi_hf, h)
        e_high = self._energy(vel_h)
        self.energy_infeasible = False
        self.energy_fraction = 1.0
        if e_high <= e_old:
            self.energy_theta = 1.0
            self._energy_cache = (vel_h, e_high)
            return x_high, psi_h, vel_h, h
        # low order: bilinear read at Euler (first-order) departure points with u^n (Stam 1999)
        ls = self.linear_sampler
        raw = ls.prepare(self.omega)
        euler = ls.at(*self._departures(self.velocity, midpoint=False))
        x_low, psi_l, vel_l, qa = self._low_order(euler, raw, h, e_old)
        self.energy_low_order = "euler"
        if qa > 0:
            # it raised the energy (far past CFL 5 on a curved surface): the bilinear read at
            # the step's own midpoint departure points, kept if its energy is lower
            second = self._low_order(ls.at(*deps), raw, h, e_old)
            self.energy_midpoint_steps += 1
            if second[3] < qa:
                x_low, psi_l, vel_l, qa = second
                self.energy_low_order = "midpoint"
        vel_d = [(a - c, b - d) for (a, b), (c, d) in zip(vel_h, vel_l, strict=True)]
        # E(theta) - E_old = qa + 2 qb theta + qc theta^2 (psi, u linear in omega)
        qb = self._energy(vel_l, vel_d)
        qc = self._energy(vel_d)
        theta = energy_blend(qa, qb, qc)
        self.energy_theta = theta
        self.energy_limited_steps += 1
        if qa > 0:
            self.energy_infeasible = True
            self.energy_infeasible_steps += 1
            return self._energy_fallback(x_low, psi_l, h, h_rot, e_old)
        x = x_low + theta * (x_high - x_low)
        psi = psi_l + theta * (psi_h - psi_l)
        vel = [(a + theta * c, b + theta * d) for (a, b), (c, d) in zip(vel_l, vel_d, strict=True)]
        return x, psi, vel, h

    def _energy_fallback(self, x_low, psi_low, h, h_rot, e_old):
        """The energy limiter's fallback for an infeasible step (even the low-order state
        ``S_L = (omega_L, h)`` has ``E(S_L) > E_old``; class docstring): the fraction ``s`` of
        the low-order step, ``omega = omega^n + s (omega_L - omega^n)`` (same for ``psi``),
        ``h = h_rot + s (h - h_rot)`` on a torus (``h_rot`` the Cayley rotation of
        ``h^n`` alone, which keeps ``a^2 + b^2``; only the exchange's source is scaled), with
        the largest ``s`` in ``[0, 1]`` keeping ``E <= E_old``. The velocity is linear in
        ``(psi, h)``, so ``E(s) - E_old = qa + 2 qb s + qc s^2`` with ``qa = E(S(0)) - E_old
        = 0`` (to round-off: the stream and harmonic energies are orthogonal and the rotation
        keeps the harmonic one) and ``qc >= 0``: ``s = -2 qb / qc`` if the step's first
        variation ``qb`` lowers the energy, else ``s = 0`` (the state stays, up to the energy-
        neutral rotation of ``h``). No solve; sets :attr:`energy_fraction`. Returns as
        :meth:`_energy_limit`."""
        sys_ = self.system
        x_old = sys_.gather(self.omega)
        psi_old = sys_.gather(self.psi)
        h_rot = np.asarray(h_rot, dtype=np.float64)
        dh = np.asarray(h, dtype=np.float64) - h_rot
        vel0 = self._velocities(self.psi, h_rot)
        vel1 = self._velocities(sys_.scatter(psi_low - psi_old), dh)
        qa = min(self._energy(vel0) - e_old, 0.0)
        s = energy_blend(qa, self._energy(vel0, vel1), self._energy(vel1))
        self.energy_fraction = s
        x = x_old + s * (x_low - x_old)
        psi = psi_old + s * (psi_low - psi_old)
        vel = [(a + s * c, b + s * d) for (a, b), (c, d) in zip(vel0, vel1, strict=True)]
        return x, psi, vel, h_rot + s * dh

    def _low_order(self, points, raw, h, e_old):
        """A low-order candidate of the energy limiter: the bilinear read of the vorticity
        (``raw``, prepared by the linear sampler) at ``points``, its stream function
        (unknowns), its velocity with the harmonic part ``h``, and ``E - E_old``."""
        sys_ = self.system
        x = points.scalar(raw)
        psi = sys_.poisson(sys_.lam * x)
        vel = self._velocities(sys_.scatter(psi), h)
        return x, psi, vel, self._energy(vel) - e_old

    def _rates(self, omega, psi):
        """``(R, s)`` of the harmonic part's equation ``G dc/dt = R c + s`` for a state
        (per-chart lists; :func:`corticonf.fluid.harmonic.harmonic_rates`)."""
        derivs = [_central(p, c) for p, c in zip(psi, self.atlas.charts, strict=True)]
        return harmonic_rates(self.atlas, self.harmonic_fields, omega, derivs)

    def _force_rate(self, f) -> np.ndarray:
        if f is None:
            return np.zeros(len(self.harmonic_fields))
        return force_projection(self.atlas, self.harmonic_fields, f)

    def _harmonic_exchange(self, om0, psi0, om1, psi1) -> np.ndarray:
        """The harmonic part after the advection sub-step (energy limiter on): the
        time-centred update of :meth:`_harmonic_update` without the force, its new state
        the high-order advected one (``om1``, ``psi1``), so that it is fixed before the blend
        and the energy stays a quadratic in ``theta``. Returns it and the rotation alone
        (the source left out), per-chart lists in."""
        R0, s0 = self._rates(om0, psi0)
        R1, s1 = self._rates(om1, psi1)
        G, R = self.harmonic_gram, 0.5 * (R0 + R1)
        return (
            cayley_step(G, R, self.harmonic, 0.5 * (s0 + s1), self.dt),
            cayley_step(G, R, self.harmonic, np.zeros_like(s0), self.dt),
        )

    def _harmonic_force(self, h: np.ndarray, f):
        """The force's sub-step of the harmonic part (energy limiter on):
        ``c += dt G^{-1} <f, h_k>`` after the advection sub-step's ``h``; the callable for
        :meth:`_set_from_unknowns`."""
        out = np.asarray(h, dtype=np.float64) + self.dt * np.linalg.solve(
            self.harmonic_gram, self._force_rate(f)
        )

        def update(om1, psi1):
            self.harmonic = out

        return update

    def _harmonic_update(self, om0, psi0, f):
        """The harmonic part over one step, time-centred (step 5 of the module docstring;
        :mod:`corticonf.fluid.harmonic`): ``G dc/dt = R(omega) c + s(omega, psi) + <f, h>``
        with ``R`` and ``s`` the averages of their values before and after the step
        (Crank-Nicolson: the Cayley transform of the rotation keeps ``c^T G c``; forward
        Euler multiplies the torus's ``a^2 + b^2`` by ``1 + (m dt)^2`` every step, which at
        large ``dt`` grew without bound: +2e11 in 30 steps at CFL 120, reports/fluid.md
        "Stability"). On a torus (``du``, ``dv``; ``G = |P| I``) it reads
        ``da/dt = m b + <omega psi_u>/|P| + <f_1>/|P|``,
        ``db/dt = -m a + <omega psi_v>/|P| + <f_2>/|P|``, ``m = <omega>/|P|``. Returns the
        callable that :meth:`_set_from_unknowns` calls with the new ``omega``, ``psi``."""
        R0, s0 = self._rates(om0, psi0)
        fr = self._force_rate(f)

        def update(om1, psi1):
            R1, s1 = self._rates(om1, psi1)
            self.harmonic = cayley_step(
                self.harmonic_gram, 0.5 * (R0 + R1), self.harmonic, 0.5 * (s0 + s1) + fr, self.dt
            )

        return update

    def _step_paper(self, f: list[Vector] | None) -> None:
        sys_, dt, nu, charts = self.system, self.dt, self.nu, self.atlas.charts
        # step 1: force
        w1 = [
            (a + dt * c.lam * fa, b + dt * c.lam * fb) if f is not None else (a, b)
            for (a, b), c, (fa, fb) in zip(
                self.w, charts, f if f is not None else [(0, 0)] * len(charts), strict=True
            )
        ]
        # step 2: (I - dt nu/lam Delta) w2 = w1, both components, one system
        g1 = sys_.gather([a for a, _ in w1])
        g2 = sys_.gather([b for _, b in w1])
        x1, x2 = sys_.vector_helmholtz(dt * nu, sys_.lam * g1, sys_.lam * g2)
        w2 = sys_.scatter_vector(np.concatenate([x1, x2]))
        # step 3: w3(x) = w2(x - dt w2(x)/lam), componentwise (covariant through the seam)
        vel2 = [(a / c.lam, b / c.lam) for (a, b), c in zip(w2, charts, strict=True)]
        deps = self._departures(vel2, midpoint=False)
        c1 = self.sampler.prepare([a for a, _ in w2])
        c2 = self.sampler.prepare([b for _, b in w2])
        y1, y2 = self._points(deps).vector(c1, c2, covariant=True)
        w3 = sys_.scatter_vector(np.concatenate([y1, y2]))
        # step 4: Delta phi = div w3 (Euclidean), w4 = w3 - (1/lam) grad phi
        div = [
            divergence(a / c.lam, b / c.lam, c) * c.lam
            for (a, b), c in zip(w3, charts, strict=True)
        ]
        phi = sys_.scatter(sys_.poisson(sys_.gather(div), mean_weight=np.ones(sys_.n)))
        w4 = []
        for (a, b), p, c in zip(w3, phi, charts, strict=True):
            pu, pv = stream_velocity(p, c)  # (-p_v, p_u)/lam
            w4.append((a - pv, b + pu))  # a - p_u/lam, b - p_v/lam
        z1 = sys_.gather([a for a, _ in w4])
        z2 = sys_.gather([b for _, b in w4])
        self.w = sys_.scatter_vector(np.concatenate([z1, z2]))
        self.velocity = [(a / c.lam, b / c.lam) for (a, b), c in zip(self.w, charts, strict=True)]
        self.omega = [curl(a, b, c) for (a, b), c in zip(self.velocity, charts, strict=True)]
        if self.dye is not None:
            d = self._advect(self.dye, self._dye_departures(vel2, deps, midpoint=False))
            self.dye = sys_.scatter(d)
