"""One declaration per stage: every field of its JSON sidecar (one table, long by design).

Each field has a name, type, unit and meaning.

:data:`STAGES` maps each ``corticonf`` stage to its declared top-level fields;
``docs/SIDECARS.md`` is the table of them (:func:`corticonf.pipeline.sidecars.markdown`).
"""

from __future__ import annotations

from corticonf.pipeline.sidecars.fields import Field, SidecarSchemaError, table

# --- the fields shared by several stages ----------------------------------------------------

GENERATED_BY = table(
    """
Name     str  -  'corticonf <stage>'
Version  str  -  corticonf version
"""
)

#: what a model stage's metrics say about the grid it ran on (cli._models.grid_summary)
_GRID = """
atlas_kind         str{q}              -      chart atlas: 'sphere', 'disk' or 'torus'
grid_shapes        list[list[int]]{q}  cells  [rows, columns] of each chart grid
grid_cells_inside  int{q}              cells  grid cells inside the charts' owned regions, all
    charts
grid_spec          dict?               -      the grid specification the atlas was built from
    (corticonf.transfer)
"""

_CURV_STATS = """
min                float  1/mm  smallest value
max                float  1/mm  largest value
mean               float  1/mm  mean over vertices
std                float  1/mm  standard deviation over vertices
fraction_positive  float  1     fraction of vertices with a value > 0
"""

_SECONDS = "seconds  float  s  wall time of the stage's computation (no file I/O)\n"


def _stage(
    about: tuple[str, str], parameters: str, metrics: str, extra: str = "", **nested
) -> tuple[Field, ...]:
    """``Sources``, ``GeneratedBy``, ``parameters`` and ``metrics`` (described by ``about``),
    then the ``extra`` lines; ``metrics_<name>``: the fields of the metrics record ``<name>``,
    other keywords those of a top-level record."""
    top = f"""
Sources      list[str]  -  the input files: BIDS URIs bids:<dataset>:<path> when they lie in a
    BIDS dataset (corticonf.io.bids.source_uris; the dataset named in the derivatives'
    dataset_description.json DatasetLinks, '' the derivatives themselves), else as given
GeneratedBy  record     -  the program that wrote the file (BIDS derivatives)
parameters   record     -  {about[0]}
metrics      record     -  {about[1]}
SurfaceFingerprint  str|null?  -  corticonf.io.provenance.surface_fingerprint of the cleaned
    surface the outputs belong to ('sha256:<hex>'; null: not known, e.g. untrusted without
    --vertex-map and an unstamped map); the outputs record it too and every stage checks it
"""
    in_metrics = {k[8:]: v for k, v in nested.items() if k.startswith("metrics_")}
    top_level = {k: v for k, v in nested.items() if not k.startswith("metrics_")}
    return table(
        top + extra,
        GeneratedBy=GENERATED_BY,
        parameters=table(parameters),
        metrics=table(metrics, **in_metrics),
        **top_level,
    )


_ENERGY = """
energy  list[float]  model energy  after each iteration: Chan-Vese its energy (eq. 15), ROF the
    primal energy (eq. 20), CDD the total variation of the fill over the region (a progress
    measure, not an energy: it can rise); empty when the model did not run
"""

# --- one declaration per stage --------------------------------------------------------------

