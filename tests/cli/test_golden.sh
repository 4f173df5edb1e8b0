#!/usr/bin/env bash
# Golden state hashes: committed numbers stay those of the build. Run by ctest as
#   bash tests/cli/test_golden.sh <path-to-dem> <source-dir>
# The small case studies/cases/small-coarse.json, run on 1 and on 2 threads, must end in the state
# whose hash is in tests/golden/goldens.json (scripts/update_goldens.py check-case: the final.h5
# particles and walls, bit for bit), and the numbers of the worked example in docs/case-format.md
# must be those of that run. Its summary.json and provenance.json record the commit of the build
# (that of `dem --version`). A change that moves the bits fails here until
# scripts/update_goldens.py has updated the goldens, the docs and results/quick. (The quick
# study's summary is checked against its golden by tests/cli/test_figures.sh, which runs it.)
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
python=/usr/bin/python3
if ! "$python" -c 'import h5py, numpy' 2> /dev/null; then
  echo "skip: $python with h5py and numpy is needed to hash the states"
  exit 0
fi
golden="$src/scripts/update_goldens.py"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

for t in 1 2; do
  rc=0
  timeout 300 "$dem" run "$src/studies/cases/small-coarse.json" --out "out$t" --threads "$t" \
    --quiet 2> "run$t.stderr" || rc=$?
  if [[ $rc -ne 0 ]]; then
    fail "small-coarse.json on $t thread(s): exit code $rc: $(cat "run$t.stderr")"
    continue
  fi
  if "$python" "$golden" check-case "out$t" > "check$t.out" 2> "check$t.err"; then
    pass "$t thread(s): $(cat "check$t.out")"
  else
    fail "$t thread(s): $(cat "check$t.err")"
  fi
done

# The commit of the build in the outputs.
commit=$("$dem" --version | sed -n 's/.*(\(.*\)).*/\1/p')
if [[ -f out1/summary.json ]]; then
  got=$("$python" -c 'import json,sys; s=json.load(open(sys.argv[1])); print(s.get("commit"), s.get("version"))' out1/summary.json)
  prov=$("$python" -c 'import json,sys; print(json.load(open(sys.argv[1])).get("commit"))' out1/provenance.json)
  if [[ -n $commit && $got == "$commit "* && $prov == "$commit" ]]; then
    pass "summary.json and provenance.json record the commit $commit"
  else
    fail "commit: dem --version says \"$commit\", summary.json \"$got\", provenance.json \"$prov\""
  fi
fi

# A state that differs in one bit is caught (the check can fail).
if [[ -f out1/final.h5 ]]; then
  cp -r out1 moved
  "$python" - moved/final.h5 << 'PY'
import sys
import h5py
import numpy as np
with h5py.File(sys.argv[1], "r+") as f:
    v = f["particles/velocity"]
    a = v[...]
    a[0, 0] = np.nextafter(a[0, 0], np.inf)
    v[...] = a
PY
  if ! "$python" "$golden" check-case moved > /dev/null 2> moved.err &&
    grep -q "state hash" moved.err; then
    pass "one ulp of one velocity fails the check: $(head -c 120 moved.err)"
  else
    fail "a velocity moved by one ulp: $(cat moved.err)"
  fi
fi

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
