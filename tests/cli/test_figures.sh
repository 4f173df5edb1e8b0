#!/usr/bin/env bash
# Command-line test of the figures and the report, run by ctest as
#   bash tests/cli/test_figures.sh <path-to-dem> <source-dir>
# It runs the quick study (studies/quick.json, 15 small cases, about a minute on two cores),
# then scripts/figures.py and scripts/report.py on its results, and checks that every figure
# exists as PNG and PDF, that each PNG is a valid, non-blank image of the size documented in
# scripts/figures.py, and that REPORT.md has every section, none of them empty, a verdict for each
# conclusion of the paper and working figure links. All checks run; every failure is listed, then
# the exit code is 1. Skipped (exit 0) only if matplotlib cannot be imported. Runs in a temporary
# folder that is removed on exit.
set -euo pipefail
# Before any cd: the helpers sit beside this script.
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
python=/usr/bin/python3
[[ -f "$src/studies/quick.json" ]] ||
  { echo "FAIL: $src/studies/quick.json is missing" >&2; exit 1; }
for script in figures.py report.py; do
  [[ -f "$src/scripts/$script" ]] || { echo "FAIL: $src/scripts/$script is missing" >&2; exit 1; }
done
if ! "$python" -c "import matplotlib" 2> /dev/null; then
  echo "SKIP: matplotlib is not importable by $python (apt-get install python3-matplotlib)"
  exit 0
