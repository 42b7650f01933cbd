#!/usr/bin/env bash
# The workflow on a real one-node SLURM cluster on this machine (issue 23, point 2).
#
#   bash .ci/slurm.sh          (root, or a user with sudo; .venv made by ./run.sh first)
#
# Installs Debian's slurmctld, slurmd, slurm-client and munge (apt-get, when missing), writes
# /etc/slurm/slurm.conf (the executor plugin's job step clears SLURM_CONF, so the config must be
# there), starts munged, slurmctld and slurmd, runs the bundled sample and a three-subject study
# through Snakemake's SLURM executor with profiles/slurm (overlay .ci/slurm-profile: partition,
# account, polling, one job per subject), makes one job fail in its first SLURM job and checks
# the resubmission, checks SLURM's records and that every GIFTI array equals a local run's, and
# stops every daemon it started by pid (EXIT trap, also on failure). Every wait is bounded; a
# missing package or a daemon that does not come up fails the step with the reason.
#
# Environment: CORTICONF_SLURM_RUN (work folder, default /tmp/corticonf-slurm: state, logs,
# runs; remade each time), CORTICONF_SLURM_VENV (the plugin's venv, default
# /tmp/corticonf-slurm-venv), CORTICONF_SLURM_LIMIT (seconds per workflow run, default 300),
# CORTICONF_SLURM_RESULT (a JSON file for the timings and records: reports/cluster.md is made
# from three of them by `.ci/slurm_check.py report`).
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
RUN=${CORTICONF_SLURM_RUN:-/tmp/corticonf-slurm}
VENV=${CORTICONF_SLURM_VENV:-/tmp/corticonf-slurm-venv}
LIMIT=${CORTICONF_SLURM_LIMIT:-300}
RESULT=${CORTICONF_SLURM_RESULT:-}
PY=$REPO/.venv/bin/python
CONF=/etc/slurm/slurm.conf
MARK="# written by corticonf .ci/slurm.sh"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
T0=$EPOCHREALTIME
LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)

since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }
say() { printf '.ci/slurm.sh [%5ss]: %s\n' "$(since "$T0")" "$*" >&2; }
die() {
  echo ".ci/slurm.sh: FAILED: $*" >&2
  exit 1
}
declare -A SECONDS_OF=()
phase_start() { PHASE_T=$EPOCHREALTIME; }
phase_end() { SECONDS_OF[$1]=$(since "$PHASE_T"); }

if [ -n "$SUDO" ] && ! command -v sudo >/dev/null; then
  die "not root and no sudo: the cluster's daemons and /etc/slurm need root"
fi
[ -x "$PY" ] || die "$PY missing: make .venv first (./run.sh test, or ./run.sh sample)"

