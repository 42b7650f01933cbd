"""The parameters of the model stages on the charts: inpaint (CDD), denoise (ROF) and sulci."""

from __future__ import annotations

from corticonf.pipeline.parameters.declaration import Parameter

_CV = "corticonf.models.surface:CHAN_VESE_DEFAULTS"

#: the parameters of the model stages on the charts: inpaint (CDD), denoise (ROF) and sulci
MODELS: tuple[Parameter, ...] = (
    Parameter(
        "inpaint",
        "--p",
        1.0,
        "1",
        "exponent of g(s) = s^p",
        config="inpaint.p",
        library="corticonf.models:cdd(p)",
    ),
    Parameter(
        "inpaint",
        "--dt",
        5.0,
        "pseudo-time",
        "pseudo-time step of the linearly implicit scheme",
        config="inpaint.dt",
    ),
    Parameter(
        "inpaint",
        "--tol",
        1e-4,
        "1",
        "stop when the steady equation's relative residual and the relative max change per "
        "step are both below this",
        config="inpaint.tol",
        library="corticonf.models:cdd(tol)",
    ),
    Parameter(
        "inpaint",
        "--max-num-iter",
        300,
        "iterations",
        "iteration limit",
        config="inpaint.max_num_iter",
        type=int,
        library="corticonf.models:cdd(max_num_iter)",
    ),
    Parameter(
        "inpaint",
        "--kappa-scale",
        None,
        "mm",
        "smoothing length (mm) of the map before its isophote curvature is taken (default: "
        "half the median edge length; 0: none)",
        config="inpaint.kappa_scale",
    ),
    Parameter(
        "inpaint",
        "--cell-fraction",
        None,
        "1",
        "grid cell size as a fraction of the stored grid's (default: "
        "corticonf.models.surface.CDD_CELL_FRACTION, a finer grid: CDD's isophote curvature "
        "needs one)",
    ),
    Parameter(
        "denoise",
        "--weight",
        0.0,
        "map units x mm",
        "TV weight 1/(2 nu) in map units x mm (resolution independent); 0: pass the map "
        "through (default {default}: on the mm-smoothed curvature every weight tried lowered "
        "the sulci's Dice, reports/sulci_scale.md)",
        config="denoise.weight",
    ),
    Parameter(
        "denoise",
        "--eps",
        2e-4,
        "1",
        "relative energy change to stop",
        library="corticonf.models:rof(energy_tol)",
    ),
    Parameter("denoise", "--max-num-iter", 300, "iterations", "iteration limit", type=int),
    Parameter(
        "sulci",
        "--mu",
        0.25,
        "mm",
        "boundary-length weight, mm (on the standardised intensity; default {default}, tuned on "
        "lh fsaverage5 with the plateau rule, reports/sulci_scale.md)",
        config="sulci.mu_mm",
        library=f"{_CV}[mu]",
    ),
    Parameter(
        "sulci",
        "--nu",
        -0.35,
        "1",
        "area weight of the sulci, dimensionless; negative favours sulci, shifting the "
        "threshold below the midpoint of the two means (default {default}, tuned likewise)",
        config="sulci.nu",
        library=f"{_CV}[nu]",
    ),
    Parameter(
        "sulci",
        "--lambda1",
        1.0,
        "1",
        "fit weight, sulci",
        library="corticonf.models:chan_vese(lambda1)",
    ),
    Parameter(
        "sulci",
        "--lambda2",
        1.0,
        "1",
        "fit weight, gyri",
        library="corticonf.models:chan_vese(lambda2)",
    ),
    Parameter(
        "sulci",
        "--rescale",
        "std",
        "",
        "intensity normalisation: 'std' (surface z-score: mu in mm, resolution independent; "
        "default) or 'range' (scikit-image's [0, 1])",
        type=str,
        choices=("std", "range"),
        library=f"{_CV}[rescale]",
    ),
    Parameter(
        "sulci",
        "--criterion",
        "energy",
        "",
        "stop when the energy is on a plateau (default) or on scikit-image's RMS change of the "
        "level set (--tol)",
        type=str,
        choices=("energy", "rms"),
    ),
    Parameter(
        "sulci",
        "--energy-tol",
        1e-6,
        "1",
        "plateau: stop when the least-squares slope of the energy over the last "
        "--energy-window iterations is at most this fraction of the energy scale (the surface "
        "area with --rescale std) per iteration (default {default})",
        config="sulci.energy_tol",
        library=f"{_CV}[energy_tol]",
    ),
    Parameter(
        "sulci",
        "--energy-window",
        200,
        "iterations",
        "iterations of that least-squares line, >= 2 (default {default})",
        type=int,
        library=f"{_CV}[energy_window]",
    ),
    Parameter(
        "sulci",
        "--heading-tol",
        2e-3,
        "1",
        "plateau, second condition: at most this fraction of the surface area may be heading "
        "for a sign change of the level set within --energy-window iterations at its current "
        "speed (default {default}; a negative value: the energy alone)",
        library=f"{_CV}[heading_tol]",
    ),
    Parameter(
        "sulci",
        "--tol",
        1e-3,
        "1",
        "RMS level-set change (--criterion rms)",
        library="corticonf.models:chan_vese(tol)",
    ),
    Parameter(
        "sulci",
        "--max-num-iter",
        2000,
        "iterations",
        "iteration limit",
        config="sulci.max_num_iter",
        type=int,
        library=f"{_CV}[max_num_iter]",
    ),
    Parameter("sulci", "--dt", 0.5, "1", "time step", library=f"{_CV}[dt]"),
    Parameter(
        "sulci",
        "--cell-mm",
        2.5,
        "mm",
        "grid cell size (mm) to run on where the map squeezes the surface most (the 99th area "
        "percentile of sqrt(lambda)): the grid is sized from the map itself, the same in mm on "
        "every mesh of a surface whatever its edge length or the stored grid's cap (0 keeps "
        "the stored grid). Default {default} mm: the intensity's finest scale is 4 mm, and the "
        "segmentation then costs the same at any mesh resolution",
        config="sulci.cell_mm",
    ),
    Parameter(
        "sulci",
        "--init",
        "image",
        "",
        "initial level set (default: the intensity minus its mean)",
        type=str,
        choices=("image", "checkerboard"),
        library=f"{_CV}[init_level_set]",
    ),
)
