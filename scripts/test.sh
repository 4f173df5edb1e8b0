#!/usr/bin/env bash
# Builds granshear (installing missing Debian packages when run as root) and runs the default
# test suite: the unit, physics and regression tiers (the opt-in `validation` tier is left out).
# Usage: scripts/test.sh [extra ctest arguments]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/scripts/setup.sh"
jobs=$(nproc 2>/dev/null || echo 2)
cd "$here/build"
ctest --output-on-failure -j "$jobs" -LE validation "$@"
