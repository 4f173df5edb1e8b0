#!/usr/bin/env bash
# The C++ sources follow .clang-format (clang-format 14): fails listing the files it would change.
# Usage: bash tests/cli/test_format.sh <dem> <source-dir>
set -euo pipefail
src=$2
if ! command -v clang-format >/dev/null; then
  echo "SKIPPED: clang-format is not installed"
  exit 0
fi
bad=()
for f in "$src"/src/*.cpp "$src"/src/*.hpp "$src"/tests/*.cpp; do
  clang-format --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "FAIL: clang-format would change: ${bad[*]}"
  echo "fix with: clang-format -i ${bad[*]}"
  exit 1
fi
echo "format: every C++ file follows .clang-format"
