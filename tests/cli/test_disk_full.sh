#!/usr/bin/env bash
# A full disk during a case: a clear error, a non-zero exit code, and no half-written file (no
# summary, no partial snapshot or checkpoint under a final or temporary name); the last complete
# checkpoint stays usable. Needs root to mount a tiny tmpfs; skipped (said plainly) otherwise.
# Usage: bash tests/cli/test_disk_full.sh <dem> <source-dir>
set -euo pipefail
dem=$1
src=$2
if [ "$(id -u)" -ne 0 ]; then
  echo "SKIPPED: needs root to mount a small tmpfs"
  exit 0
fi
mnt=$(mktemp -d)
# The tmpfs is unmounted on every exit path (end, failure, SIGINT, SIGTERM): the run is ended
# first (by its pid), lazily if something still holds the mount; the folder is removed only once
# nothing is mounted on it.
run_pid=''
cleanup() {
  if [ -n "$run_pid" ]; then kill -KILL "$run_pid" 2>/dev/null || true; wait "$run_pid" 2>/dev/null || true; fi
  if mountpoint -q "$mnt"; then umount "$mnt" 2>/dev/null || umount -l "$mnt" 2>/dev/null || true; fi
  mountpoint -q "$mnt" || rmdir "$mnt" 2>/dev/null || true
  rm -f "$mnt.err"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
if ! mount -t tmpfs -o size=300k tmpfs "$mnt" 2>/dev/null; then
  echo "SKIPPED: cannot mount a tmpfs here"
  exit 0
fi
failures=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}
set +e
"$dem" run "$src/studies/cases/small-coarse.json" --out "$mnt/c" --threads 1 --quiet \
  >/dev/null 2>"$mnt.err" &
run_pid=$!
wait "$run_pid"
code=$?
run_pid=''
err=$(cat "$mnt.err")
rm -f "$mnt.err"
set -e
[ "$code" -ne 0 ] || fail "a run on a full disk exited 0"
echo "$err" | grep -q "disk full" || fail "the error does not say the disk is full: $err"
[ ! -e "$mnt/c/summary.json" ] || fail "summary.json was written on a full disk"
for f in "$mnt"/c/*.tmp*; do
  [ -e "$f" ] && fail "a temporary file was left behind: $f"
done
/usr/bin/python3 - "$mnt/c/checkpoint.h5" <<'PY' || fail "the remaining checkpoint does not open"
import sys
try:
    import h5py
except ImportError:
    sys.exit(0)
with h5py.File(sys.argv[1], "r") as f:
    assert "state" in f and "particles" in f["state"]
PY
if [ "$failures" -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "disk full: clear error (exit $code), no partial files, checkpoint intact"
