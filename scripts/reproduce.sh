#!/usr/bin/env bash
# The main job, end to end: installs what is missing (as root), builds, runs the paper's study
# (15 direct shear cases, resuming whatever an earlier run left unfinished), collects the tables,
# draws the figures and writes the report, then copies the results worth keeping into
# results/<study>/ of this repository.
#
# Usage: scripts/reproduce.sh [--quick] [--jobs J] [--threads T]
#   --quick      the small demonstration study (studies/quick.json, about a minute)
#   --study FILE another study (e.g. studies/envelope-coarse.json: its envelope.csv is kept too)
# Environment: GRANSHEAR_RESULTS  where the cases run (default /var/tmp/granshear-results/<study>,
#              outside the work tree, so that a fresh checkout or an interruption loses nothing).
# Run it again after an interruption: finished cases are kept, unfinished ones resume from their
# last checkpoint.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
study="$here/studies/paper.json"
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) study="$here/studies/quick.json" ;;
    --study) study=$(realpath "$2"); shift ;;
    --jobs|--threads) args+=("$1" "$2"); shift ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "reproduce.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
"$here/scripts/setup.sh"
name=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["name"])' "$study")
results=${GRANSHEAR_RESULTS:-/var/tmp/granshear-results/$name}
echo "reproduce: study $name, results in $results"
status=0
"$here/build/dem" study run "$study" --results "$results" "${args[@]}" || status=$?
if [ "$status" -eq 130 ]; then exit 130; fi
/usr/bin/python3 "$here/scripts/figures.py" "$results"
# Repeat runs kept in the repository (results/<study>/repeat) join the report's comparison.
keep="$here/results/$name"
repeat=()
if [ -d "$keep/repeat" ]; then repeat=(--repeat "$keep/repeat"); fi
/usr/bin/python3 "$here/scripts/report.py" "$results" "${repeat[@]}"
# Keep the small results in the repository: tables, time series (thinned), figures, report.
mkdir -p "$keep/figures" "$keep/timeseries"
cp "$results"/summary.csv "$results"/cells.csv "$results"/pivot_*.csv "$results/REPORT.md" "$keep/"
cp "$results"/figures/*.png "$results"/figures/*.pdf "$keep/figures/" 2>/dev/null || true
cp "$results"/envelope.csv "$results"/envelope_points.csv "$keep/" 2>/dev/null || true
for f in "$results"/timeseries/*.csv; do
  awk 'NR == 1 || NR % 2 == 0' "$f" > "$keep/timeseries/$(basename "$f")"
done
echo "reproduce: report in $keep/REPORT.md (full outputs in $results)"
exit "$status"
