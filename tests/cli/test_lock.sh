#!/usr/bin/env bash
# Command-line test of `dem run`'s lock on its --out folder and of its Ctrl-C, run by ctest as
#   bash tests/cli/test_lock.sh <path-to-dem> <source-dir>
# A run of the small case (sheared ten times slower than studies/cases/small-coarse.json, so that
# it lasts some seconds) holds the lock of its --out folder: a second `dem run` into the same
# folder exits 4 at once, saying which process holds it. SIGINT (Ctrl-C) to the first run: it
# exits 130 saying that the case stopped at its checkpoint and that the same command resumes it;
# the same command then resumes and finishes (exit 0) with the summary written.
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
python=/usr/bin/python3
work=$(mktemp -d)
bg=""
cleanup() {
  [[ -n $bg ]] && kill -KILL "$bg" 2> /dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
cd "$work"
scale=${GRANSHEAR_TEST_TIME_SCALE:-1}

"$python" - "$src/studies/cases/small-coarse.json" > case.json << 'EOF'
import json, os, sys
c = json.load(open(sys.argv[1]))
c["sample"]["library"] = os.path.join(os.path.dirname(os.path.abspath(sys.argv[1])),
                                      c["sample"]["library"])
c["shear"]["speed"] = 0.005
c["name"] = "long"
print(json.dumps(c))
EOF

# The first run, in the background (dem itself, so that the signal reaches it).
"$dem" run case.json --out out --threads 1 --checkpoint-interval 0.2 > first.out 2> first.err &
bg=$!
# Wait until it has written its first checkpoint (it holds the lock; its signal handler is set).
for _ in $(seq 1 $((300 * scale))); do
  [[ -f out/checkpoint.h5 ]] && break
  sleep 0.1
done
if ! [[ -f out/checkpoint.h5 ]]; then
  fail "the first run wrote no checkpoint in 30 s: $(cat first.err)"
  exit 1
fi

rc=0
timeout $((30 * scale)) "$dem" run case.json --out out --threads 1 > second.out 2> second.err ||
  rc=$?
if [[ $rc -eq 4 ]] && grep -qF "is being run into out by process $bg on " second.err; then
  pass "a second dem run into the same folder: exit 4, $(cut -c1-100 second.err)"
else
  fail "second dem run: exit $rc (expected 4); stderr: $(cat second.err)"
fi
kill -0 "$bg" 2> /dev/null || fail "the first run did not survive the second's attempt"

# Ctrl-C: SIGINT to the first run.
kill -INT "$bg"
rc=0
wait "$bg" || rc=$?
bg=""
if [[ $rc -eq 130 ]] && grep -qF "stopped by signal 2" first.err &&
  grep -qF "checkpoint" first.err && grep -qF "run the same command again to resume" first.err; then
  pass "SIGINT: exit 130, $(grep -F 'stopped by signal' first.err | cut -c1-110)"
else
  fail "SIGINT: exit $rc (expected 130); stderr: $(tail -n 3 first.err)"
fi
[[ -f out/summary.json ]] && fail "the interrupted run wrote summary.json (it ended before the signal?)"

rc=0
timeout $((300 * scale)) "$dem" run case.json --out out --threads 1 --quiet > third.out \
  2> third.err || rc=$?
if [[ $rc -eq 0 && -f out/summary.json ]]; then
  pass "the same command resumes and finishes"
else
  fail "resume: exit $rc; $(cat third.err)"
fi

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