fi
"$python" -c "import numpy, pandas, h5py" ||
  { echo "FAIL: $python needs numpy, pandas and h5py (python3-numpy, -pandas, -h5py)" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
results="$work/quick"

# --- the study ---------------------------------------------------------------------------------
start=$SECONDS
if ! "$dem" study run "$src/studies/quick.json" --results "$results" --jobs 2 --quiet \
  > "$work/study.log" 2>&1; then
  echo "FAIL: dem study run studies/quick.json failed; its output:" >&2
  tail -n 30 "$work/study.log" >&2
  exit 1
fi
pass "dem study run studies/quick.json ($((SECONDS - start)) s)"
for f in study.json summary.csv; do
  [[ -s "$results/$f" ]] || fail "the study wrote no $f"
done

# --- the figures -------------------------------------------------------------------------------
if "$python" "$src/scripts/figures.py" "$results" > "$work/figures.log" 2>&1; then
  pass "scripts/figures.py"
else
  fail "scripts/figures.py exited with an error: $(tail -n 20 "$work/figures.log")"
fi
grep -q "files written" "$work/figures.log" || fail "scripts/figures.py printed no list of files"

# stem width height: the sizes documented in scripts/figures.py for 3 samples x 5 mu_r at 150 dpi
expected="fig04_shear_stress 1800 600
fig05_peak_shear_stress 960 660
fig07_vertical_displacement 1800 600
fig08_final_vertical_disp 960 660
fig09_coordination 1800 600
fig10_final_coordination 960 660
fig11_force_chains 2520 1020
fig12_fabric_roses 1920 1290
fig13_porosity_maps 2520 1020"
while read -r stem width height; do
  png="$results/figures/$stem.png"
  pdf="$results/figures/$stem.pdf"
  if [[ ! -s "$pdf" ]]; then
    fail "$stem.pdf is missing or empty"
  elif [[ $(head -c 5 "$pdf") != "%PDF-" ]]; then
    fail "$stem.pdf does not start with %PDF-"
  else
    pass "$stem.pdf"
  fi
  if [[ ! -s "$png" ]]; then
    fail "$stem.png is missing or empty"
    continue
  fi
  # Header: signature, IHDR width and height; then decode it and require more than one colour.
  if msg=$("$python" - "$png" "$width" "$height" 2>&1 << 'EOF'
import struct, sys
import matplotlib.image
path, width, height = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with open(path, "rb") as f:
    head = f.read(24)
if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
    sys.exit("not a PNG file")
w, h = struct.unpack(">II", head[16:24])
if (w, h) != (width, height):
    sys.exit(f"size {w} x {h}, expected {width} x {height}")
img = matplotlib.image.imread(path)
if img.shape[0] != h or img.shape[1] != w:
    sys.exit(f"decoded size {img.shape[1]} x {img.shape[0]} differs from the header")
if img[..., :3].std() < 0.01:
    sys.exit("the image is blank (one colour)")
EOF
  ); then
    pass "$stem.png is a ${width} x ${height} image"
  else
    fail "$stem.png: $msg"
  fi
done <<< "$expected"

# --- the report --------------------------------------------------------------------------------
report="$results/REPORT.md"
if "$python" "$src/scripts/report.py" "$results" --paper-study-file "$src/studies/paper.json" \
  > "$work/report.log" 2>&1; then
  pass "scripts/report.py"
else
  fail "scripts/report.py exited with an error: $(tail -n 20 "$work/report.log")"
fi
if [[ ! -s "$report" ]]; then
  fail "REPORT.md is missing or empty"
else
  headings="# Reproduction report: study \`quick\`
## Setup
### Parameters
### Specimens
### Differences from the paper's setup
## Run time and machine
## Tables
### summary.csv
## Figures
## The paper's conclusions against the data
### Verdicts at a glance
### Abstract
### Conclusion 1: rolling resistance and shear strength
### Conclusion 2: dilatancy, coordination and the samples
### Conclusion 3: force chains, fabric and porosity
## Notes on the data"
  while read -r heading; do
    if grep -qxF -- "$heading" "$report"; then
      pass "REPORT.md has '$heading'"
    else
      fail "REPORT.md lacks the heading '$heading'"
    fi
  done <<< "$headings"
  # No heading may be followed directly by another heading (blank lines aside), or end the file.
  empty=$(awk '/^#/ { if (h != "" && !body) print h; h = $0; body = 0; next }
               NF { body = 1 }
               END { if (h != "" && !body) print h }' "$report")
  if [[ -n "$empty" ]]; then
    fail "REPORT.md has empty sections: $(echo "$empty" | tr '\n' ';')"
  else
    pass "no empty section in REPORT.md"
  fi
  verdicts=$(grep -cE '^\*\*Section verdict: (reproduced|partly reproduced|not reproduced)\*\*' \
    "$report" || true)
  if [[ $verdicts -eq 4 ]]; then
    pass "4 section verdicts"
  else
    fail "REPORT.md has $verdicts section verdicts (reproduced / partly / not), expected 4"
  fi
  claims=$(grep -cE '^\*\*Verdict: (reproduced|partly reproduced|not reproduced)\.\*\*' \
    "$report" || true)
  if [[ $claims -ge 10 ]]; then
    pass "$claims claim verdicts"
  else
    fail "REPORT.md has $claims claim verdicts, expected at least 10"
  fi
  grep -q "not evaluated" "$report" && fail "REPORT.md has claims 'not evaluated' on full data"
  reasons=$(grep -c '^Likely reason' "$report" || true)
  negatives=$(grep -cE '^\*\*Verdict: (partly reproduced|not reproduced)\.\*\*' "$report" || true)
  if [[ $reasons -eq $negatives ]]; then
    pass "a likely reason for each of the $negatives verdicts short of 'reproduced'"
  else
    fail "REPORT.md gives $reasons likely reasons for $negatives verdicts short of 'reproduced'"
  fi
  grep -q "sum of wall_seconds" "$report" || fail "REPORT.md lacks the run time of the matrix"
  grep -q "^Machine: .*cores (nproc)" "$report" || fail "REPORT.md lacks the machine"
  links=$(grep -oE '\]\(figures/[^)]+\.(png|pdf)\)' "$report" | sed 's/^](//; s/)$//' || true)
  nlinks=$(echo "$links" | grep -c . || true)
  [[ $nlinks -eq 18 ]] || fail "REPORT.md links $nlinks figure files, expected 18 (9 PNG, 9 PDF)"
  while read -r link; do
    [[ -z "$link" || -s "$results/$link" ]] || fail "REPORT.md links $link, which does not exist"
  done <<< "$links"
fi

# --- repeat runs: one case "run again" with a peak 10 % higher ----------------------------------
repeat="$work/repeat"
case_id=$(basename "$(dirname "$(ls "$results"/*/summary.json | head -n 1)")")
mkdir -p "$repeat/$case_id"
cp "$results/$case_id/provenance.json" "$repeat/$case_id/" 2>/dev/null || true
"$python" - "$results/$case_id/summary.json" "$repeat/$case_id/summary.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
s["peak_shear_stress_kPa"] *= 1.1
json.dump(s, open(sys.argv[2], "w"))
EOF
if "$python" "$src/scripts/report.py" "$results" --paper-study-file "$src/studies/paper.json" \
  --out "$work/REPORT-repeat.md" --repeat "$repeat" > "$work/report-repeat.log" 2>&1; then
  if grep -q "^## Repeat runs" "$work/REPORT-repeat.md" &&
    grep -E "^\| $case_id \|" "$work/REPORT-repeat.md" | grep -qF "(+10.0 %)"; then
    pass "the repeat section shows the +10.0 % peak of $case_id"
  else
    fail "the repeat section lacks $case_id with +10.0 %: $(grep -A6 '^## Repeat' "$work/REPORT-repeat.md")"
  fi
else
  fail "report.py --repeat exited with an error: $(tail -n 5 "$work/report-repeat.log")"
fi
if "$python" "$src/scripts/report.py" "$results" --out "$work/REPORT-bad.md" \
  --repeat "$work/no-such-folder" > "$work/report-bad.log" 2>&1; then
  fail "report.py accepted a --repeat folder that does not exist"
elif [[ -e "$work/REPORT-bad.md" ]]; then
  fail "report.py wrote a report although its --repeat folder does not exist"
else
  pass "report.py rejects a missing --repeat folder and writes nothing"
fi

if [[ $failures -gt 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
