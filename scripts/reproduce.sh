#!/usr/bin/env bash
# The main job, end to end: installs what is missing (as root), builds, runs the paper's study
# (15 direct shear cases, resuming whatever an earlier run left unfinished), collects the tables,
# draws the figures and writes the report, all in the results folder. The repository is not
# written to (beyond build/ and the git-ignored runs/) unless --update-repo asks for it.
#
# Usage: scripts/reproduce.sh [--quick | --study FILE] [--jobs J] [--threads T] [--update-repo]
#   --quick        the small demonstration study (studies/quick.json, about a minute)
#   --study FILE   any study file (docs/study-format.md; e.g. studies/envelope-coarse.json, whose
#                  envelope.csv is kept too)
#   --update-repo  also copy the results worth keeping (tables, thinned time series, figures,
#                  report) into results/<study>/ of this repository, replacing what is there
# Results folder: runs/<study> in the repository (git-ignored): the folder `dem study run`,
# `status` and `collect` use by default when run from the repository's root, so that
#   build/dem study status studies/paper.json
# shows this run's progress. GRANSHEAR_RESULTS=DIR runs in DIR instead (then give the study
# commands --results DIR).
# Run it again after an interruption: finished cases are kept, unfinished ones resume from their
# last checkpoint.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
study="$here/studies/paper.json"
args=()
update=0
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) study="$here/studies/quick.json" ;;
    --study)
      [ $# -ge 2 ] || { echo "reproduce.sh: --study needs a file" >&2; exit 2; }
      study=$(realpath -- "$2"); shift ;;
    --jobs|--threads)
      [ $# -ge 2 ] || { echo "reproduce.sh: $1 needs a value" >&2; exit 2; }
      args+=("$1" "$2"); shift ;;
    --update-repo) update=1 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "reproduce.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[ -f "$study" ] || { echo "reproduce.sh: no study file $study" >&2; exit 2; }
# GRANSHEAR_DEM: an already built program (the tests use it to skip the build).
if [ -n "${GRANSHEAR_DEM:-}" ]; then
  dem=$GRANSHEAR_DEM
else
  "$here/scripts/setup.sh" --program-only
  dem="$here/build/dem"
fi
name=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["name"])' "$study")
results=${GRANSHEAR_RESULTS:-$here/runs/$name}
echo "reproduce: study $name, results in $results"
status=0
"$dem" study run "$study" --results "$results" "${args[@]}" || status=$?
if [ "$status" -eq 130 ] || [ "$status" -eq 2 ]; then exit "$status"; fi
/usr/bin/python3 "$here/scripts/figures.py" "$results"
# A cyclic study (docs/cyclic.md): its cases' cycles in one table, per cell and cycle, and a figure.
if compgen -G "$results/*/cycles.csv" > /dev/null; then
  /usr/bin/python3 "$here/scripts/cycles.py" "$results"
fi
# Repeat runs kept in the repository (results/<study>/repeat) join the report's comparison.
keep="$here/results/$name"
repeat=()
if [ -d "$keep/repeat" ]; then repeat=(--repeat "$keep/repeat"); fi
/usr/bin/python3 "$here/scripts/report.py" "$results" "${repeat[@]}"
if [ "$update" -eq 1 ]; then
  # The small results in the repository: tables, time series (every other row), figures, report.
  mkdir -p "$keep/figures" "$keep/timeseries"
  shopt -s nullglob  # pivots only with two dimensions or more, envelope.csv with normal stresses
  cp "$results"/summary.csv "$results"/cells.csv "$results"/pivot_*.csv "$results"/envelope*.csv \
    "$results"/multi_stage_envelope*.csv "$results"/cycles*.csv \
    "$results/REPORT.md" "$keep/"
  cp "$results"/figures/*.png "$results"/figures/*.pdf "$keep/figures/"
  for f in "$results"/timeseries/*.csv; do
    awk 'NR == 1 || NR % 2 == 0' "$f" > "$keep/timeseries/$(basename "$f")"
  done
  echo "reproduce: report in $results/REPORT.md, copied into $keep (see git status)"
else
  echo "reproduce: report in $results/REPORT.md (the repository is unchanged; --update-repo" \
    "copies the results into $keep)"
fi
exit "$status"
