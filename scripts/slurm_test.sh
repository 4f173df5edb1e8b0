#!/usr/bin/env bash
# End-to-end test of `dem study submit --slurm` against a real single-node Slurm on this machine:
# installs Debian's slurm-wlm and munge (as root, if missing), writes a one-node configuration,
# starts munged, slurmctld and slurmd, submits a two-case study as a job array, waits for it,
# collects, and checks that both cases finished with their summaries. Stops the daemons at the
# end. Usage: scripts/slurm_test.sh [path/to/dem]   (needs root; takes a few minutes)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dem=${1:-$here/build/dem}
# Without root or without the packages there is no Slurm to test against: a skip, said plainly.
[ "$(id -u)" -eq 0 ] || { echo "slurm_test: SKIPPED: needs root (installs and starts daemons)"; exit 0; }
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null; }; then
    echo "slurm_test: SKIPPED: could not install slurm-wlm and munge"
    exit 0
  fi
fi
work=$(mktemp -d /tmp/granshear-slurm.XXXXXX)
cleanup() {
  scancel --quiet --user=root 2>/dev/null || true
  pkill -x slurmd 2>/dev/null || true
  pkill -x slurmctld 2>/dev/null || true
  pkill -x munged 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

# munge: a key and the daemon.
mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
[ -s /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge 2>/dev/null || true
chmod 0700 /etc/munge && chmod 0400 /etc/munge/munge.key
pgrep -x munged >/dev/null || runuser -u munge -- munged --force
sleep 1

# Slurm: one node, this host, all its cores.
host=$(hostname -s)
cpus=$(nproc)
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=granshear-test
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmdSpoolDir=/var/spool/slurmd
StateSaveLocation=/var/spool/slurmctld
SlurmUser=root
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
pgrep -x slurmctld >/dev/null || slurmctld -c
pgrep -x slurmd >/dev/null || slurmd -c
for _ in $(seq 1 30); do sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mix' && break; sleep 1; done
sinfo

# A two-case study of small specimens.
cat > "$work/study.json" <<JSON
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
"$dem" study submit "$work/study.json" --slurm --results "$work/results" --threads 1 --time 00:10:00
script="$work/results/slurm/slurmtest.sbatch"
jobid=$(sbatch --parsable "$script")
echo "submitted job array $jobid"
for _ in $(seq 1 300); do
  squeue -h -j "$jobid" 2>/dev/null | grep -q . || break
  sleep 2
done
sacct -j "$jobid" 2>/dev/null || true
"$dem" study collect "$work/study.json" --results "$work/results"
"$dem" study status "$work/study.json" --results "$work/results"
rows=$(($(wc -l < "$work/results/summary.csv") - 1))
if [ "$rows" -ne 2 ]; then
  echo "slurm_test: FAILED: expected 2 finished cases in summary.csv, found $rows" >&2
  cat "$work"/results/slurm/*.out >&2 || true
  exit 1
fi
echo "slurm_test: 2 passed, 0 failed"
