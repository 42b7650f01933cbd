# Loaded automatically by Snakemake (profiles/default beside the Snakefile). Keep a batch going past one bad
# subject and resume cleanly after a kill.
keep-going: true
rerun-incomplete: true
printshellcmds: false
show-failed-logs: true
latency-wait: 30
