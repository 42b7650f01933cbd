# corticonf default configuration. Every key can be overridden on the command line:
#   snakemake --cores 2 --config freesurfer_dir=/data/subjects output_dir=/data/out
# With both freesurfer_dir and bids_dir empty, the bundled fsaverage5 sample is processed.
freesurfer_dir: ""
bids_dir: ""
subjects: []
hemispheres: [L, R]
output_dir: results
report_dir: reports

clean:
  max_hole_edges: 30
  min_component_fraction: 0.01
curvature:
  smoothing_steps: 2
parametrize:
  method: auto
untrusted:
  z_threshold: 6.0
