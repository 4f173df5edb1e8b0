#!/usr/bin/env bash
# Parallel efficiency of the engine on this machine, measured fairly when its cores differ in
# speed (on a shared virtual machine one vCPU can be 25 % slower than the other for minutes).
#
# Each round runs `dem bench` on one thread pinned to each CPU in turn (taskset), then on all
# CPUs, one after the other. From the single-CPU times t_c [ns/particle-step] the ideal time on
# all of them is 1 / sum_c(1 / t_c) (each CPU at its own speed, no parallel overhead); the
# efficiency is ideal / measured, and the speed-up is quoted against the fastest CPU's time.
#
# Usage: scripts/bench_scaling.sh [--rounds N] [--steps S] [--warmup W] [--dem PATH]
#                                 [--record FILE]
# Each round is reported on stderr and the medians on stdout; --record FILE (or --csv FILE) also
# appends the rounds' rows to FILE (the committed ones: --record results/bench/scaling.csv).
# Nothing is written without it (--no-append, the old spelling of that, is accepted).
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
rounds=5 steps=4000 warmup=2000 dem="$here/build/dem" csv=""
usage() { sed -n '2,15p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
while (($#)); do
  case $1 in
    --rounds) rounds=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --warmup) warmup=$2; shift 2 ;;
    --dem) dem=$2; shift 2 ;;
    --record | --csv) csv=$2; shift 2 ;;
    --no-append) shift ;;
    -h | --help) usage; exit 0 ;;
    *) echo "bench_scaling.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for v in rounds steps; do
  [[ ${!v} =~ ^[1-9][0-9]*$ ]] || {
    echo "bench_scaling.sh: --$v must be a positive integer, not '${!v}'" >&2
    exit 2
  }
done
[[ $warmup =~ ^[0-9]+$ ]] || {
  echo "bench_scaling.sh: --warmup must be a non-negative integer, not '$warmup'" >&2
  exit 2
}
[[ -x $dem ]] || { echo "bench_scaling.sh: $dem: no such executable (build first)" >&2; exit 2; }
command -v taskset > /dev/null || { echo "bench_scaling.sh: taskset (util-linux) is needed" >&2; exit 2; }

mapfile -t cpus < <(taskset -cp $$ | sed 's/.*: //' | tr ',' '\n' |
  awk -F- '{ if (NF == 2) for (c = $1; c <= $2; ++c) print c; else print $1 }')
ncpu=${#cpus[@]}
((ncpu >= 2)) || { echo "bench_scaling.sh: only one CPU available: nothing to scale" >&2; exit 2; }

# run THREADS [PREFIX...]: one bench run (PREFIX: taskset and its CPU), prints its CSV row.
run() {
  local threads=$1
  shift
  local row
  row=$("$@" "$dem" bench --threads "$threads" --steps "$steps" --warmup "$warmup" --no-append \
    2> /dev/null | tail -n 1)
  [[ $row == *,* ]] || { echo "bench_scaling.sh: $dem bench gave no result row" >&2; exit 1; }
  echo "$row"
}
ns_of() { awk -F, '{ print $NF }' <<< "$1"; }

header="date,commit,round,cpus,$(printf 'cpu%s_ns,' "${cpus[@]}")all_ns,ideal_ns,efficiency,speedup_vs_fastest"
rows=()
for ((r = 1; r <= rounds; ++r)); do
  times=()
  for c in "${cpus[@]}"; do times+=("$(ns_of "$(run 1 taskset -c "$c")")"); done
  row_all=$(run "$ncpu")
  all=$(ns_of "$row_all")
  commit=$(cut -d, -f2 <<< "$row_all")
  row=$(printf '%s\n' "${times[@]}" | awk -v all="$all" -v r="$r" -v n="$ncpu" \
    -v date="$(date -u +%Y-%m-%dT%H:%M:%SZ)" -v commit="$commit" '
    { t[NR] = $1; inv += 1 / $1; if (NR == 1 || $1 < best) best = $1 }
    END {
      ideal = 1 / inv
      line = date "," commit "," r "," n
      for (k = 1; k <= NR; ++k) line = line "," t[k]
      printf "%s,%s,%.2f,%.3f,%.2f\n", line, all, ideal, ideal / all, best / all
    }')
  rows+=("$row")
  echo "round $r: one thread on cpus ${cpus[*]}: ${times[*]}; $ncpu threads: $all" \
    "(ideal $(cut -d, -f$((ncpu + 6)) <<< "$row"), efficiency $(cut -d, -f$((ncpu + 7)) <<< "$row"))" >&2
done

# Medians over the rounds.
printf '%s\n' "${rows[@]}" | awk -F, -v n="$ncpu" -v names="${cpus[*]}" '
  function median(a, m,   i, j, x) {
    for (i = 2; i <= m; ++i) { x = a[i]; for (j = i - 1; j >= 1 && a[j] > x; --j) a[j + 1] = a[j]; a[j + 1] = x }
    return m % 2 ? a[(m + 1) / 2] : (a[m / 2] + a[m / 2 + 1]) / 2
  }
  { for (c = 1; c <= n + 4; ++c) col[c, NR] = $(4 + c) }
  END {
    m = NR
    split(names, cpu, " ")
    printf "medians over %d rounds [ns/particle-step]:", m
    for (c = 1; c <= n + 4; ++c) {
      for (k = 1; k <= m; ++k) v[k] = col[c, k]
      x = median(v, m)
      if (c <= n) printf " one thread on cpu %s: %.2f;", cpu[c], x
      else if (c == n + 1) printf " %d threads: %.2f;", n, x
      else if (c == n + 2) printf " ideal: %.2f;", x
      else if (c == n + 3) printf " efficiency %.3f;", x
      else printf " speed-up against the fastest cpu %.2fx\n", x
    }
  }'
if [[ -n $csv ]]; then
  mkdir -p "$(dirname "$csv")"
  [[ -e $csv ]] || echo "$header" > "$csv"
  printf '%s\n' "${rows[@]}" >> "$csv"
  echo "appended ${#rows[@]} rows to $csv" >&2
fi
