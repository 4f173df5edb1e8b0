#!/usr/bin/env bash
# Start of the `hermetic` ctest fixture, which every test of the suite requires (so it runs
# first): records the machine's Slurm and munge state (system_state.sh) and starts three sentinel
# processes named slurmctld, slurmd and munged (/bin/sleep through a symbolic link of that name,
# so that `pgrep -x`/`pkill -x munged` would find them as a daemon of the machine). After the
# suite, sentinel_check.sh verifies that the state is the same and that the sentinels are alive:
# a test that wrote under /etc/slurm or /etc/munge, or stopped daemons by name, fails it.
# Usage: bash tests/hermetic/sentinel_start.sh STATE_DIR
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
dir=${1:?usage: sentinel_start.sh STATE_DIR}
# A previous run's sentinels (if its check never ran) are ours: end them by their recorded pids.
if [[ -f $dir/sentinels ]]; then
  while read -r name pid; do
    [[ $(readlink "/proc/$pid/exe" 2> /dev/null) == */sleep ]] && kill "$pid" 2> /dev/null || true
    : "$name"
  done < "$dir/sentinels"
fi
rm -rf "$dir"
mkdir -p "$dir/bin"
bash "$here/system_state.sh" > "$dir/before.txt"
sleep_bin=$(command -v sleep)
: > "$dir/sentinels"
for name in slurmctld slurmd munged; do
  ln -s "$sleep_bin" "$dir/bin/$name"
  # Detached (own session, no inherited output), so that ctest does not wait for it; it ends by
  # itself after two hours if the check never runs.
  setsid bash -c 'echo "$1 $$" >> "$2"; exec "$3" 7200' _ "$name" "$dir/sentinels" \
    "$dir/bin/$name" < /dev/null > /dev/null 2>&1 &
done
for _ in $(seq 1 100); do
  [[ $(wc -l < "$dir/sentinels") -eq 3 ]] && break
  sleep 0.05
done
ok=1
while read -r name pid; do
  for _ in $(seq 1 100); do
    [[ $(cat "/proc/$pid/comm" 2> /dev/null) == "$name" ]] && break
    sleep 0.05
  done
  if [[ $(cat "/proc/$pid/comm" 2> /dev/null) == "$name" ]] && pgrep -x "$name" | grep -qx "$pid"; then
    echo "sentinel $name: pid $pid (found by pgrep -x $name)"
  else
    echo "FAIL: sentinel $name (pid $pid) is not running under that name" >&2
    ok=0
  fi
done < "$dir/sentinels"
[[ $(wc -l < "$dir/sentinels") -eq 3 ]] || { echo "FAIL: not all sentinels started" >&2; ok=0; }
echo "recorded the Slurm/munge state of the machine in $dir/before.txt:"
grep '^==' "$dir/before.txt"
sed -n '/^== daemons/,/^==/p' "$dir/before.txt" | grep -v '^==' | sed 's/^/  daemon of the machine: /' || true
[[ $ok -eq 1 ]]
