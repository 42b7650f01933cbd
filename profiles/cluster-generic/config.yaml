# Example generic-cluster profile (SGE/PBS/LSF...): snakemake --profile profiles/cluster-generic
# Needs: pip install snakemake-executor-plugin-cluster-generic. Adapt the submit command.
executor: cluster-generic
cluster-generic-submit-cmd: "qsub -V -cwd -l h_vmem={resources.mem_mb}M -pe smp {threads}"
jobs: 50
keep-going: true
rerun-incomplete: true
latency-wait: 60
