#!/usr/bin/env bash
# The main job: installs what is missing (as root), builds, and runs the direct shear study.
# For now it runs the small demonstration case; the paper's study follows with the study
# orchestrator.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/scripts/setup.sh"
out=${GRANSHEAR_RESULTS:-$here/results/demo}
"$here/build/dem" run "$here/studies/cases/small-coarse.json" --out "$out/small-coarse"
echo "results in $out/small-coarse (summary.json, timeseries.csv, snapshots)"
