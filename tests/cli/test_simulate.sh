#!/usr/bin/env bash
# Command-line test of `dem simulate` (and the help of every subcommand), run by ctest as
#   bash tests/cli/test_simulate.sh <path-to-dem> <source-dir>
# It checks the promises of docs/scene-format.md: a valid scene writes every documented output
# with the documented headers; a bad scene exits with code 2, names the JSON path on stderr and
# creates nothing; the examples run. All checks run; every failure is listed, then the exit code
# is 1. Runs in a temporary folder that is removed on exit; takes a few seconds.
set -euo pipefail
# Before any cd: the helpers sit beside this script.
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

cli_args "$@"
[[ -d "$src/examples" ]] || { echo "FAIL: $src/examples is not a folder" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"


python=/usr/bin/python3
have_python=0
[[ -x "$python" ]] && have_python=1

# --- a valid scene -----------------------------------------------------------------------------
# Two disks above a floor, no damping of free flight; 0.05 s of simulated time.
cat > valid.json <<'EOF'
{
  "description": "CLI test: two disks fall onto a floor",
  "contact": {
    "ball_ball": {"normal_stiffness": 1.0e6, "shear_stiffness": 1.0e6},
    "ball_wall": {"normal_stiffness": 1.0e6, "shear_stiffness": 1.0e6, "friction": 0.3}
  },
  "local_damping": 0.0,
  "gravity": [0.0, -9.81],
  "walls": [{"name": "floor", "from": [-0.1, 0.0], "to": [0.1, 0.0]}],
  "particles": [
    {"position": [-0.02, 0.012], "radius": 0.01},
    {"position": [0.02, 0.015], "radius": 0.012, "velocity": [-0.1, 0.0]}
  ],
  "duration": 0.05,
  "output_interval": 0.01
}
EOF
n_particles=2
duration=0.05
output_interval=0.01

rc=0
"$dem" simulate valid.json --out out_valid --threads 1 --quiet > valid.stdout 2> valid.stderr || rc=$?
if [[ $rc -ne 0 ]]; then
  fail "valid scene: exit code $rc, expected 0; stderr: $(cat valid.stderr)"
else
  pass "valid scene exits 0"
fi

for f in particles.csv walls.csv energy.csv final.h5 final.xdmf config.resolved.json \
         provenance.json; do
  if [[ -s out_valid/$f ]]; then pass "valid scene wrote $f"; else fail "valid scene: out_valid/$f missing or empty"; fi
done
if compgen -G "out_valid/*.tmp" > /dev/null; then
  fail "valid scene left temporary files: $(ls out_valid/*.tmp)"
fi

check_header() {  # file, expected first line
  local got
  got=$(head -n 1 "$1" 2> /dev/null | tr -d '\r') || true
  if [[ "$got" == "$2" ]]; then
    pass "$1 header is $2"
  else
    fail "$1: header is \"$got\", expected \"$2\""
  fi
}
check_header out_valid/particles.csv "time_s,id,x_m,y_m,vx_m_per_s,vy_m_per_s,omega_rad_per_s,theta_rad"
check_header out_valid/walls.csv "time_s,wall,fx_N_per_m,fy_N_per_m"
check_header out_valid/energy.csv "time_s,kinetic_J_per_m,strain_J_per_m,friction_J_per_m,rolling_J_per_m,damping_J_per_m,work_J_per_m"

if [[ -s out_valid/particles.csv ]]; then
  # Rows at t = 0 (one per particle) and at the final time, which is the first multiple of dt at or
  # after the duration: duration <= t_end < duration + output_interval.
  awk -F, -v n="$n_particles" -v T="$duration" -v dT="$output_interval" '
    NR == 1 { next }
    { rows[$1]++; if (NR == 2) first = $1; last = $1 }
    END {
      bad = 0
      if (first + 0 != 0) { print "first output time is " first ", expected 0"; bad = 1 }
      if (rows[first] != n) { print rows[first] " rows at t = " first ", expected " n; bad = 1 }
      if (!(last + 0 >= T * (1 - 1e-9) && last + 0 < T + dT)) {
        print "last output time is " last ", expected in [" T ", " T + dT ")"; bad = 1
      }
      if (rows[last] != n) { print rows[last] " rows at t = " last ", expected " n; bad = 1 }
      exit bad
    }' out_valid/particles.csv > particles.check || true
  if [[ -s particles.check ]]; then
    fail "particles.csv: $(tr '\n' ';' < particles.check)"
  else
    pass "particles.csv has $n_particles rows at t = 0 and at the final time"
  fi
fi

if [[ -s out_valid/final.h5 ]]; then
  if [[ $have_python -eq 1 ]] && "$python" -c 'import h5py' 2> /dev/null; then
    if msg=$("$python" - out_valid/final.h5 "$n_particles" <<'EOF' 2>&1
import sys
import h5py
with h5py.File(sys.argv[1], "r") as f:
    shape = f["/particles/position"].shape
    want = (int(sys.argv[2]), 3)
    if shape != want:
        sys.exit(f"/particles/position has shape {shape}, expected {want}")
EOF
    ); then
      pass "final.h5: /particles/position is $n_particles x 3"
    else
      fail "final.h5: $msg"
    fi
  else
    echo "skip: h5py is not importable with $python; final.h5 not opened"
  fi
fi

# --- bad scenes: exit code 2, the JSON path on stderr, no output folder --------------------------
# Every case is the valid base with one thing wrong.
bb='"ball_ball": {"normal_stiffness": 1.0e6}'
bw='"ball_wall": {"normal_stiffness": 1.0e6}'
walls='"walls": [{"from": [-1, 0], "to": [1, 0]}]'
one='"particles": [{"position": [0, 0.02], "radius": 0.01}]'
times='"duration": 0.01, "output_interval": 0.005'

bad() {  # name, text expected on stderr (the JSON path), scene text
  local name=$1 expect=$2 out="out_bad_$1"
  printf '%s\n' "$3" > "bad_$name.json"
  local rc=0
  "$dem" simulate "bad_$name.json" --out "$out" --threads 1 --quiet > "bad_$name.stdout" \
    2> "bad_$name.stderr" || rc=$?
  expect_rejected "$name" "$expect" "bad_$name.json" "$out" "$rc" "bad_$name.stderr"
}

bad malformed_json "malformed JSON" "{\"contact\": {$bb, $bw}, $one, $times"
bad unknown_key "/densty: unknown key" "{\"densty\": 2670, $one, $times}"
bad unknown_nested_key "/contact/ball_ball/frction: unknown key" \
  "{\"contact\": {\"ball_ball\": {\"frction\": 0.5}}, $one, $times}"
bad density_string "/density:" "{\"density\": \"2670\", $one, $times}"
bad density_zero "/density:" "{\"density\": 0, $one, $times}"
bad radius_zero "/particles/0/radius:" \
  "{\"particles\": [{\"position\": [0, 0], \"radius\": 0}], $times}"
bad radius_negative "/particles/1/radius:" \
  "{\"particles\": [{\"position\": [0, 0], \"radius\": 0.01}, {\"position\": [0.1, 0], \"radius\": -0.01}], $times}"
bad stiffness_zero "/contact/ball_ball/normal_stiffness:" \
  "{\"contact\": {\"ball_ball\": {\"normal_stiffness\": 0}}, $one, $times}"
bad stiffness_negative "/contact/ball_wall/shear_stiffness:" \
  "{\"contact\": {\"ball_wall\": {\"shear_stiffness\": -1e6}}, $walls, $one, $times}"
bad friction_negative "/contact/ball_wall/friction:" \
  "{\"contact\": {\"ball_wall\": {\"friction\": -0.1}}, $walls, $one, $times}"
bad rolling_friction_negative "/contact/ball_ball/rolling_friction:" \
  "{\"contact\": {\"ball_ball\": {\"rolling_friction\": -0.1}}, $one, $times}"
bad wall_degenerate "/walls/1:" \
  "{\"walls\": [{\"from\": [-1, 0], \"to\": [1, 0]}, {\"from\": [0.5, 0.5], \"to\": [0.5, 0.5]}], $one, $times}"
bad duration_zero "/duration:" "{$one, \"duration\": 0, \"output_interval\": 0.005}"
bad duration_negative "/duration:" "{$one, \"duration\": -1, \"output_interval\": 0.005}"
bad output_interval_zero "/output_interval:" "{$one, \"duration\": 0.01, \"output_interval\": 0}"
bad output_interval_negative "/output_interval:" \
  "{$one, \"duration\": 0.01, \"output_interval\": -0.005}"
bad timestep_both "/timestep:" "{\"timestep\": {\"safety\": 0.5, \"fixed\": 1e-5}, $one, $times}"
bad particles_csv_missing "/particles:" "{\"particles\": \"no_such_file.csv\", $times}"
printf 'x,y,radius\n0,0,0.01\n' > bad_header.csv
bad particles_csv_bad_header "/particles:" "{\"particles\": \"bad_header.csv\", $times}"
if ! grep -qF 'unknown column "radius"' bad_particles_csv_bad_header.stderr; then
  fail "particles_csv_bad_header: stderr does not name the bad column: $(cat bad_particles_csv_bad_header.stderr)"
fi

# A scene file that does not exist: exit 2 too, and nothing created.
rc=0
"$dem" simulate no_such_scene.json --out out_missing --quiet 2> missing.stderr || rc=$?
if [[ $rc -eq 2 ]] && grep -qF no_such_scene.json missing.stderr && [[ ! -e out_missing ]]; then
  pass "missing scene file: exit 2, file named, nothing created"
else
  fail "missing scene file: exit code $rc (expected 2), stderr: $(cat missing.stderr)"
fi

# --- help ----------------------------------------------------------------------------------------
check_help() {  # description, text the usage must contain, command...
  local what=$1 expect=$2
  shift 2
  local rc=0
  "$@" > help.stdout 2> help.stderr || rc=$?
  if [[ $rc -ne 0 ]]; then
    fail "$what: exit code $rc, expected 0"
  elif ! grep -q "Usage:" help.stdout || ! grep -qF -- "$expect" help.stdout; then
    fail "$what: no usage with \"$expect\" on stdout: $(cat help.stdout)"
  else
    pass "$what exits 0 and prints usage"
  fi
}
check_help "dem --help" "simulate" "$dem" --help
check_help "dem simulate --help" "--out" "$dem" simulate --help
check_help "dem bench --help" "--steps" "$dem" bench --help

# --- the examples run --------------------------------------------------------------------------
for scene in "$src"/examples/*.json; do
  name=$(basename "$scene" .json)
  rc=0
  "$dem" simulate "$scene" --out "out_example_$name" --threads 1 --quiet 2> "example_$name.stderr" \
    || rc=$?
  if [[ $rc -eq 0 && -s out_example_$name/final.h5 ]]; then
    pass "examples/$name.json runs"
  else
    fail "examples/$name.json: exit code $rc: $(cat "example_$name.stderr")"
  fi
done
if [[ $have_python -eq 1 && -f "$src/examples/make_pour_particles.py" ]]; then
  if "$python" "$src/examples/make_pour_particles.py" > pour_particles.csv &&
    cmp -s pour_particles.csv "$src/examples/pour_particles.csv"; then
    pass "examples/pour_particles.csv is what make_pour_particles.py writes"
  else
    fail "examples/pour_particles.csv differs from the output of make_pour_particles.py"
  fi
fi

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
