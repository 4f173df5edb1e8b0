#!/usr/bin/env bash
# Command-line test of where `dem bench` writes, run by ctest as
#   bash tests/cli/test_bench_record.sh <path-to-dem> <source-dir>
# Without --record the row is only printed: nothing appears in the working folder and the source
# tree's results/bench/bench.csv keeps its bytes. With --record FILE the row is appended to FILE
# (the header first when FILE is new, not again); the run names the CPU it ran on. A few timed
# steps on the standard workload; the packing is prepared once in a temporary cache (about a
# minute on one thread).
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
mkdir here
committed=$src/results/bench/bench.csv
before=$(sha256sum < "$committed" 2> /dev/null || echo none)
bench=("$dem" bench --threads 1 --steps 20 --warmup 0 --cache "$work/cache")

rc=0
(cd here && "${bench[@]}") > plain.out 2> plain.err || rc=$?
if [[ $rc -ne 0 ]]; then
  fail "dem bench: exit code $rc: $(tail -n 3 plain.err)"
else
  row=$(grep -c '^20[0-9][0-9]-' plain.out || true)
  left=$(find here -mindepth 1 | head -n 3)
  after=$(sha256sum < "$committed" 2> /dev/null || echo none)
  if [[ $row -eq 1 && -z $left && $before == "$after" ]]; then
    pass "without --record: the row printed, nothing written (working folder, $committed)"
  else
    fail "without --record: $row printed row(s), files left: [$left], bench.csv changed: $([[ $before == "$after" ]] && echo no || echo yes)"
  fi
fi

# The CPU of the calling thread is reported (the machine's CPUs may differ in speed): pinned to
# the first CPU this process may use, the run names that CPU and one allowed CPU.
first_cpu=$(/usr/bin/python3 -c 'import os; print(min(os.sched_getaffinity(0)))')
rc=0
(cd here && taskset -c "$first_cpu" "${bench[@]}") > pinned.out 2> pinned.err || rc=$?
if [[ $rc -ne 0 ]]; then
  fail "taskset -c $first_cpu dem bench: exit code $rc: $(tail -n 3 pinned.err)"
elif grep -qx "main thread ran on cpu $first_cpu (1 cpu(s) allowed)" pinned.err; then
  pass "pinned to cpu $first_cpu: the run says it ran there"
else
  fail "pinned to cpu $first_cpu: $(grep 'main thread' pinned.err || echo 'no CPU line')"
fi

# --kernel N: the contact loop alone, N evaluations, on stderr (never a row of its own).
rc=0
(cd here && "${bench[@]}" --kernel 5) > kernel.out 2> kernel.err || rc=$?
if [[ $rc -ne 0 ]]; then
  fail "dem bench --kernel 5: exit code $rc: $(tail -n 3 kernel.err)"
elif grep -Eq '^contact loop alone, 5 evaluations of [1-9][0-9]* pairs \[ns/pair\]: fastest [0-9.]+, fastest tenth [0-9.]+, median [0-9.]+$' kernel.err; then
  pass "--kernel 5: the contact loop's times on stderr"
else
  fail "--kernel 5: $(grep 'contact loop' kernel.err || echo 'no contact loop line')"
fi

rc=0
for k in 1 2; do
  (cd here && "${bench[@]}" --record rows/bench.csv) > "rec$k.out" 2> "rec$k.err" || rc=$?
done
if [[ $rc -ne 0 ]]; then
  fail "dem bench --record: exit code $rc: $(tail -n 3 rec2.err)"
elif [[ -f here/rows/bench.csv ]]; then
  header=$(head -n 1 here/rows/bench.csv)
  lines=$(wc -l < here/rows/bench.csv)
  headers=$(grep -c '^date,' here/rows/bench.csv || true)
  printed=$(grep '^20[0-9][0-9]-' rec2.out | tail -n 1)
  if [[ $header == date,commit,* && $lines -eq 3 && $headers -eq 1 &&
    $(tail -n 1 here/rows/bench.csv) == "$printed" ]]; then
    pass "--record FILE: a header once, one row per run (the printed row)"
  else
    fail "--record FILE: $lines lines, $headers header(s): $(cat here/rows/bench.csv)"
  fi
else
  fail "--record rows/bench.csv: no file written"
fi
# --no-energy-balance: another workload than the standard one, so its row is printed but never
# appended to the --record file.
rc=0
(cd here && "${bench[@]}" --no-energy-balance --record rows/bench.csv) > noe.out 2> noe.err || rc=$?
if [[ $rc -ne 0 ]]; then
  fail "dem bench --no-energy-balance: exit code $rc: $(tail -n 3 noe.err)"
else
  lines=$(wc -l < here/rows/bench.csv)
  row=$(grep -c '^20[0-9][0-9]-' noe.out || true)
  if [[ $row -eq 1 && $lines -eq 3 ]]; then
    pass "--no-energy-balance: the row printed, not recorded"
  else
    fail "--no-energy-balance: $row printed row(s), the file has $lines lines (3 expected)"
  fi
fi

after=$(sha256sum < "$committed" 2> /dev/null || echo none)
[[ $before == "$after" ]] || fail "$committed changed during the test"

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
