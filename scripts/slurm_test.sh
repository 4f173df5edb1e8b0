#!/usr/bin/env bash
# End-to-end test of `dem study submit --slurm` against a real single-node Slurm of its own:
# starts munged, slurmctld and slurmd with a configuration, munge key and socket, spool, state,
# log and pid files all in one temporary folder (SLURM_CONF points the clients to it), on TCP
# ports that nothing listens on, submits a two-case study as a job array, waits for it, collects,
# and checks that both cases finished with their summaries.
#
# It is hermetic, so that it is safe on a cluster node: it never writes under /etc (nor installs
# anything: without slurm-wlm and munge it skips), runs beside a Slurm or munge that the machine
# already has (other ports, its own munge socket and key), and stops only the processes it
# started, by their pids, on every exit path (the daemons run in the foreground, so $! is theirs).
# It checks this itself: the Slurm/munge state of the machine (tests/hermetic/system_state.sh:
# /etc/slurm, /etc/munge and the daemons' pids) must be the same at the end as at the start.
# Usage: scripts/slurm_test.sh [path/to/dem]   (needs root for slurmd; takes about a minute)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dem=$(realpath -- "${1:-$here/build/dem}")
skip() {
  echo "slurm_test: SKIPPED: $*"
  exit 0
}
# Root: slurmd starts the job steps as the submitting user, which it can do only as root.
[ "$(id -u)" -eq 0 ] || skip "needs root (slurmd runs the jobs' steps)"
for exe in munged munge slurmctld slurmd sbatch squeue sinfo scancel; do
  command -v "$exe" > /dev/null ||
    skip "no $exe: install Debian's slurm-wlm and munge (scripts/test.sh does, as root)"
done

# The machine's own Slurm/munge: never touched; this test runs beside it.
state_before=$(bash "$here/tests/hermetic/system_state.sh")
site=()
for f in /etc/slurm/slurm.conf /etc/slurm-llnl/slurm.conf /etc/munge/munge.key; do
  [[ -e $f ]] && site+=("$f exists")
done
for name in slurmctld slurmd munged; do
  for pid in $(pgrep -x "$name" || true); do
    [[ $(readlink "/proc/$pid/exe" 2> /dev/null) == */sleep ]] || site+=("$name runs (pid $pid)")
  done
done

