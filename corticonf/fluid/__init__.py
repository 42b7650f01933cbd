"""Incompressible flow on surfaces through their conformal charts (paper section 4, eq. 12-14).

:mod:`corticonf.fluid.solver`
    :class:`SurfaceFluid`: state and stepping, the default vorticity-stream function scheme
    (exact in conformal coordinates, Hodge viscosity, harmonic flow on a torus) and the paper's
    five stable-fluid steps (``scheme="paper"``).
:mod:`corticonf.fluid.linear`
    :class:`AtlasLinearSystem`: the Laplacian on the evolved cells of all charts as one system
    (the sphere's ghosts tied by the exchange's weights), factorised once.
:mod:`corticonf.fluid.fields`
    Sampling scalars and tangent vectors at surface points across chart seams, stream-function
    velocity, curl, divergence.
:mod:`corticonf.fluid.particles`
    Passive particles that move on the surface and cross seams.
:mod:`corticonf.fluid.diagnostics`
    Kinetic energy, enstrophy, max surface divergence, CFL number, seam jump; analytic flows.
"""

from corticonf.fluid.diagnostics import (
    cfl_number,
    enstrophy,
    kinetic_energy,
    max_divergence,
    seam_jump,
    sphere_harmonic,
)
from corticonf.fluid.fields import AtlasSampler, curl, divergence, stream_velocity
from corticonf.fluid.linear import AtlasLinearSystem
from corticonf.fluid.particles import Particles
from corticonf.fluid.solver import SCHEMES, SurfaceFluid

__all__ = [
    "SCHEMES",
    "AtlasLinearSystem",
    "AtlasSampler",
    "Particles",
    "SurfaceFluid",
    "cfl_number",
    "curl",
    "divergence",
    "enstrophy",
    "kinetic_energy",
    "max_divergence",
    "seam_jump",
    "sphere_harmonic",
    "stream_velocity",
]
