# corticonf default configuration. Every key can be overridden on the command line:
#   snakemake --cores 2 --config freesurfer_dir=/data/subjects output_dir=/data/out
# With both freesurfer_dir and bids_dir empty, the bundled fsaverage5 sample is processed.
freesurfer_dir: ""
bids_dir: ""
subjects: []
hemispheres: [L, R]
output_dir: results
report_dir: ""   # QC pages; "" = <output_dir>/reports (never the source tree)

clean:
  max_hole_edges: 30
  min_component_fraction: 0.01
  topology: sphere            # sphere: cut handles/tunnels to genus 0 (a cortex); keep: any genus
curvature:
  smoothing_steps: 0          # one-ring averaging rounds (a length that shrinks with the mesh)
  sigma_mm: [2.0]             # desc-mean_curv: heat smoothing, mm (2: FreeSurfer's scale)
  multiscale_sigma_mm: [4.0, 8.0, 12.0]  # desc-multiscale_curv, what the models segment:
                              # the scale-normalised blend of these lengths, mm
denoise:
  weight: 0.0                 # ROF weight, curvature units x mm; 0 = pass-through
sulci:
  mu_mm: 0.25                 # Chan-Vese boundary-length weight, mm (standardised intensity)
  nu: -0.35                   # area weight (dimensionless; negative favours sulci)
  energy_tol: 1.0e-6          # stop on a plateau: |least-squares slope| of the energy over 200
                              # iterations <= this x the surface area per iteration (and <= 0.2 %
                              # of the area heading for a flip); tuned on lh, reports/sulci_scale.md
  max_num_iter: 2000
  cell_mm: 2.5                # grid cells about this long where the map squeezes most (0: stored grid)
parametrize:
  method: auto
  # true: parametrize the cortex only (medial wall removed through label/?h.cortex.label, or
  # *_hemi-?_desc-cortex_mask.label.gii in a BIDS tree): a disk-type surface, one chart.
  # Hemispheres without a cortex label then fail validation with that reason.
  cortex_mask: false
# chart grids (corticonf.transfer): about one cell per mesh edge where the map squeezes most,
# within a memory budget; stored with the parametrization and reused by every model stage
grid:
  resolution: null    # cells across the unit disk / chart; null: the automatic rule
  max_cells: 1048576  # all charts together (2^20: 8 MiB per float64 field)
  transfer: average   # mesh -> grid: average (cell average), smooth (+ smoothing projection), linear
untrusted:
  z_threshold: 6.0
qc:
  size: 300           # pixels across a rendered view on the QC pages
  # a verdict per subject on the study summary (pass / review / fail; corticonf.pipeline.qc.verdict):
  # robust z = (x - median) / max(1.4826 MAD, min_spread) against the batch, calibrated on
  # perturbed copies of the sample (reports/batch.md "Verdicts"); run time is no flag
  verdict:
    review_z: 3.5           # |z| above this: review
    fail_z: 7.0             # |z| above this: fail
    min_subjects: 5         # fewer values of a metric: not scored (hard limits only)
    max_flipped_faces: 10   # hard limit, any batch size: more flipped faces fail
    min_spread:             # floors on the robust scale, in each metric's units: the SD
      angle_distortion_deg_mean: 0.05   # across perturbed copies of the sample
      n_flipped_faces: 1.0
      repairs: 1.0
      sulcal_fraction_vertices: 0.03
      dice_vs_reference_sulc: 0.025
# CDD inpainting of the untrusted region (paper eq. 25-31)
inpaint:
  p: 1.0              # exponent of g(s) = s^p
  dt: 5.0             # pseudo-time step of the linearly implicit scheme
  tol: 1.0e-4         # stop when the steady residual and the relative change per step are below this
  max_num_iter: 300
  kappa_scale: null   # mm; null: half the median edge length; 0: no smoothing
# surface fluid demonstration (corticonf fluid), off by default: an animation of a
# dye carried by incompressible flow on each hemisphere, with per-step diagnostics
fluid:
  enabled: false
  force: s-shape      # s-shape (the paper's S force) or gravity (dye settling: falling snow)
  strength: 0.5       # mm/s^2
  nu: 1.0             # viscosity, mm^2/s
  dt: 0.5             # time step, s
  steps: 100
  frames: 100         # at 10 frames per second
  particles: 300      # passive particles drawn as white dots (the paper's snow); 0: none
# FreeSurfer-native copies of the results, for freeview (a freesurfer_dir run, or the sample):
# label/?h.corticonf_sulci.annot and surf/?h.corticonf.<map> morph files per subject
outputs:
  freesurfer: false
  freesurfer_folder: ""   # "" = <output_dir>/freesurfer/<subject>/ (never inside freesurfer_dir)