CLEAN = _stage(
    ("the repair options (corticonf.repair.clean.clean_surface)", "summary of the repair"),
    """
max_hole_edges          int    edges  holes with at most this many edges are closed
min_component_fraction  float  1      pieces with fewer faces than this fraction of the largest
    are removed
repair_orientation      bool   -      faces were oriented coherently and outward
topology                str?   -      'sphere': handles and tunnels removed to genus 0
    (corticonf.repair.topology.correct_topology); 'keep': any genus passed on unchanged
""",
    """
unchanged         bool       -         the output is the input (same vertices, same order)
n_vertices_input  int        vertices  vertices of the input surface
n_vertices_clean  int        vertices  vertices of the cleaned surface
n_faces_input     int        faces     faces of the input surface
n_faces_clean     int        faces     faces of the cleaned surface
genus_before      int|null   -         genus of the input surface
genus_after       int|null   -         genus of the cleaned surface
handles_removed   int?       -         handles and tunnels the topology correction removed
topology_vertices_changed  int?  vertices  cleaned vertices the topology correction created,
    moved or re-triangulated around (the vertex map's 'topology' bit)
"""
    + _SECONDS,
    """
changes            dict[str, int]  count  {repair: vertices / faces / components / holes it changed}
steps              list[record]    -      the pymeshlab filters run, in order
topology_before    dict            -      corticonf.mesh.surface.topology() of the input surface
topology_after     dict            -      corticonf.mesh.surface.topology() of the cleaned surface
pymeshlab_version  str|null        -      pymeshlab version
InputSurfaceFingerprint  str?       -      corticonf.io.provenance.surface_fingerprint of the input
    surface (also in the vertex map)
sources            dict[str, int]?  vertices  cleaned vertices per kind of change (the bits of
    the vertex map's clean_source, corticonf.io.vertexmap.SOURCE_*): new, merged, duplicated,
    hole_fill, near_removed, topology; a vertex may count under several
topology_correction  record?  -  what the topology correction did (absent: written before it
    existed)
""",
    topology_correction=table(
        """
mode          str           -  'sphere' or 'keep'
genus_before  float         -  genus after the pymeshlab repairs, before the correction
genus_after   float         -  genus of the output
iterations    int           -  rounds of loop search and cuts
roots         int           -  loop searches run (one shortest-path tree and cotree each)
seconds       float         s  wall time of the correction
handles       list[record]  -  one per loop cut, in order
""",
        handles=table(
            """
kind              str          -         'handle' (the loop's membrane inside the enclosed
    volume: a bridge cut) or 'tunnel' (outside: a hole filled), Dey, Li & Sun 2007
loop_length_mm    float        mm        length of the loop cut
loop_vertices     int          vertices  vertices on the loop
vertices_removed  int          vertices  vertices the cut removed
vertices_added    int          vertices  vertices of the two disks that closed the holes
vertices_changed  int          vertices  vertices created, moved or re-triangulated around
fill_area_mm2     float        mm^2      area of the two closing disks
winding           float        1         winding number of the surface at the loop's membrane
centre_mm         list[float]  mm        centroid of the loop (x, y, z)
iteration         int          -         the round that cut it
"""
        ),
    ),
    steps=table(
        """
filter           str   -         pymeshlab filter name
parameters       dict  -         the filter's arguments
vertices_before  int   vertices  before the filter
vertices_after   int   vertices  after the filter
faces_before     int   faces     before the filter
faces_after      int   faces     after the filter
"""
    ),
)

CURVATURE = _stage(
    ("how the curvature was computed", "the map and its agreement with --reference-curv"),
    """
method           str          -       the discrete mean curvature and its sign convention
map              str?         -       which map this is: 'mean: ...' (desc-mean_curv, the mean
    curvature; at FreeSurfer's scale by default) or 'multiscale: ...' (desc-multiscale_curv, the
    blend the models segment); absent in sidecars written before there were two
smoothing_steps  int          rounds  one-ring averaging rounds before the heat smoothing
sigma_mm         list[float]  mm      heat-smoothing lengths (several: their scale-normalised
    blend; empty: none)
smoothing        str          -       the smoothing, in words
units            str          -       unit of the map: '1/mm'
""",
    """
n_vertices_clean    int  vertices  vertices of the cleaned surface
n_vertices_output   int  vertices  values written (input vertex order)
n_vertices_dropped  int  vertices  input vertices the cleaning merged or removed (they carry a
    neighbour's value)
"""
    + _SECONDS
    + _CURV_STATS
    + """
pearson_r                   float|null?  1  Pearson r of the map with --reference-curv (null: a
    constant map)
sign_agreement              float?       1  fraction of vertices where the map and
    --reference-curv have the same sign
reference                   record?      -  the same statistics of --reference-curv
pearson_r_freesurfer_scale  float|null?  1  Pearson r with --reference-curv of the same curvature
    at FreeSurfer's scale (heat-smoothed over corticonf.mesh.curvature.FREESURFER_SIGMA, 2 mm),
    a map not written; only in the mean map's sidecar when its own smoothing is another (older
    sidecars: 2 one-ring rounds). QC shows pearson_r, the correlation of the file it names
""",
    metrics_reference=table(_CURV_STATS),
)

_LAMBDA = "mm^2 per chart unit^2"

