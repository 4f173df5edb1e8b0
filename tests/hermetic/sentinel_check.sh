#!/usr/bin/env bash
# End of the `hermetic` ctest fixture (runs after every other test of the suite): the machine's
# Slurm and munge state is what sentinel_start.sh recorded (same configuration files, same
# daemons, by pid), and the three sentinel processes are still alive; then it ends them, by pid.
# Usage: bash tests/hermetic/sentinel_check.sh STATE_DIR
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
dir=${1:?usage: sentinel_check.sh STATE_DIR}
[[ -f $dir/before.txt && -f $dir/sentinels ]] || {
  echo "FAIL: no record in $dir (did sentinel_start.sh run?)" >&2
  exit 1
}
failures=0
bash "$here/system_state.sh" > "$dir/after.txt"
if cmp -s "$dir/before.txt" "$dir/after.txt"; then
  echo "ok: the Slurm/munge configuration, state and daemons of the machine are unchanged"
else
  echo "FAIL: the machine's Slurm/munge state changed during the suite:" >&2
  diff "$dir/before.txt" "$dir/after.txt" >&2 || true
  failures=$((failures + 1))
fi
while read -r name pid; do
  if [[ $(cat "/proc/$pid/comm" 2> /dev/null) == "$name" &&
    $(readlink "/proc/$pid/exe" 2> /dev/null) == */sleep ]]; then
    echo "ok: sentinel $name (pid $pid) survived the suite"
    kill "$pid" 2> /dev/null || true
  else
    echo "FAIL: sentinel $name (pid $pid) was stopped during the suite" >&2
    failures=$((failures + 1))
  fi
done < "$dir/sentinels"
[[ $failures -eq 0 ]]
