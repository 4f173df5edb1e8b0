# Shared helpers of the command-line tests; sourced by tests/cli/test_*.sh.

# cli_args "$@": the two arguments every test takes (<path-to-dem> <source-dir>); sets `dem`
# (absolute: the tests work in temporary folders) and `src`.
cli_args() {
  if [[ $# -ne 2 ]]; then
    echo "usage: $0 <path-to-dem> <source-dir>" >&2
    exit 2
  fi
  dem=$(realpath -- "$1")
  src=$(realpath -- "$2")
  [[ -x "$dem" ]] || { echo "FAIL: $dem is not an executable" >&2; exit 1; }
}

# Failures are counted (each script exits non-zero at the end if any), passes only reported.
failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}
pass() {
  echo "ok: $*"
}

# expect_rejected NAME EXPECT INPUT_FILE OUTPUT_PATH EXIT_CODE STDERR_FILE
# Checks what every rejected input must give: exit code 2, a message naming the input file and
# EXPECT (the JSON path), and no output folder.
expect_rejected() {
  local name=$1 expect=$2 file=$3 out=$4 rc=$5 err=$6 ok=1
  if [[ $rc -ne 2 ]]; then
    fail "$name: exit code $rc, expected 2"
    ok=0
  fi
  if ! grep -qF -- "$expect" "$err"; then
    fail "$name: stderr does not name \"$expect\"; it says: $(cat "$err")"
    ok=0
  fi
  if ! grep -qF -- "$(basename "$file")" "$err"; then
    fail "$name: stderr does not name the file $(basename "$file"); it says: $(cat "$err")"
    ok=0
  fi
  if [[ -e "$out" ]]; then
    fail "$name: the output folder $out was created"
    ok=0
  fi
  if [[ $ok -eq 1 ]]; then pass "$name: exit 2, \"$expect\" on stderr, nothing created"; fi
}