PARAMETRIZE = _stage(
    (
        "the map and the chart grid requested",
        "corticonf.conformal.metrics.distortion() of the map, topology, grid and timing "
        "(also in the .npz: Parametrization.metrics)",
    ),
    """
method            str       -      the map made: 'sphere', 'disk', 'rectangle' or 'torus'
requested_method  str       -      --method ('auto': chosen by topology)
resolution        int|null  cells  --resolution as given
transfer          str       -      mesh -> grid transfer the model stages use
max_cells         int|null  cells  memory budget of the chart grids
maps              str       -      the algorithm, in words
""",
    f"""
n_vertices                     int     vertices   vertices of the parametrized (masked) mesh
n_faces                        int     faces      faces of the parametrized mesh
angle_distortion_deg_mean      float   deg        mean over all face corners of |map corner
    angle - mesh corner angle| (corticonf.conformal.metrics.distortion)
angle_distortion_deg_sd        float   deg        standard deviation of the same
angle_distortion_deg_p99       float   deg        99th percentile of the same
angle_distortion_deg_max       float   deg        largest corner angle error
angle_distortion_face_deg_max  float   deg        largest mean corner angle error of one face
beltrami_abs_mean              float   1          mean |Beltrami coefficient| over faces
beltrami_abs_max               float   1          largest |Beltrami coefficient|
log_area_ratio_abs_mean        float   1          mean |log(map area / mesh area)|, both scaled
    to unit total
log_area_ratio_sd              float   1          standard deviation of that log ratio
n_flipped_faces                int     faces      faces whose image has area <= 0 (reversed)
lambda_min                     float   {_LAMBDA}  smallest per-face conformal factor
    (ds^2 = lambda |du|^2)
lambda_p01                     float   {_LAMBDA}  1st percentile of the per-face factor
lambda_p99                     float   {_LAMBDA}  99th percentile of the per-face factor
lambda_max                     float   {_LAMBDA}  largest per-face factor
vertex_lambda_min              float?  {_LAMBDA}  smallest per-vertex conformal factor
    (Parametrization.vertex_lambda)
vertex_lambda_max              float?  {_LAMBDA}  largest per-vertex conformal factor
periods                 list[list[float]]?  chart units  torus: the lattice vectors (rows)
period_ratio                   float?  1          torus: shorter / longer period
lattice_skew                   float?  1          torus: skew of the lattice
n_cylinders                    int?    charts     cylinders (genus >= 2): charts of the cut
circumferences                 list[float]?  chart units  cylinders: circumference per chart
heights                        list[float]?  chart units  cylinders: height per chart
critical_values                list[float]?  chart units  cylinders: the levels v of the
    form's zeros (mod 1), where the surface is cut
form                           list[float]?  1          cylinders: real coefficients x of
    the holomorphic form h(x) + i *h(x) (conformal.genus)
conformal_modulus              float?  1          rectangle: height M of the rectangle [0, 1] x
    [0, M] (the surface's conformal modulus between its four corners)
modulus_energy_check           float?  1          rectangle: M times the Dirichlet energy of
    v / M (1 for an exactly conformal pair)
rectangle_corners              list[int]?  -      rectangle: the four corner vertices (clean
    vertex order, boundary order)
n_ear_vertices_trimmed         int?    vertices   rectangle: boundary-ear tips left out of the
    map (their only face had all corners on one side: zero image area)
method                         str     -          the map made (as parameters.method)
seconds                        float   s          wall time of the map (not of the grid)
topology                       dict    -          corticonf.mesh.surface.topology() of the mesh
n_masked_out_vertices          int     vertices   vertices outside --mask
grid                           dict?   -          the chart grid every later stage rebuilds:
    kind, spec (the grid specification), resolution, requested_resolution, build_seconds,
    charts [{{name, shape, h, n_inside}}]
sphere_repair                  record?  -         sphere: what the local flip repair of the
    map did (corticonf.conformal.sphere_repair.FlipRepair); absent with repair off
""",
    metrics_sphere_repair=table(
        """
n_vertices             int          vertices  vertices of the map
n_bad_before           int          faces     flipped or collapsed chord triangles before the
    repair
n_flipped_before       int          faces     flipped chord triangles before the repair
n_bad_after            int          faces     flipped or collapsed chord triangles it left
n_flipped_after        int          faces     flipped chord triangles it left
n_vertices_moved       int          vertices  vertices whose position the repair changed
fraction_moved         float        1         n_vertices_moved / n_vertices (QC reviews a large
    one: corticonf.pipeline.qc.verdict)
n_vertices_mean_value  int          vertices  of the moved vertices, those whose unfolding
    solve used mean value (non-conformal) weights; the others used the mesh's cotangent
    weights; the angle steps then move them on
n_vertices_refined     int?         vertices  of the moved vertices, those the angle steps
    moved (absent: files written before the angle steps)
refine_steps           int?         -         angle (Gauss-Newton) steps taken after the
    unfolding solve
patch_angle_deg_given  float?       deg       mean corner-angle distortion of the faces at
    moved vertices in the map given to the repair (0 when nothing moved)
patch_angle_deg_unfolded  float?     deg       the same after the unfolding solve
patch_angle_deg_after  float?       deg       the same in the returned map
angle_not_raised       bool?        -         patch_angle_deg_after <= patch_angle_deg_given:
    the repair left the faces it touched no further from conformal than it found them
weights                str          -         how the re-solved patches got their positions,
    in words ('' when nothing moved)
max_rings              int          rings     largest patch radius tried around a bad face
rounds                 list[record]  -        one per re-solve round
kept_round             int          -         the round whose result was kept (0: none helped)
stopped                str          -         'nothing to repair', 'repaired', 'patch limit' or
    'round limit'
repaired               bool         -         no flipped or collapsed face is left
seconds                float        s         wall time of the repair
""",
        rounds=table(
            """
rings         int  rings     largest patch radius of the round
n_patches     int  patches   connected patches re-solved
n_vertices    int  vertices  vertices re-solved
n_mean_value  int  vertices  of those, solved with mean value weights
n_bad_after   int  faces     flipped or collapsed faces left after the round
"""
        ),
    ),
)

