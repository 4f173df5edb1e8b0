#!/usr/bin/env bash
# Command-line test of scripts/bench_scaling.sh, run by ctest as
#   bash tests/cli/test_bench_scaling.sh <path-to-dem> <source-dir>
# With a stand-in for `dem bench` whose time depends on the CPU it is pinned to (10 ns on the
# first CPU, 20 on the second) and on the thread count (8 ns on two threads), the script must
# report the ideal two-thread time 1 / (1/10 + 1/20) = 6.67 ns, the efficiency 6.667 / 8 = 0.833
# and the speed-up 10 / 8 = 1.25 against the faster CPU, append one row per round, and reject
# bad arguments with exit code 2. Skipped (exit 0) on a machine with fewer than two CPUs.
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
script=$src/scripts/bench_scaling.sh
[[ -f $script ]] || { echo "FAIL: $script is missing" >&2; exit 1; }
command -v taskset > /dev/null || { echo "SKIP: no taskset"; exit 0; }
cpus=$(taskset -cp $$ | sed 's/.*: //')
if [[ $cpus != *[,-]* ]]; then
  echo "SKIP: one CPU only ($cpus)"
  exit 0
fi
first=$(sed 's/[,-].*//' <<< "$cpus")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

# The stand-in: `dem bench --threads T ...` prints a header and a row as dem bench does.
cat > fake-dem << STUB
#!/usr/bin/env bash
threads=1
while ((\$#)); do [[ \$1 == --threads ]] && threads=\$2; shift; done
mine=\$(taskset -cp \$\$ | sed 's/.*: //')
if ((threads > 1)); then ns=8; elif [[ \$mine == $first ]]; then ns=10; else ns=20; fi
echo "date,commit,host,threads,particles,steps,contacts_per_particle,candidates_per_particle,neighbor_builds,dt_s,seconds,ns_per_particle_step"
echo "2026-12-13T00:00:00Z,abc123,test,\$threads,100,10,2,2,1,1e-7,0.1,\$ns"
STUB
chmod +x fake-dem
# With two CPUs exactly the numbers above; with more, the others run at 20 ns too.
ncpu=$(taskset -cp $$ | sed 's/.*: //' | tr ',' '\n' |
  awk -F- '{ n += (NF == 2) ? $2 - $1 + 1 : 1 } END { print n }')
ideal=$(awk -v n="$ncpu" 'BEGIN { printf "%.2f", 1 / (1 / 10 + (n - 1) / 20) }')
eff=$(awk -v n="$ncpu" 'BEGIN { printf "%.3f", 1 / (1 / 10 + (n - 1) / 20) / 8 }')

rc=0
bash "$script" --rounds 3 --steps 10 --warmup 0 --dem ./fake-dem --csv out/scaling.csv \
  > run.stdout 2> run.stderr || rc=$?
if [[ $rc -eq 0 ]]; then pass "3 rounds with the stand-in: exit 0"; else fail "exit $rc: $(cat run.stderr)"; fi
if grep -q "ideal: $ideal; efficiency $eff; speed-up against the fastest cpu 1.25x" run.stdout; then
  pass "summary: ideal $ideal ns, efficiency $eff, speed-up 1.25x"
else
  fail "summary: expected ideal $ideal, efficiency $eff, speed-up 1.25x; got: $(cat run.stdout)"
fi
rows=$(($(wc -l < out/scaling.csv) - 1))
if [[ $rows -eq 3 ]] && head -1 out/scaling.csv | grep -q "^date,commit,round,cpus,cpu${first}_ns,"; then
  pass "out/scaling.csv: a header and 3 rows"
else
  fail "out/scaling.csv: expected a header and 3 rows; got: $(cat out/scaling.csv)"
fi
if awk -F, -v e="$eff" 'NR > 1 && ($2 != "abc123" || $(NF - 1) != e || $NF != "1.25") { bad = 1 }
  END { exit bad }' out/scaling.csv; then
  pass "every row: the bench's commit, efficiency $eff, speed-up 1.25"
else
  fail "rows: $(cat out/scaling.csv)"
fi
# Bad arguments: exit 2, a message, nothing appended.
for args in "--rounds 0" "--steps x" "--warmup -1" "--colour red" "--dem ./missing"; do
  rc=0
  # shellcheck disable=SC2086
  bash "$script" $args --csv out/bad.csv > /dev/null 2> bad.stderr || rc=$?
  if [[ $rc -eq 2 && -s bad.stderr && ! -e out/bad.csv ]]; then
    pass "$args: exit 2, \"$(head -c 70 bad.stderr)\""
  else
    fail "$args: exit $rc (expected 2), stderr \"$(cat bad.stderr)\""
  fi
done
if bash "$script" --help | grep -q "efficiency"; then pass "--help"; else fail "--help says nothing of the efficiency"; fi

((failures == 0)) || { echo "$failures check(s) failed" >&2; exit 1; }