work=$(mktemp -d "${TMPDIR:-/tmp}/granshear-slurm.XXXXXX")
chmod 0755 "$work"  # munged wants every folder on its socket's path searchable by all
mkdir -m 0700 "$work/munge-key" "$work/munge-lib"
mkdir -m 0755 "$work/munge-run"
mkdir -p "$work/etc" "$work/run" "$work/spool/slurmctld" "$work/spool/slurmd" "$work/log"
socket=$work/munge-run/munge.socket
export SLURM_CONF=$work/etc/slurm.conf
unset SLURM_JOB_ID SLURM_CLUSTER_NAME  # when run inside a job of the site's Slurm
pids=()      # daemons started here, in start order
jobid=''
status=0
cleanup() {
  status=${status:-$?}
  set +e
  if [[ -n $jobid ]]; then
    scancel --quiet "$jobid" 2> /dev/null
    for _ in $(seq 1 50); do
      squeue -h -j "$jobid" 2> /dev/null | grep -q . || break
      sleep 0.2
    done
  fi
  # Our daemons, last started first: SIGTERM, then SIGKILL after 10 s; by pid only.
  local k pid
  for ((k = ${#pids[@]} - 1; k >= 0; k--)); do
    pid=${pids[k]}
    kill -0 "$pid" 2> /dev/null || continue
    kill -TERM "$pid" 2> /dev/null
    for _ in $(seq 1 100); do
      kill -0 "$pid" 2> /dev/null || break
      sleep 0.1
    done
    kill -0 "$pid" 2> /dev/null && kill -KILL "$pid" 2> /dev/null
    wait "$pid" 2> /dev/null
  done
  # A job step of ours that outlived its slurmd (it names our folder): ours to end.
  for pid in $(pgrep -f -- "$work" || true); do
    [[ $pid == "$$" ]] && continue
    echo "slurm_test: ending a leftover process of this test: $(tr '\0' ' ' < "/proc/$pid/cmdline" 2> /dev/null)"
    kill -KILL "$pid" 2> /dev/null
  done
  cd /
  rm -rf "$work"
  local after
  after=$(bash "$here/tests/hermetic/system_state.sh")
  if [[ $after != "$state_before" ]]; then
    echo "slurm_test: FAILED: the machine's Slurm/munge state changed:" >&2
    diff <(echo "$state_before") <(echo "$after") >&2
    status=1
  fi
  exit "$status"
}
trap 'status=$?; cleanup' EXIT
trap 'status=130; exit 130' INT
trap 'status=143; exit 143' TERM
fail() {
  echo "slurm_test: FAILED: $*" >&2
  for f in "$work"/log/*.log "$work"/munge-lib/munged.log; do
    [[ -f $f ]] && { echo "--- $f" >&2; tail -n 20 "$f" >&2; }
  done
  status=1
  exit 1
}

# Two TCP ports nothing listens on (the site's Slurm uses 6817/6818 by default).
listening=$(ss -Hltn 2> /dev/null | awk '{print $4}' | sed 's/.*://' | sort -u)
free_port() {  # first port from $1 that is not listening and not taken by this test
  local p=$1
  while grep -qx "$p" <<< "$listening" || [[ " ${taken:-} " == *" $p "* ]]; do p=$((p + 1)); done
  taken="${taken:-} $p"
  echo "$p"
}
ctld_port=$(free_port 16817)
slurmd_port=$(free_port $((ctld_port + 1)))
if [[ ${#site[@]} -gt 0 ]]; then
  echo "slurm_test: the machine has a Slurm/munge of its own ($(
    IFS=';'
    echo "${site[*]}"
  )): running beside it, untouched, with a configuration, munge key and socket in $work and" \
    "ports $ctld_port/$slurmd_port"
fi

# munge: a key of our own, the daemon in the foreground.
dd if=/dev/urandom of="$work/munge-key/munge.key" bs=1024 count=1 status=none
chmod 0400 "$work/munge-key/munge.key"
munged --foreground --key-file="$work/munge-key/munge.key" --socket="$socket" \
  --pid-file="$work/munge-run/munged.pid" --log-file="$work/munge-lib/munged.log" \
  --seed-file="$work/munge-lib/munged.seed" > "$work/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 1 50); do
  [[ -S $socket ]] && break
  kill -0 "${pids[0]}" 2> /dev/null || break
  sleep 0.1
done
munge -n --socket="$socket" | unmunge --socket="$socket" > /dev/null 2>&1 ||
  fail "munged did not start on $socket: $(cat "$work/log/munged.out")"

# Slurm: one node, this host, all its cores; every path in $work.
host=$(hostname -s)
cpus=$(nproc)
: > "$work/etc/plugstack.conf"
cat > "$SLURM_CONF" << CONF
ClusterName=granshear-test
SlurmctldHost=$host
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
PlugStackConfig=$work/etc/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmdSpoolDir=$work/spool/slurmd
StateSaveLocation=$work/spool/slurmctld
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmUser=root
SlurmdUser=root
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -D -f "$SLURM_CONF" > "$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" > "$work/log/slurmd.out" 2>&1 &
pids+=($!)
up=0
for _ in $(seq 1 60); do
  if sinfo -h -o %T 2> /dev/null | grep -qE 'idle|mix'; then
    up=1
    break
  fi
  for pid in "${pids[@]}"; do kill -0 "$pid" 2> /dev/null || fail "a daemon (pid $pid) ended"; done
  sleep 1
done
[[ $up -eq 1 ]] || fail "the node did not become idle in 60 s: $(sinfo 2>&1)"
sinfo

# A two-case study of small specimens.
cat > "$work/study.json" << JSON
{
  "name": "slurmtest",
  "checkpoint_interval": 5,
  "base": {
    "box": {"length": 0.008, "height": 0.004, "extension_length": 0.0008},
    "shear": {"speed": 0.05, "displacement": 0.0003},
    "preparation": {"steps_per_increment": 1000, "max_equilibrium_steps": 10000},
    "consolidation": {"min_steps": 3000, "max_steps": 60000},
    "output": {"interval": 1e-5, "circle_rows": 1, "circle_cols": 2, "map_nx": 8, "map_ny": 4,
               "shear_band_half_width": 0.0005}
  },
  "samples": {"coarse": {"library": "$here/studies/samples.json", "name": "coarse", "seed": 1}},
  "matrix": [{"parameter": "sample", "values": ["coarse"]},
             {"parameter": "rolling_friction", "values": [0.0, 0.3]}]
}
JSON
cd "$work"
"$dem" study submit "$work/study.json" --slurm --results "$work/results" --threads 1 --time 00:10:00
script="$work/results/slurm/slurmtest.sbatch"
jobid=$(sbatch --parsable "$script") || fail "sbatch refused $script"
echo "submitted job array $jobid"
for _ in $(seq 1 300); do
  squeue -h -j "$jobid" 2> /dev/null | grep -q . || break
  sleep 2
done
"$dem" study collect "$work/study.json" --results "$work/results"
"$dem" study status "$work/study.json" --results "$work/results"
rows=$(($(wc -l < "$work/results/summary.csv") - 1))
if [ "$rows" -ne 2 ]; then
  cat "$work"/results/slurm/*.out >&2 || true
  fail "expected 2 finished cases in summary.csv, found $rows"
fi
echo "slurm_test: 2 passed, 0 failed (the machine's Slurm/munge state is checked on exit)"
