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
# bundle one subject's surface jobs into one cluster job
groups:
  subject: subject
group-components:
  subject: 8