UNTRUSTED = _stage(
    ("the region's definition (corticonf.models.untrusted.untrusted_region)", "the mask"),
    """
z_threshold   float  1  robust z-score (corticonf.mesh.stats.robust_z) above which a value is a
    spike
vertex_space  str?   -  'clean': the mask has one value per cleaned vertex (absent: input
    vertices, files written before)
""",
    """
n_untrusted       int              vertices  vertices marked untrusted (the union of sources)
n_dropped         int              vertices  input vertices the cleaning merged or removed
fraction          float            1         fraction of vertices marked
n_vertices_clean  int?             vertices  vertices of the cleaned surface (the mask's length)
sources           dict[str, int]?  vertices  marked vertices per source: new, merged,
    duplicated, hole_fill, near_removed (what the cleaning changed, the vertex map's
    clean_source) and spike (robust z above z_threshold); a vertex may count under several
"""
    + _SECONDS.replace("float", "float?"),
)

INPAINT = _stage(
    ("the CDD model", "the run"),
    """
model           str    -            the model and scheme, in words
p               float  1            exponent of the diffusivity g(s) = s^p
dt              float  pseudo-time  time step
tol             float  1            stop when the steady equation's relative residual and
    the relative max change per step are both below this
max_num_iter    int    iterations   iteration limit
kappa_scale_mm  float  mm           smoothing length of the isophote curvature
cell_fraction   float  1            refinement of the stored grid's cell size
region_space    str?   -            vertex order --region was read in: 'auto', 'input' or
    'clean'
""",
    """
n_region_vertices                   int     vertices    vertices in --region (refilled), on the
    cleaned surface
refilled                            bool?   -           CDD ran (false: the region was empty and
    the map passed through unchanged)
region_sources                      dict[str, int]?  vertices  the region's vertices per source
    (the untrusted sidecar's metrics.sources: new, merged, duplicated, hole_fill, near_removed,
    spike)
n_changed_vertices                  int?    vertices    cleaned vertices whose value changed
iterations                          int     iterations  iterations run (0: empty region)
converged                           bool    -           the tolerance was reached
kappa_reg                           float?  1/mm        curvature floor of the diffusivity
    g = (kappa^2 + kappa_reg^2)^(p/2)
final_residual                      float?  1           relative residual of the steady
    equation at the returned map
n_cdd_vertices                      int?    vertices    vertices whose value the grid solve set
max_change_outside_region           float?  map units   largest change outside the region
    (should be 0)
rms_change_from_harmonic_in_region  float?  map units   RMS difference in the region from the
    harmonic start
"""
    + _GRID.format(q="?")
    + _SECONDS,
    _ENERGY,
)

DENOISE = _stage(
    ("the ROF model", "the run"),
    """
model         str         -                   the model and scheme, in words
weight        float       map units x mm      TV weight 1/(2 nu) (0: pass-through)
weight_units  str         -                   unit of weight: 'map units x mm'
nu_eq20       float|null  1/(map units x mm)  nu of eq. 20 (null: weight 0)
eps           float       1                   relative energy change to stop
max_num_iter  int         iterations          iteration limit
""",
    """
pass_through     bool   -           weight 0: the map was passed through unchanged
iterations       int    iterations  iterations run
converged        bool   -           the tolerance was reached
relative_change  float  1           |out - in| / |in| (2-norms over vertices)
std_in           float  map units   standard deviation of the input map
std_out          float  map units   standard deviation of the output map
"""
    + _SECONDS
    + _GRID.format(q="?"),
    _ENERGY,
)