# ---------------------------------------------------------------- cleanup (EXIT trap)
MUNGED_PID="" CTLD_PID="" SLURMD_PID="" LOCAL_PID="" SLURM_PIDS="" CONF_BACKUP="" CONF_WRITTEN=""
stop_pid() {  # pid name: TERM, up to 10 s, then KILL
  local pid=$1 name=$2 i
  # $SUDO: a daemon started through sudo is root's (kill -0 alone would say it is gone)
  [ -n "$pid" ] && $SUDO kill -0 "$pid" 2>/dev/null || return 0
  $SUDO kill -TERM "$pid" 2>/dev/null || true
  for i in $(seq 50); do
    $SUDO kill -0 "$pid" 2>/dev/null || { say "stopped $name (pid $pid)"; return 0; }
    sleep 0.2
  done
  say "$name (pid $pid) still running after 10 s: SIGKILL"
  $SUDO kill -KILL "$pid" 2>/dev/null || true
}
kill_tree() {  # pid: its descendants first, then itself (by pid)
  local child
  for child in $(pgrep -P "$1" 2>/dev/null); do kill_tree "$child"; done
  kill -TERM "$1" 2>/dev/null || true
}
cleanup() {
  local rc=$?
  set +e
  trap - EXIT INT TERM
  local pid
  for pid in $LOCAL_PID $SLURM_PIDS; do
    if kill -0 "$pid" 2>/dev/null; then
      say "stopping workflow runs still going (pid $pid and its children)"
      kill_tree "$pid"
      wait "$pid" 2>/dev/null
    fi
  done
  if [ -n "$CTLD_PID" ] && kill -0 "$CTLD_PID" 2>/dev/null; then
    # whatever is still queued or running (after a failure): cancel, wait for it to end
    local left
    left=$(squeue -h -o %i 2>/dev/null | tr '\n' ' ')
    if [ -n "${left// /}" ]; then
      say "cancelling SLURM jobs still there: $left"
      # shellcheck disable=SC2086
      scancel $left 2>/dev/null
      for _ in $(seq 40); do
        [ -z "$(squeue -h -t RUNNING,COMPLETING,PENDING -o %i 2>/dev/null)" ] && break
        sleep 0.5
      done
    fi
  fi
  stop_pid "$SLURMD_PID" slurmd
  stop_pid "$CTLD_PID" slurmctld
  stop_pid "$MUNGED_PID" munged
  # job processes a cancelled job may leave (its steps run the plugin venv's Python)
  local p
  for p in $(pgrep -f "^$VENV/bin/python" 2>/dev/null); do
    say "ending leftover job process $p"
    kill -KILL "$p" 2>/dev/null
  done
  if [ -n "$CONF_WRITTEN" ]; then
    if [ -n "$CONF_BACKUP" ]; then
      $SUDO cp -p "$CONF_BACKUP" "$CONF" && say "restored $CONF"
    else
      $SUDO rm -f "$CONF" && say "removed $CONF (there was none before)"
    fi
  fi
  if [ "$rc" -ne 0 ]; then
    echo ".ci/slurm.sh: the SLURM step FAILED (exit $rc); logs under $RUN" >&2
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

wait_for() {  # seconds what command...: poll every 0.2 s, die after `seconds`
  local limit=$1 what=$2 i
  shift 2
  for i in $(seq $((limit * 5))); do
    "$@" >/dev/null 2>&1 && return 0
    sleep 0.2
  done
  die "$what: not after ${limit} s"
}

$SUDO rm -rf "$RUN"
mkdir -p "$RUN"/{log,state,spool}
chmod +x .ci/slurm_flaky/corticonf  # put first on PATH in the study run

# ---------------------------------------------------------------- inputs, local reference runs
say "inputs: a three-subject study; local reference runs in the background"
"$PY" .ci/slurm_check.py study "$RUN/subjects" --subjects 3 >/dev/null
printf 'qc:\n  size: 64\n' >"$RUN/sample.yaml"
printf 'qc:\n  size: 64\nhemispheres: [L]\n' >"$RUN/study.yaml"
SAMPLE_CFG=(--configfile "$RUN/sample.yaml" --config "output_dir=$RUN/@RUN_NAME@/out")
STUDY_CFG=(--configfile "$RUN/study.yaml" --config "freesurfer_dir=$RUN/subjects" "output_dir=$RUN/@RUN_NAME@/out")
local_run() {  # name config...: the same workflow with the local executor (profiles/default)
  local name=$1 t
  shift
  mkdir -p "$RUN/$name"
  t=$EPOCHREALTIME
  (cd "$RUN/$name" && PATH="$REPO/.venv/bin:$PATH" timeout -k 15 "$LIMIT" \
    "$PY" -m snakemake -s "$REPO/Snakefile" --cores 2 "${@//@RUN_NAME@/$name}") \
    >"$RUN/$name.log" 2>&1 || {
    echo "local run $name failed (or ran past $LIMIT s); its log:" >&2
    tail -30 "$RUN/$name.log" >&2
    return 1
  }
  echo "$name $(since "$t")" >>"$RUN/local.seconds"
}
(local_run local-sample "${SAMPLE_CFG[@]}" && local_run local-study "${STUDY_CFG[@]}") &
LOCAL_PID=$!

# ---------------------------------------------------------------- install
phase_start
need=()
for cmd in slurmctld slurmd sinfo munged; do
  command -v "$cmd" >/dev/null 2>&1 || need+=("$cmd")
done
if [ ${#need[@]} -gt 0 ]; then
  say "installing slurmctld slurmd slurm-client munge (missing: ${need[*]})"
  export DEBIAN_FRONTEND=noninteractive
  pkgs=(slurmctld slurmd slurm-client munge)
  # the package lists may be fresh already (.ci/run's chromium step): update only if needed
  if ! $SUDO apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >"$RUN/log/apt.log" 2>&1; then
    $SUDO apt-get update -qq >>"$RUN/log/apt.log" 2>&1 || { tail -20 "$RUN/log/apt.log" >&2; die "apt-get update failed"; }
    $SUDO apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >>"$RUN/log/apt.log" 2>&1 \
      || { tail -20 "$RUN/log/apt.log" >&2; die "apt-get could not install ${pkgs[*]}"; }
  fi
  for cmd in slurmctld slurmd sinfo munged; do
    command -v "$cmd" >/dev/null 2>&1 || die "$cmd still missing after apt-get install"
  done
fi
phase_end install

# ---------------------------------------------------------------- config, daemons
phase_start
taken=$("$PY" - <<'EOF'
import socket
for port in (6817, 6818):
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError as e:
            print(f"{port} ({e.strerror})", end=" ")
EOF
)
[ -z "$taken" ] || die "port ${taken% } taken (slurmctld 6817, slurmd 6818): is another SLURM running here?"
NODE=$(hostname -s)
HW=$(slurmd -C | head -1) # NodeName=<host> CPUs=.. Boards=.. ... RealMemory=..
CPUS=$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<<"$HW")
[ -n "$CPUS" ] || die "slurmd -C gave no CPU count: $HW"
if [ -f "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
  CONF_BACKUP=$RUN/slurm.conf.before
  cp -p "$CONF" "$CONF_BACKUP"
fi
$SUDO mkdir -p /etc/slurm
CONF_WRITTEN=1
$SUDO tee "$CONF" >/dev/null <<EOF
$MARK (one node, this machine; restored on exit)
ClusterName=corticonf-ci
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$RUN/munge/munge.socket
CredType=cred/munge
MailProg=/bin/true
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
MinJobAge=600
KillWait=5
ReturnToService=2
StateSaveLocation=$RUN/state
SlurmdSpoolDir=$RUN/spool
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$RUN/log/slurmctld.log
SlurmdLogFile=$RUN/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
JobCompType=jobcomp/filetxt
JobCompLoc=$RUN/log/jobcomp.txt
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
$HW NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=ci Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
say "starting munged, slurmctld, slurmd ($NODE, $CPUS CPUs)"
$SUDO install -d -o munge -g munge -m 0755 "$RUN/munge"
$SUDO setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged --foreground \
  --socket="$RUN/munge/munge.socket" --pid-file="$RUN/munge/munged.pid" \
  --log-file="$RUN/munge/munged.log" >"$RUN/log/munged.out" 2>&1 &
MUNGED_PID=$!
wait_for 10 "munged (log: $RUN/log/munged.out)" bash -c \
  "munge -n -S '$RUN/munge/munge.socket' | unmunge -S '$RUN/munge/munge.socket'"
$SUDO slurmctld -D -f "$CONF" >"$RUN/log/slurmctld.out" 2>&1 &
CTLD_PID=$!
wait_for 20 "slurmctld answering (log: $RUN/log/slurmctld.log)" scontrol ping
$SUDO slurmd -D -f "$CONF" -N "$NODE" >"$RUN/log/slurmd.out" 2>&1 &
SLURMD_PID=$!
node_idle() { [ "$(sinfo -h -n "$NODE" -o %T 2>/dev/null)" = "idle" ]; }
if ! (for _ in $(seq 150); do node_idle && exit 0; sleep 0.2; done; exit 1); then
  tail -20 "$RUN/log/slurmd.log" "$RUN/log/slurmctld.log" >&2
  die "node $NODE not idle after 30 s: $(sinfo -h -N -o '%N %T %E' 2>&1)"
fi
for pid in "$MUNGED_PID" "$CTLD_PID" "$SLURMD_PID"; do
  kill -0 "$pid" 2>/dev/null || die "a daemon (pid $pid) exited; logs under $RUN/log"
done
phase_end daemons
say "cluster up: $(sinfo -h -o '%P %a %D %T %N')"

# ---------------------------------------------------------------- the plugin's venv
phase_start
# its own venv, layered on .venv through a .pth file: .venv's Snakemake never loads the plugin
# (with slurm-client installed and no slurmctld up, the plugin's import waits ~9 s)
[ -x "$VENV/bin/python" ] || "$PY" -m venv --without-pip "$VENV"
SITE=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
"$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])' >"$SITE/corticonf-dotvenv.pth"
mapfile -t CLUSTER_REQS < <("$PY" - <<'EOF'
import tomllib
reqs = tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["cluster"]
# corticonf[workflow] itself comes from .venv (the .pth file)
print("\n".join(r for r in reqs if not r.startswith("corticonf")))
EOF
)
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "${CLUSTER_REQS[@]}" \
  >"$RUN/log/pip.log" 2>&1 || { tail -20 "$RUN/log/pip.log" >&2; die "pip could not install ${CLUSTER_REQS[*]}"; }
PLUGIN_VERSION=$("$VENV/bin/python" -c \
  'import importlib.metadata as m; print(m.version("snakemake-executor-plugin-slurm"))')
phase_end plugin_venv

# ---------------------------------------------------------------- the runs through SLURM
# The sample and the study go at once (two Snakemake processes, two working folders): each
# job asks for one CPU (--cores 1), so the node runs two jobs at a time, and one run's jobs
# fill the other's polling gaps.
slurm_run() {  # name flaky-match config...: one workflow run, in the background
  local name=$1 match=$2 t rc=0
  shift 2
  mkdir -p "$RUN/$name"
  t=$EPOCHREALTIME
  (cd "$RUN/$name" && env PATH="$REPO/.ci/slurm_flaky:$REPO/.venv/bin:$PATH" \
    CORTICONF_FLAKY_REAL="$REPO/.venv/bin/corticonf" CORTICONF_FLAKY_MATCH="$match" \
    CORTICONF_FLAKY_MARKER="$RUN/$name.flaky-jobid" \
    timeout -k 20 "$LIMIT" "$VENV/bin/python" -m snakemake -s "$REPO/Snakefile" \
    --profile "$REPO/profiles/slurm" --workflow-profile "$REPO/.ci/slurm-profile" \
    --cores 1 "${@//@RUN_NAME@/$name}") >"$RUN/$name.log" 2>&1 || rc=$?
  echo "$name $(since "$t")" >>"$RUN/slurm.seconds"
  echo "$rc" >"$RUN/$name.rc"
}
say "slurm-sample, slurm-study: Snakemake's SLURM executor, profiles/slurm + .ci/slurm-profile"
slurm_run slurm-sample "" "${SAMPLE_CFG[@]}" &
SLURM_PIDS=$!
# sub-02's sulci stage fails in the first SLURM job that runs it
slurm_run slurm-study "sub-02_hemi-L_desc-sulci_mask.label.gii" "${STUDY_CFG[@]}" &
SLURM_PIDS="$SLURM_PIDS $!"
for pid in $SLURM_PIDS; do wait "$pid"; done
SLURM_PIDS=""
squeue --states=all -h -o '%i|%T|%j|%k' >"$RUN/squeue.txt"
while read -r name secs; do SECONDS_OF[$name]=$secs; done <"$RUN/slurm.seconds"
for name in slurm-sample slurm-study; do
  rc=$(cat "$RUN/$name.rc")
  if [ "$rc" -ne 0 ]; then
    tail -40 "$RUN/$name.log" >&2
    squeue --states=all -o '%i %T %r %k' >&2
    # timeout: 124 after SIGTERM, 137 when Snakemake was still shutting down 20 s later
    [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ] \
      && die "$name: Snakemake still running after $LIMIT s, stopped (log: $RUN/$name.log)"
    die "$name: Snakemake exited $rc (log: $RUN/$name.log)"
  fi
done
say "the SLURM runs' job tables (SLURM's records), checked"
"$PY" .ci/slurm_check.py records "$RUN" slurm-sample --groups 1 \
  --json "$RUN/slurm-sample.records.json" >&2 \
  || die "slurm-sample: SLURM's records are not what the run should have left"
"$PY" .ci/slurm_check.py records "$RUN" slurm-study --groups 3 \
  --flaky "$RUN/slurm-study.flaky-jobid" --json "$RUN/slurm-study.records.json" >&2 \
  || die "slurm-study: SLURM's records are not what the run should have left"
# the resubmission in Snakemake's log: the failed job's Snakemake id, its two SLURM job ids
JOB=$(cat "$RUN/slurm-study.flaky-jobid")
SMK=$(sed -n "s/^Job \([^ ]*\) has been submitted with SLURM jobid $JOB .*/\1/p" "$RUN/slurm-study.log")
[ -n "$SMK" ] || die "slurm-study: SLURM job $JOB is not in Snakemake's log"
grep -E "^Error in group|$SMK" "$RUN/slurm-study.log" | sed 's/ (log: .*//' >"$RUN/retry.txt"
[ "$(grep -c "submitted with SLURM jobid" <(grep -F "$SMK" "$RUN/slurm-study.log"))" -eq 2 ] \
  && grep -q "Trying to restart job $SMK" "$RUN/slurm-study.log" \
  || die "slurm-study: Snakemake's log does not show SLURM job $JOB resubmitted once"
cat "$RUN/retry.txt" >&2

# ---------------------------------------------------------------- compare with the local runs
phase_start
say "waiting for the local reference runs"
wait "$LOCAL_PID" || die "a local reference run failed (logs: $RUN/local-*.log)"
LOCAL_PID=""
phase_end local_wait
while read -r name secs; do SECONDS_OF[$name]=$secs; done <"$RUN/local.seconds"
for what in sample study; do
  "$PY" .ci/slurm_check.py compare "$RUN/local-$what/out" "$RUN/slurm-$what/out" \
    --min-files 10 --json "$RUN/compare-$what.json" >&2 \
    || die "slurm-$what: outputs differ from the local run's"
done
SECONDS_OF[total]=$(since "$T0")

# ---------------------------------------------------------------- result
grep "Launching batch job" "$RUN/log/slurmd.log" >"$RUN/slurmd-launches.txt" || true
if [ -n "$RESULT" ]; then
  {
    for k in "${!SECONDS_OF[@]}"; do echo "$k ${SECONDS_OF[$k]}"; done
  } >"$RUN/seconds.txt"
  RUN=$RUN LOAD_BEFORE=$LOAD_BEFORE PLUGIN_VERSION=$PLUGIN_VERSION "$PY" - "$RESULT" <<'EOF'
import json, os, platform, subprocess, sys
from pathlib import Path
import snakemake
run = Path(os.environ["RUN"])
order = ["install", "daemons", "plugin_venv", "slurm-sample", "slurm-study", "local-sample",
         "local-study", "local_wait", "total"]
secs = dict(line.split() for line in (run / "seconds.txt").read_text().splitlines())
out = {
    "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
    "slurm_version": subprocess.run(["sinfo", "--version"], capture_output=True, text=True).stdout.split()[-1],
    "snakemake_version": snakemake.__version__,
    "plugin_version": os.environ["PLUGIN_VERSION"],
    "load_before": os.environ["LOAD_BEFORE"],
    "load_after": open("/proc/loadavg").read().split()[:3],
    "seconds": {k: float(secs[k]) for k in order if k in secs},
    "records": {n: json.loads((run / f"{n}.records.json").read_text()) for n in ("slurm-sample", "slurm-study")},
    "compare": {f"slurm-{w}": json.loads((run / f"compare-{w}.json").read_text())["files"] for w in ("sample", "study")},
    "slurmd_launches": (run / "slurmd-launches.txt").read_text(),
    "retry_log": (run / "retry.txt").read_text(),
}
Path(sys.argv[1]).write_text(json.dumps(out, indent=1))
EOF
fi
say "OK: sample and study ran through SLURM (one job per subject group, the planned failure resubmitted), outputs equal the local runs'"
