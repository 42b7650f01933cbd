# Example SLURM profile: snakemake --profile profiles/slurm
# Needs: pip install snakemake-executor-plugin-slurm. Set your account and partition.
executor: slurm
jobs: 100
keep-going: true
rerun-incomplete: true
latency-wait: 60
default-resources:
  slurm_account: "your_account"
  slurm_partition: "your_partition"
  mem_mb: 4000
  runtime: 30
# one group per subject (session): both hemisphere chains and its QC page; group-components
# then puts 8 such subjects into one cluster job
groups:
  subject: subject
group-components:
  subject: 8
