"""Global conformal parametrization (Lui, Wang & Chan 2005, section 3.1).

``parametrize`` picks the map from the topology of the (masked) surface: one conformal chart
on the unit disk for disk-type surfaces, a spherical conformal map with two stereographic charts
for closed genus 0 (the default for whole hemispheres), a holomorphic 1-form for genus 1.
"""

from corticonf.conformal.disk import disk_map
from corticonf.conformal.metrics import beltrami_coefficient, distortion
from corticonf.conformal.param import Parametrization, choose_method, parametrize
from corticonf.conformal.sphere import (
    inverse_stereographic,
    sphere_charts,
    sphere_map,
    stereographic,
)
from corticonf.conformal.torus import torus_map

__all__ = [
    "Parametrization",
    "beltrami_coefficient",
    "choose_method",
    "disk_map",
    "distortion",
    "inverse_stereographic",
    "parametrize",
    "sphere_charts",
    "sphere_map",
    "stereographic",
    "torus_map",
]
