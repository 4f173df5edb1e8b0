#!/usr/bin/env bash
# Command-line test of scripts/reproduce.sh: the repository is not scratch space. Run by ctest as
#   bash tests/cli/test_reproduce.sh <path-to-dem> <source-dir>
# In a throw-away git repository holding this one's scripts/, studies/ and .gitignore, with a
# two-case study (GRANSHEAR_DEM: the built program, no build):
#   - without --update-repo, reproduce.sh runs the study in runs/<study>/ (figures, REPORT.md
#     there) and leaves `git status` clean: nothing tracked or untracked appears;
#   - `dem study status` from the repository's root finds that run (the same folder rule);
#   - with --update-repo, it copies the tables, time series, figures and report into
#     results/<study>/ (and writes nothing else);
#   - a bad argument exits 2.
# Skipped if /usr/bin/python3 lacks matplotlib. Runs in a temporary folder removed on exit.
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
python=/usr/bin/python3
if ! "$python" -c "import matplotlib, pandas, h5py, scipy" 2> /dev/null; then
  echo "skip: $python lacks matplotlib, pandas, h5py or scipy"
  exit 0
fi
command -v git > /dev/null || { echo "skip: no git"; exit 0; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
repo=$work/repo
mkdir -p "$repo"
cp -r "$src/scripts" "$src/studies" "$src/.gitignore" "$repo/"
rm -rf "$repo/scripts/__pycache__"
cat > "$repo/studies/mini.json" << 'EOF'
{
  "name": "mini",
  "reuse_specimens": true,
  "base": {
    "box": {"length": 0.008, "height": 0.004, "extension_length": 0.001},
    "normal_stress": 150000,
    "shear": {"speed": 0.05, "displacement": 0.0002},
    "preparation": {"steps_per_increment": 1500, "max_equilibrium_steps": 20000},
    "consolidation": {"min_steps": 4000, "max_steps": 100000},
    "output": {"interval": 1e-5, "circle_rows": 2, "circle_cols": 4, "map_nx": 40, "map_ny": 20,
               "shear_band_half_width": 0.0006}
  },
  "samples": {"coarse": {"library": "samples.json", "name": "coarse", "seed": 1}},
  "matrix": [{"parameter": "rolling_friction", "values": [0.0, 0.3]}]
}
EOF
cd "$repo"
git init -q . && git add -A && git -c user.name=t -c user.email=t@t commit -qm fixture

rc=0
GRANSHEAR_DEM=$dem timeout 600 scripts/reproduce.sh --study studies/mini.json --jobs 2 \
  > "$work/plain.log" 2>&1 || rc=$?
changes=$(git status --porcelain --untracked-files=all -- .)
if [[ $rc -eq 0 && -z $changes && -s runs/mini/REPORT.md && -s runs/mini/summary.csv ]] &&
  ls runs/mini/figures/*.png > /dev/null 2>&1; then
  pass "reproduce.sh without --update-repo: results, figures and report in runs/mini, git status clean"
else
  fail "reproduce.sh: exit $rc; git status: [$changes]; $(tail -n 5 "$work/plain.log")"
fi

rc=0
"$dem" study status studies/mini.json > "$work/status.out" 2>&1 || rc=$?
if [[ $rc -eq 0 ]] && grep -q "2 of 2 cases done" "$work/status.out"; then
  pass "dem study status from the root finds reproduce.sh's run (runs/mini)"
else
  fail "dem study status studies/mini.json: exit $rc; $(cat "$work/status.out")"
fi

rc=0
GRANSHEAR_DEM=$dem timeout 600 scripts/reproduce.sh --study studies/mini.json --update-repo \
  > "$work/update.log" 2>&1 || rc=$?
# results/<study>/ of a study other than paper and quick is git-ignored (.gitignore): the files
# are looked for, and git status must show nothing outside results/.
added=$(cd results/mini 2> /dev/null && find . -type f | sort)
if [[ $rc -eq 0 ]] && grep -qx "./summary.csv" <<< "$added" && grep -qx "./REPORT.md" <<< "$added" &&
  grep -q "^./timeseries/.*\.csv$" <<< "$added" && grep -q "^./figures/.*\.png$" <<< "$added" &&
  [[ -z $(git status --porcelain --untracked-files=all -- . ':!results') ]]; then
  pass "--update-repo: results/mini/ written ($(wc -l <<< "$added") files), nothing else"
else
  fail "--update-repo: exit $rc; results/mini: [$added]; $(tail -n 5 "$work/update.log")"
fi

rc=0
scripts/reproduce.sh --no-such-option > "$work/bad.log" 2>&1 || rc=$?
if [[ $rc -eq 2 ]] && grep -q "unknown argument" "$work/bad.log"; then
  pass "reproduce.sh --no-such-option: exit 2"
else
  fail "reproduce.sh --no-such-option: exit $rc; $(cat "$work/bad.log")"
fi

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
