#!/usr/bin/env bash
# Command-line test of the bounds before work (src/input_bounds.hpp): inputs that are valid by the
# schema but imply absurd work are refused at once, by `dem run`, `dem simulate` and `dem study
# run` (every case of the study), with exit code 2, a message giving the estimate and the limit,
# and nothing written; each refusal must come within 30 s (a bound: a runaway would be killed)
# and stay under 1 GB of memory (peak resident size from /usr/bin/time, else a 1 GB address-space
# limit where no sanitizer needs more). The limits can be raised: --max-particles and
# --max-steps, and a study's keys max_particles / max_steps, which `study run` passes on to its
# cases when they come from its command line.
# Run by ctest as: bash tests/cli/test_bounds.sh <path-to-dem> <source-dir>; a few seconds.
set -euo pipefail
# shellcheck source=tests/cli/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
cli_args "$@"
library="$src/studies/samples.json"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

have_time=0
[[ -x /usr/bin/time ]] && have_time=1
sanitized=0
ldd "$dem" 2> /dev/null | grep -qE 'lib(a|ub|l)san' && sanitized=1
now_ms() {
  local t=${EPOCHREALTIME//[!0-9]/}
  echo $((10#$t / 1000))
}

# refused NAME "EXPECTED TEXT" OUT -- COMMAND...: exit 2, EXPECTED on stderr, OUT not created,
# within 30 s and 1 GB.
refused() {
  local name=$1 expect=$2 out=$3 rc=0 t0 ms kb=''
  shift 4
  t0=$(now_ms)
  if [[ $have_time -eq 1 ]]; then
    /usr/bin/time -o "$name.mem" -f %M timeout 30 "$@" > "$name.stdout" 2> "$name.stderr" || rc=$?
    kb=$(tail -n 1 "$name.mem")
  elif [[ $sanitized -eq 0 ]]; then
    (ulimit -v 1048576 && exec timeout 30 "$@") > "$name.stdout" 2> "$name.stderr" || rc=$?
  else
    timeout 30 "$@" > "$name.stdout" 2> "$name.stderr" || rc=$?
  fi
  ms=$(($(now_ms) - t0))
  local ok=1
  [[ $rc -eq 2 ]] || { fail "$name: exit code $rc, expected 2; $(cat "$name.stderr")"; ok=0; }
  grep -qF -- "$expect" "$name.stderr" ||
    { fail "$name: stderr does not say \"$expect\": $(cat "$name.stderr")"; ok=0; }
  [[ ! -e $out ]] || { fail "$name: $out was created"; ok=0; }
  if [[ -n $kb ]] && ((kb > 1048576)); then
    fail "$name: peak memory $kb kB, over 1 GB"
    ok=0
  fi
  [[ $ok -eq 1 ]] && pass "$name: exit 2 in $ms ms${kb:+, peak memory $((kb / 1024)) MB}, nothing written: $(head -c 300 "$name.stderr")"
  return 0
}

case_file() {  # name, JSON members after the sample
  printf '{"sample": {"library": "%s", "name": "coarse"}%s}\n' "$library" "${2:+, $2}" > "$1.json"
}

# --- cases: disks, steps, rows --------------------------------------------------------------------
case_file h6000 '"box": {"height": 6000}'
refused box_height_6000 "implies about 1.19e+09 disks, more than the limit of 4e+06" out_h6000 -- \
  "$dem" run h6000.json --out out_h6000 --quiet
case_file h1e308 '"box": {"height": 1e308}'
refused box_height_1e308 "implies about inf disks, more than the limit of 4e+06" out_h1e308 -- \
  "$dem" run h1e308.json --out out_h1e308 --quiet
# Disks of 0.9-1 um in the default 45 x 20 mm box: about 1.1e9.
printf '{"sample": {"gradation_mm": [[0.0009, 0], [0.001, 100]]}}\n' > g1e9.json
refused gradation_1e9_disks "implies about 1.08e+09 disks" out_g1e9 -- \
  "$dem" run g1e9.json --out out_g1e9 --quiet
# 2 mm of shear at 6 nm/s with a step of 5.1e-7 s (safety 0.45, the coarse sand's smallest disk):
# 6.5e11 steps.
case_file s1e12 '"shear": {"speed": 6e-9}'
refused shear_1e12_steps "/shear: displacement 0.002 m at 6e-09 m/s with a time step of about 5.1e-07 s: implies about 6.54e+11 time steps, more than the limit of 1e+09" \
  out_s1e12 -- "$dem" run s1e12.json --out out_s1e12 --quiet
case_file cons '"consolidation": {"max_steps": 1e12}'
refused consolidation_max_steps "/consolidation/max_steps: implies about 1e+12 time steps" \
  out_cons -- "$dem" run cons.json --out out_cons --quiet
# A target after confinement beyond the gradation's limits (docs/densities.md): refused before any
# confinement, with the reachable range; the same in a study (every case checked first).
printf '{"sample": {"library": "%s", "name": "coarse", "void_ratio_limits": [0.1933, 0.2645]}, "preparation": {"target_porosity": 0.15}}\n' \
  "$library" > target15.json
refused target_unreachable "/preparation/target_porosity: porosity 0.1500 after confinement is out of the gradation's reach: 0.1620 to 0.2092" \
  out_target15 -- "$dem" run target15.json --out out_target15 --quiet
printf '{"name": "t", "base": {"preparation": {"target_relative_density": 0.5}}, "samples": {"coarse": {"library": "%s"}}, "matrix": [{"parameter": "rolling_friction", "values": [0, 0.4]}]}\n' \
  "$library" > target_study.json
refused study_target_without_limits "(case coarse-mur0)/preparation/target_relative_density: needs sample.void_ratio_limits" \
  res_target -- "$dem" study run target_study.json --results res_target
case_file prep '"preparation": {"expansion_increments": 100000, "steps_per_increment": 1e8}'
refused preparation_steps "/preparation: expansion_increments x steps_per_increment: implies about 1e+13" \
  out_prep -- "$dem" run prep.json --out out_prep --quiet
case_file map '"output": {"map_nx": 100000, "map_ny": 100000}'
refused map_rows "porosity_map.csv (2 states x map_nx x map_ny): implies about 2e+10 rows" \
  out_map -- "$dem" run map.json --out out_map --quiet
# (rows never outnumber steps: 1e8 steps of shear, a row at each)
case_file rows '"shear": {"speed": 6e-5}, "output": {"interval": 1e-13}'
refused timeseries_rows "timeseries.csv (shear displacement / interval): implies about" \
  out_rows -- "$dem" run rows.json --out out_rows --quiet
# Porosity 0.9999 with disks placed at 0.001 of their radius: a grid of 1.8e9 cells for one disk.
case_file grid '"preparation": {"placement_radius_factor": 0.001}'
sed -i 's/"name": "coarse"}/"name": "coarse", "porosity": 0.9999}/' grid.json
refused placement_grid "the placement grid of the box (cells of 7e-07 m: placement_radius_factor x Dmax) has about 1.84e+09 cells" \
  out_grid -- "$dem" run grid.json --out out_grid --quiet
# The limits are settable: with --max-steps 2e12, 1e12 steps of shear pass the step bound (the
# case is then refused for a bound checked after it, so that nothing runs).
case_file s1e12map '"shear": {"speed": 6e-9}, "output": {"map_nx": 100000, "map_ny": 100000}'
refused steps_bound_first "implies about 6.54e+11 time steps" out_s1e12map -- \
  "$dem" run s1e12map.json --out out_s1e12map --quiet
refused raised_steps_limit "porosity_map.csv (2 states x map_nx x map_ny)" out_s1e12map -- \
  "$dem" run s1e12map.json --out out_s1e12map --quiet --max-steps 2e12
# A box of 6000 m with --max-particles 2e9 passes the disk bound (then the snapshot bound).
refused raised_particle_limit "peak.h5, rewritten at each new peak (rows x disks): implies writing about 9.78e+13 bytes" \
  out_h6000b -- "$dem" run h6000.json --out out_h6000b --quiet --max-particles 2e9

# --- a box that cannot hold the sample's grains -------------------------------------------------
# At least 2 of the largest grains (Dmax 0.7 mm) in the height of each half and 4 along the box.
short='"shear": {"speed": 0.05, "displacement": 0.0001}'
case_file tinybox "\"box\": {\"length\": 0.002, \"height\": 0.001, \"extension_length\": 0.001}, $short"
refused box_too_small "cannot hold the sample's grains (Dmax 0.7 mm)" out_tinybox -- \
  "$dem" run tinybox.json --out out_tinybox --quiet
grep -qF "the smallest box that can is 2.8 x 2.8 mm" box_too_small.stderr ||
  fail "box_too_small: the message does not name the smallest box: $(cat box_too_small.stderr)"
case_file lowplane "\"box\": {\"length\": 0.01, \"height\": 0.004, \"shear_plane_fraction\": 0.2, \"extension_length\": 0.001}, $short"
refused shear_plane_too_low "the smallest box that can is 2.8 x 7 mm" out_lowplane -- \
  "$dem" run lowplane.json --out out_lowplane --quiet
# Boxes at and just above the smallest run: to the end or to a diagnostic (exit 0 or 3), never a
# crash (a signal) or a hang.
for dims in "0.0028 0.0028" "0.003 0.0029" "0.004 0.0028"; do
  read -r l h <<< "$dims"
  case_file "edge_$l" "\"box\": {\"length\": $l, \"height\": $h, \"extension_length\": 0.001}, $short, \"consolidation\": {\"max_steps\": 60000}"
  rc=0
  timeout 120 "$dem" run "edge_$l.json" --out "out_edge_$l" --quiet > /dev/null 2> "edge_$l.err" || rc=$?
  if [[ $rc -eq 0 || $rc -eq 3 ]]; then
    pass "a box of $l x $h m (the smallest that holds the coarse sand): exit $rc"
  else
    fail "a box of $l x $h m: exit $rc (a signal, a hang or an error): $(tail -c 300 "edge_$l.err")"
  fi
done

# --- scenes ---------------------------------------------------------------------------------------
scene() {  # name, particles (JSON), duration, output interval
  printf '{"contact": {"ball_ball": {"normal_stiffness": 1e6, "shear_stiffness": 1e6}},
  "particles": %s, "duration": %s, "output_interval": %s}\n' "$2" "$3" "$4" > "$1.json"
}
scene long '[{"position": [0, 0], "radius": 0.01}]' 1e9 1
refused scene_steps "/duration: 1e+09 s with a time step of" out_long -- \
  "$dem" simulate long.json --out out_long --quiet
# (outputs never outnumber steps: 3e8 steps of 3.2e-4 s, an output at each)
scene outputs '[{"position": [0, 0], "radius": 0.01}, {"position": [0.1, 0], "radius": 0.01}]' 1e5 1e-9
refused scene_rows "particles.csv" out_outputs -- "$dem" simulate outputs.json --out out_outputs --quiet
# A CSV of 12 disks against a limit of 10: refused at its 11th disk, while reading.
{
  echo "x,y,r"
  for k in $(seq 1 12); do echo "$((k * 3))e-2,0,0.01"; done
} > many.csv
scene many '"many.csv"' 0.01 0.001
refused scene_csv_particles "many.csv: line 12: implies about 11 disks, more than the limit of 10" \
  out_many -- "$dem" simulate many.json --out out_many --quiet --max-particles 10
scene inline '[{"position": [0, 0], "radius": 0.01}, {"position": [0.1, 0], "radius": 0.01}]' 0.01 0.001
refused scene_json_particles "/particles: implies about 2 disks, more than the limit of 1" \
  out_inline -- "$dem" simulate inline.json --out out_inline --quiet --max-particles 1

# --- studies: every case, the study's keys, the command line passed on to the cases ------------
base='"box": {"length": 0.008, "height": 0.004, "extension_length": 0.001},
    "shear": {"speed": 0.05, "displacement": 0.0003},
    "preparation": {"steps_per_increment": 1000, "max_equilibrium_steps": 10000},
    "consolidation": {"min_steps": 3000, "max_steps": 60000},
    "output": {"interval": 1e-5, "circle_rows": 1, "circle_cols": 2, "map_nx": 8, "map_ny": 4,
               "shear_band_half_width": 0.0005}'
study() {  # name, extra top-level members, matrix
  printf '{"name": "%s", %s "base": {%s},
  "samples": {"coarse": {"library": "%s", "name": "coarse", "seed": 1}},
  "matrix": %s}\n' "$1" "$2" "$base" "$library" "$3" > "$1.json"
}
study heights '' '[{"parameter": "box.height", "values": [0.004, 6000]}]'
refused study_case_disks "(case coarse-height6000)" res_heights -- \
  "$dem" study run heights.json --results res_heights --quiet
study speeds '' '[{"parameter": "shear_speed", "values": [0.05, 1e-12]}]'
refused study_case_steps "(case coarse-v1e-12)/shear" res_speeds -- \
  "$dem" study run speeds.json --results res_speeds --quiet
# The study's own key: its 8 x 4 mm cases (about 145 disks) are beyond max_particles 100...
study keyed '"max_particles": 100,' '[{"parameter": "rolling_friction", "values": [0, 0.3]}]'
refused study_key_limit "more than the limit of 100" res_keyed -- \
  "$dem" study run keyed.json --results res_keyed --quiet
# ... the command line overrides the key, and `study run` passes it on to each case's process
# (which loads the study again: without the option it would refuse the case, exit code 2).
rc=0
timeout 120 "$dem" study run keyed.json --results res_keyed2 --quiet --jobs 2 --threads 1 \
  --max-particles 1000 > keyed2.stdout 2> keyed2.stderr || rc=$?
if [[ $rc -eq 0 ]] && grep -q '"state": "done"' res_keyed2/coarse-mur0/status.json &&
  grep -q '"state": "done"' res_keyed2/coarse-mur0.3/status.json; then
  pass "study run --max-particles 1000 over the key max_particles 100: both cases done"
else
  fail "study run --max-particles 1000: exit code $rc; $(cat keyed2.stdout keyed2.stderr \
    res_keyed2/*/log.txt 2> /dev/null)"
fi
study keyed_steps '"max_steps": 1000,' '[{"parameter": "rolling_friction", "values": [0]}]'
refused study_key_steps "more than the limit of 1e+03 per stage" res_keyed_steps -- \
  "$dem" study status keyed_steps.json --results res_keyed_steps
printf '{"name": "bad", "max_particles": -1, "base": {%s}, "samples": {"coarse": {"library": "%s", "name": "coarse"}}, "matrix": [{"parameter": "seed", "values": [1]}]}\n' \
  "$base" "$library" > badkey.json
refused study_key_negative "/max_particles: must be > 0" res_badkey -- \
  "$dem" study run badkey.json --results res_badkey --quiet

# --- what the project ships is within the bounds --------------------------------------------------
# (the examples and studies/cases/ run in test_simulate.sh and test_run.sh; the studies load here)
rc=0
for f in "$src"/studies/*.json; do
  grep -q '"matrix"' "$f" || continue  # a study (samples.json is a library)
  timeout 60 "$dem" study status "$f" --results "$work/status_$(basename "$f" .json)" \
    > status.stdout 2> status.stderr || rc=$?
  if [[ $rc -eq 0 ]]; then
    pass "$(basename "$f"): every case within the default bounds"
  else
    fail "$(basename "$f"): study status exit code $rc: $(cat status.stderr)"
  fi
  rc=0
done

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all checks passed"
