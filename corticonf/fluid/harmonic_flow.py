"""The harmonic part of a surface flow (genus ``g >= 1``): its fields and how it evolves.

On a torus or a genus ``g >= 2`` surface the velocity 1-form is ``*d psi + sum_k c_k h_k``
(:mod:`corticonf.fluid.harmonic`): the vorticity sees only ``psi``, and the ``2g``
coefficients ``c`` are state of their own, evolved by the harmonic projection of the Lamb form,
``G dc/dt = R(omega) c + s(omega, psi) + <f, h>``. :class:`HarmonicFlow` holds the fields and
their Gram matrix ``G`` and takes the steps of ``c`` that the default scheme
(:class:`~corticonf.fluid.vorticity.VorticityScheme`) needs: time-centred (Crank-Nicolson:
the Cayley transform of the rotation keeps ``c^T G c``, where forward Euler would multiply the
torus's ``a^2 + b^2`` by ``1 + (m dt)^2`` every step), with or without the energy limiter's
split into an advection and a force sub-step.

On a torus (``du``, ``dv``; ``G = |P| I``) the equation reads
``da/dt = m b + <omega psi_u>/|P| + <f_1>/|P|``,
``db/dt = -m a + <omega psi_v>/|P| + <f_2>/|P|``, ``m = <omega>/|P|``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from corticonf.fluid.fields import central_derivatives
from corticonf.fluid.harmonic import (
    cayley_step,
    force_projection,
    harmonic_fields,
    harmonic_gram,
    harmonic_rates,
)

__all__ = ["HarmonicFlow"]


class HarmonicFlow:
    """The harmonic velocity fields of an atlas and the steps of their coefficients.

    Parameters
    ----------
    atlas : ChartAtlas
        A torus (one periodic chart) or a genus >= 2 ``"cylinders"`` atlas.
    basis : HolomorphicBasis, optional
        Genus >= 2 only (required there): the mesh's harmonic forms
        (:func:`~corticonf.fluid.harmonic.harmonic_fields`).

    Attributes
    ----------
    fields : list
        The ``2g`` harmonic fields (covariant components per chart; the first two ``du``,
        ``dv``).
    gram : (2g, 2g) ndarray
        Their Gram matrix ``G_kl = <h_k, h_l>``.
    """

    def __init__(self, atlas, basis=None) -> None:
        self.atlas = atlas
        self.fields = harmonic_fields(atlas, basis)
        self.gram = harmonic_gram(atlas, self.fields)

    @classmethod
    def with_cone_charts(cls, atlas, basis) -> HarmonicFlow:
        """The harmonic flow of a ``"cylinders"`` atlas with cone charts: the fields of
        :func:`corticonf.fluid.cone_fields.cone_harmonic_fields`, their Gram matrix in the
        atlas's partition of unity."""
        from corticonf.fluid.cone_fields import cone_harmonic_fields

        if basis is None:
            raise ValueError("a genus >= 2 atlas needs basis= (the mesh's holomorphic_basis)")
        flow = cls.__new__(cls)
        flow.atlas = atlas
        flow.fields = cone_harmonic_fields(atlas, basis)
        flow.gram = harmonic_gram(atlas, flow.fields)
        return flow

    def rates(self, omega, psi) -> tuple[np.ndarray, np.ndarray]:
        """``(R, s)`` of ``G dc/dt = R c + s`` for a state (per-chart lists;
        :func:`corticonf.fluid.harmonic.harmonic_rates`)."""
        derivs = [central_derivatives(p, c) for p, c in zip(psi, self.atlas.charts, strict=True)]
        return harmonic_rates(self.atlas, self.fields, omega, derivs)

    def force_rate(self, f) -> np.ndarray:
        """``<f, h_k>`` of a force (contravariant components per chart; None: zero)."""
        if f is None:
            return np.zeros(len(self.fields))
        return force_projection(self.atlas, self.fields, f)

    def coefficients(self, velocity) -> np.ndarray:
        """The harmonic part of a velocity: its projection on the fields (the stream part is
        orthogonal to them), ``G^{-1} <u, h_k>``."""
        return np.linalg.solve(self.gram, force_projection(self.atlas, self.fields, velocity))

    def exchange(self, c, om0, psi0, om1, psi1, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The coefficients after the advection sub-step (energy limiter on): the time-centred
        step of :meth:`time_centred` without the force, its new state the high-order advected
        one (``om1``, ``psi1``), so that it is fixed before the blend and the energy stays a
        quadratic in ``theta``. Returns it and the rotation alone (the source left out)."""
        R0, s0 = self.rates(om0, psi0)
        R1, s1 = self.rates(om1, psi1)
        G, R = self.gram, 0.5 * (R0 + R1)
        return (
            cayley_step(G, R, c, 0.5 * (s0 + s1), dt),
            cayley_step(G, R, c, np.zeros_like(s0), dt),
        )

    def forced(self, c, f, dt: float) -> np.ndarray:
        """The force's sub-step (energy limiter on): ``c + dt G^{-1} <f, h_k>``."""
        return np.asarray(c, dtype=np.float64) + dt * np.linalg.solve(self.gram, self.force_rate(f))

    def time_centred(self, c, om0, psi0, f, dt: float) -> Callable:
        """The coefficients over one step, time-centred: ``R`` and ``s`` the averages of their
        values before (``om0``, ``psi0``) and after the step, the force held. Returns the
        function of the new ``omega``, ``psi`` that gives the new coefficients."""
        R0, s0 = self.rates(om0, psi0)
        fr = self.force_rate(f)

        def update(om1, psi1) -> np.ndarray:
            R1, s1 = self.rates(om1, psi1)
            return cayley_step(self.gram, 0.5 * (R0 + R1), c, 0.5 * (s0 + s1) + fr, dt)

        return update
