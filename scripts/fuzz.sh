#!/usr/bin/env bash
# Fuzzes the parsers: builds the libFuzzer harnesses with AddressSanitizer + UndefinedBehavior-
# Sanitizer (CMake preset `fuzz`, clang-14, folder build-fuzz/) and runs each for SECONDS, from
# its seed corpus tests/fuzz/corpus/<name>/ plus a working corpus build-fuzz/corpus/<name>/ where
# libFuzzer keeps the inputs that reach new code. Any crash, leak, sanitizer report, timeout
# (10 s for one input) or memory above 2 GB stops the harness and fails the script; the input
# that did it is kept in build-fuzz/artifacts/. Prints each harness's executions.
# Usage: scripts/fuzz.sh SECONDS [HARNESS...]   (harnesses: scene case study checkpoint; all by
#        default)   scripts/fuzz.sh --merge     (adds the working corpora's new coverage to
#                                                tests/fuzz/corpus/, minimised, for the suite's
#                                                replay test)
# Needs the packages of scripts/setup.sh, and clang-14 with libFuzzer (Debian's clang-14,
# libfuzzer-14-dev, libomp-14-dev), which it installs when run as root and missing.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=$here/build-fuzz
all=(scene case study checkpoint)
usage() {
  echo "usage: scripts/fuzz.sh SECONDS [scene|case|study|checkpoint ...] | scripts/fuzz.sh --merge" >&2
  exit 2
}
[[ $# -ge 1 ]] || usage
merge=0
if [[ $1 == --merge ]]; then
  merge=1
else
  [[ $1 =~ ^[0-9]+$ ]] || usage
  seconds=$1
fi
shift
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=("${all[@]}")
for n in "${names[@]}"; do [[ " ${all[*]} " == *" $n "* ]] || usage; done

if ! command -v clang++-14 > /dev/null ||
  ! ls /usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a > /dev/null 2>&1; then
  if [[ $(id -u) -eq 0 ]]; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends clang-14 libfuzzer-14-dev libomp-14-dev > /dev/null
  else
    echo "fuzz: needs clang-14 and libfuzzer-14-dev (run as root to install them)" >&2
    exit 1
  fi
fi
cmake --preset fuzz -S "$here" > /dev/null
jobs=$(nproc 2> /dev/null || echo 2)
cmake --build "$build" -j "$jobs" --target "${names[@]/#/fuzz_}"

# Leaks are reported (a leak fails the run); the suppressions file lists, with reasons, those
# that are not this program's.
export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export LSAN_OPTIONS="suppressions=$here/tests/sanitize/lsan.supp:print_suppressions=0"
mkdir -p "$build/artifacts"
# The harnesses parse file names relative to a folder "fuzz/" that does not exist: run them in a
# scratch folder, so that nothing they might write or read lands in the work tree.
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cd "$scratch"

if [[ $merge -eq 1 ]]; then
  for n in "${names[@]}"; do
    mkdir -p "$build/corpus/$n"
    "$build/fuzz_$n" -merge=1 "$here/tests/fuzz/corpus/$n" "$build/corpus/$n" 2>&1 | tail -n 1
  done
  exit 0
fi

status=0
summary=()
for n in "${names[@]}"; do
  mkdir -p "$build/corpus/$n"
  log=$build/fuzz_$n.log
  echo "fuzz: $n for $seconds s (log: $log)"
  rc=0
  "$build/fuzz_$n" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$build/artifacts/$n-" \
    "$build/corpus/$n" "$here/tests/fuzz/corpus/$n" > "$log" 2>&1 || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  peak=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -n 1)
  corpus=$(find "$build/corpus/$n" -type f | wc -l)
  if [[ $rc -eq 0 ]]; then
    summary+=("$n: ${execs:-?} executions in $seconds s, peak ${peak:-?} MB, $corpus inputs in its working corpus: clean")
  else
    summary+=("$n: FAILED (exit code $rc) after ${execs:-?} executions; see $log and $build/artifacts/")
    grep -E "ERROR|SUMMARY|fuzz: not an InputError|runtime error" "$log" | head -n 5 >&2 || true
    status=1
  fi
done
printf '%s\n' "${summary[@]}"
exit "$status"
