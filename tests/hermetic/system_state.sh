#!/usr/bin/env bash
# Prints what a test must never change on the machine: the pids of the running Slurm and munge
# daemons (by process name, leaving out this project's own: the sentinel processes, which are
# /bin/sleep under another name, see sentinel_start.sh, and the daemons of a run of
# scripts/slurm_test.sh, whose command lines name its granshear-slurm.* folder), then the Slurm
# and munge configuration folders (every entry with its type, mode, owner, size and mtime, and
# every file's sha256; "absent" for a folder that does not exist), and their state and log folders too when no such
# daemon runs (a running daemon writes there itself). Two calls give the same text iff nothing
# there changed.
# Usage: bash tests/hermetic/system_state.sh
set -euo pipefail
daemons=$(
  for name in slurmctld slurmd slurmdbd slurmstepd munged; do
    for pid in $(pgrep -x "$name" 2> /dev/null || true); do
      exe=$(readlink "/proc/$pid/exe" 2> /dev/null || true)
      [[ $exe == */sleep ]] && continue  # a sentinel, not a daemon of the machine
      # An ended process not yet reaped by its parent is no daemon either.
      [[ $(cut -d' ' -f3 "/proc/$pid/stat" 2> /dev/null) == [ZX] ]] && continue
      # Nor one of scripts/slurm_test.sh's own (another run of it, all in its temporary folder:
      # named on the daemons' command lines, the job steps' working folder).
      tr '\0' ' ' < "/proc/$pid/cmdline" 2> /dev/null | grep -q 'granshear-slurm\.' && continue
      [[ $(readlink "/proc/$pid/cwd" 2> /dev/null) == */granshear-slurm.* ]] && continue
      echo "$name $pid"
    done
  done | sort
)
echo "== daemons"
[[ -n $daemons ]] && echo "$daemons"
listing() {
  local d
  for d in "$@"; do
    if [[ -e $d ]]; then
      echo "== $d"
      find "$d" -printf '%p %y %m %u:%g %s %T@\n' 2> /dev/null | sort
      find "$d" -type f -print0 2> /dev/null | sort -z | xargs -0 -r sha256sum 2> /dev/null || true
    else
      echo "== $d absent"
    fi
  done
}
listing /etc/slurm /etc/slurm-llnl /etc/munge
state_dirs=(/var/spool/slurmctld /var/spool/slurmd /var/spool/slurm /var/log/slurm /var/log/munge
  /var/lib/munge /run/munge /run/slurm)
if [[ -z $daemons ]]; then
  listing "${state_dirs[@]}"
else
  echo "== ${state_dirs[*]}: not compared (a daemon of the machine runs and writes there)"
fi