SULCI = _stage(
    ("the Chan-Vese model", "the segmentation"),
    """
model           str    -           the model and scheme, in words
mu_mm           float  mm          boundary-length weight (on the standardised intensity)
nu              float  1           area weight of the sulci (< 0 favours sulci)
lambda1         float  1           fit weight, sulci
lambda2         float  1           fit weight, gyri
criterion       str    -           stopping rule: 'energy' or 'rms'
energy_rule     str?   -           'plateau': criterion 'energy' stops when the least-squares
    slope of the energy over the last energy_window iterations is within energy_tol of
    metrics.energy_scale per iteration and metrics.heading_fraction is at most heading_tol
    (corticonf.mesh.stats.plateau_converged); absent in sidecars of the older rule (two energies
    energy_window iterations apart, relative to |E|)
energy_tol      float  1           largest relative energy slope per iteration to stop
energy_window   int    iterations  iterations of the least-squares line of energy_tol
heading_tol     float|null?  1     the plateau's second condition: largest metrics.heading_fraction
    (null: the energy alone; absent in sidecars of the older rule)
tol             float  1           RMS level-set change to stop (criterion 'rms')
max_num_iter    int    iterations  iteration limit
dt              float  1           time step
cell_mm         float  mm          grid cell size aimed at where the map squeezes the surface
    most, on any mesh (0: the stored grid)
init_level_set  str    -           initial level set
rescale         str    -           intensity normalisation: 'std' or 'range'
labels          dict   -           {label value: meaning} of the mask
""",
    """
sulcal_fraction_area      float   1  sulci's area fraction of the cleaned surface (of its cortex
    with --cortex)
sulcal_fraction_vertices  float   1  fraction of vertices in the sulci (input order; of the cortex
    vertices with --cortex)
n_medial_wall_vertices    int?    vertices  input vertices outside --cortex (label 2 in the mask,
    left out of the fractions and the Dice)
iterations                int     iterations  iterations run
converged                 bool    -  the stopping rule was met (criterion 'energy': the energy
    ended on a plateau, corticonf.mesh.stats.plateau_converged)
stopping_criterion        str     -  the rule that was applied
final_relative_energy_change_per_iteration  float|null  1  the least-squares slope of the energy
    per iteration over the last energy_window iterations (all, if fewer ran) relative to
    energy_scale
    (corticonf.mesh.stats.energy_trend; negative while it falls)
heading_fraction          float?  1  area fraction of the surface whose level set was heading for
    a sign change within energy_window iterations at the last step's speed
energy_scale              float?  standardised intensity^2 x mm^2  what the energy rule's slope is
    relative to: the data energy of no segmentation, sum a (u - mean)^2 (the surface area with
    rescale 'std')
c1_sulci                  float   standardised intensity  mean intensity of the sulci
c2_gyri                   float   standardised intensity  mean intensity of the gyri
"""
    + _SECONDS
    + """
grid_coarsening           float   1  the stored grid's resolution over the one Chan-Vese ran on
    (< 1: finer than the stored grid)
grid_cell_mm              float?  mm  cell side on the surface where the map squeezes most: the
    largest chart spacing x the 99th area percentile of sqrt(lambda)
    (corticonf.models.surface.conformal_stretch); --cell-mm aims at it
"""
    + _GRID.format(q="")
    + """
dice_vs_reference_sulc    float|null?  1  Dice (corticonf.mesh.stats.dice) of the mask vs
    --reference-sulc > 0, input vertex order, over the cortex with --cortex (null: both empty)
reference_sulcal_fraction_vertices  float?  1  fraction of vertices with --reference-sulc > 0
""",
    _ENERGY,
)

VALIDATE = table(
    """
inputs  list[record]  -  one entry per subject and hemisphere found (corticonf.pipeline.dataset)
""",
    inputs=table(
        """
subject        str        -  BIDS subject label, without 'sub-' ('' when the folder or file
                            name is not a BIDS name)
hemi           str        -  'L' or 'R' ('' when not known)
white          str        -  white surface ('' when there is none)
curv           str|null   -  FreeSurfer curv (null also when it was dropped, see warnings)
sulc           str|null   -  FreeSurfer sulc (null also when it was dropped, see warnings)
cortex_label   str|null   -  cortex label
stem           str?       -  'sub-S[_ses-X][_acq-X][_ce-X][_rec-X][_run-N]': how every output
                            name starts ('' when the name is not a BIDS name)
folder         str?       -  'sub-S[/ses-X]': the outputs' folder under the derivatives
session        str|null?  -  BIDS session label, without 'ses-'
entities       dict?      -  the carried entities other than sub ({'ses': '1', 'run': '2'})
source         str?       -  the folder (FreeSurfer) or file (BIDS) the entry was found as
key            str        -  '<stem>_hemi-H', or 'source-<name><hash>' without a stem
ok             bool       -  the inputs passed the checks
error          str|null?  -  one-line error when not ok
warnings       list[str]?  -  a reference map dropped, and why
topology       dict?      -  corticonf.mesh.surface.topology() of the white surface
"""
    ),
)

FLUID = _stage(
    ("the flow (corticonf.pipeline.animate.animate_surface_flow)", "the run"),
    """
model     str    -       the equations and scheme, in words
scheme    str    -       'vorticity' (exact vorticity-stream function) or 'paper' (section 4)
force     str    -       's-shape', 'gravity' or 'none'
strength  float  mm/s^2  force magnitude
settling  float  s       gravity: dye velocity relative to the fluid per unit force
nu        float  mm^2/s  kinematic viscosity (Hodge operator)
dt        float  s       time step
steps     int    steps   time steps run
particles  int?   -       passive particles drawn (seeded uniformly by area; 0: none)
energy_limiter  bool?  -   whether the energy limiter was on (default scheme without
    --no-energy-limiter; the paper's scheme has none)
""",
    """
frames                int    frames  animation frames written
setup_seconds         float  s       solver assembly, factorisations and the first step
step_ms               float  ms      mean wall time of one later step
render_seconds        float  s       rendering of all frames
kinetic_energy_final  float  mm^4/s^2  kinetic energy (1/2) int |u|^2 dS after the last step
kinetic_energy_max    float  mm^4/s^2  largest kinetic energy of any step
max_divergence_rel    float  1       largest max |div_M u| / (max |u| / sqrt(area)) of any step
cfl_max               float  1       largest CFL number dt max(|u^1|/hx + |u^2|/hy) of any step
energy_limited_steps     int?          steps  energy limiter: steps whose advection was blended
    towards the low-order read (theta < 1)
energy_theta_median      float|null?   1      energy limiter: median blend factor theta over the
    steps (1: the high-order read kept; null with the limiter off)
energy_theta_min         float|null?   1      energy limiter: smallest theta of any step (null off)
energy_infeasible_steps  int?          steps  energy limiter: steps where even the low-order read
    raised the energy, so that the fallback took the fraction s of it (0 off)
energy_fraction_min      float|null?   1      energy limiter: the fallback's smallest fraction s
    (1 when no step needed it; null off)
energy_midpoint_steps    int?          steps  energy limiter: steps where the Euler read raised
    the energy and the midpoint bilinear read was tried
particle_charts_visited  int?  -     charts any particle was in at a frame
particle_chart_changes   int?  -     particle moves between charts from frame to frame
particle_height_change   float?  mm  mean change of the particles' height z, first to last frame
diagnostics           str    -       the per-step TSV (step, time, energy, enstrophy, divergence,
    CFL, energy_theta, energy_infeasible, energy_fraction)
"""
    + _GRID.format(q="")
    + _SECONDS,
)

#: stage -> its declared top-level fields
STAGES: dict[str, tuple[Field, ...]] = {
    "clean": CLEAN,
    "curvature": CURVATURE,
    "parametrize": PARAMETRIZE,
    "untrusted": UNTRUSTED,
    "inpaint": INPAINT,
    "denoise": DENOISE,
    "sulci": SULCI,
    "validate": VALIDATE,
    "fluid": FLUID,
}


def declaration(stage: str) -> tuple[Field, ...]:
    """The declared top-level fields of ``stage``'s sidecar (:class:`SidecarSchemaError` when
    no sidecar is declared for it)."""
    try:
        return STAGES[stage]
    except KeyError:
        raise SidecarSchemaError(
            f"no sidecar declared for stage {stage!r} (declared: {', '.join(STAGES)})"
        ) from None
