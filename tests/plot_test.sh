#!/usr/bin/env bash
# scripts/plot.py end to end: two short geometric runs of the CLI, plotted alone and in a
# small compare output folder that this script writes by hand (table.csv and runs.csv as
# `tcmpc-ibvs compare` writes them; one envelope scenario of six made-up starts). Checks that
# every expected PNG is written and is a real picture (PNG signature, > 10 kB, IHDR size),
# that the same input gives the same bytes, and that missing inputs exit non-zero.
# Usage: tests/plot_test.sh CLI SOURCE_DIR   (PYTHON: the python3 with matplotlib)
set -euo pipefail
CLI=${1:?usage: plot_test.sh CLI SOURCE_DIR}
SRC=${2:?usage: plot_test.sh CLI SOURCE_DIR}
PY=${PYTHON:-/usr/bin/python3}
[[ -x $PY ]] || PY=python3
PLOT=("$PY" "$SRC/scripts/plot.py")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() {
  echo "plot_test: FAIL: $*" >&2
  failures=$((failures + 1))
}

if ! "$PY" -c 'import matplotlib' 2>/dev/null; then
  echo "plot_test: FAIL: $PY has no matplotlib: apt-get install python3-matplotlib" \
    "(scripts/setup.sh installs it)" >&2
  exit 1
fi

# A PNG: signature, size, and width x height from the IHDR chunk (at least 600 x 400).
check_png() {
  local f=$1
  if [[ ! -f $f ]]; then
    fail "$f was not written"
    return
  fi
  local size
  size=$(stat -c %s "$f")
  ((size > 10240)) || fail "$f has $size bytes (expected > 10 kB)"
  local dims
  if ! dims=$("$PY" - "$f" <<'EOF'
import struct, sys
d = open(sys.argv[1], "rb").read(33)
if d[:8] != b"\x89PNG\r\n\x1a\n" or d[12:16] != b"IHDR":
    sys.exit("not a PNG (signature or IHDR)")
w, h = struct.unpack(">II", d[16:24])
print(w, h)
sys.exit(0 if w >= 600 and h >= 400 else f"{w} x {h} px is too small")
EOF
  ); then
    fail "$f: not a real PNG"
    return
  fi
  echo "plot_test: ok $(basename "$f") ($size bytes, ${dims/ / x } px)"
}

# Two runs of 4 s: TC-MPC with the filter, IBVS without (its own steps.csv has no prediction).
OUT=$tmp/cmp
A=runs/nominal/TC-MPC+KF/seed-1
B="runs/nominal/IBVS (no KF)/seed-1"
"$CLI" simulate --camera-mode geometric --seed 1 --duration 4 --no-timing -q --out "$OUT/$A"
"$CLI" simulate --camera-mode geometric --seed 1 --duration 4 --no-timing -q \
  --controller ibvs --no-kf --out "$OUT/$B"

# One run (default output RUN_DIR/plot.png), and two stacked (-o).
"${PLOT[@]}" "$OUT/$A" >/dev/null || fail "plot.py RUN_DIR exited $?"
check_png "$OUT/$A/plot.png"
"${PLOT[@]}" "$OUT/$A" "$OUT/$B" -o "$tmp/stacked.png" >/dev/null ||
  fail "plot.py RUN_DIR RUN_DIR -o exited $?"
check_png "$tmp/stacked.png"

# The compare folder: scenario nominal (the two runs) and an envelope of six starts per
# variant (only the representative seed's folder exists; the others are only rows).
cat >"$OUT/runs.csv" <<EOF
scenario,variant,seed,dir,status,exit_code,success,convergence_time_s,settling_time_s,rmse_error,rmse_joint,gate_crossed,distance_m,lateral_m,vertical_m,yaw_deg,pixel_noise_px,dropout_rate
nominal,TC-MPC+KF,1,$A,ok,0,1,2.2,3.1,0.50,0.80,1,,,,,,
nominal,IBVS (no KF),1,$B,ok,0,0,,,0.70,0.90,0,,,,,,
envelope,TC-MPC+KF,1,$A,ok,0,1,2.2,3.1,0.50,0.80,1,2.5,0.5,0.3,-20,0.3,0
envelope,TC-MPC+KF,2,runs/envelope/TC-MPC+KF/seed-2,ok,0,1,2.6,3.4,0.55,0.82,1,3.1,-0.9,0.1,12,0.3,0.1
envelope,TC-MPC+KF,3,runs/envelope/TC-MPC+KF/seed-3,ok,0,0,,,0.90,1.10,0,2.0,1.4,-0.2,45,0.5,0
envelope,TC-MPC+KF,4,runs/envelope/TC-MPC+KF/seed-4,failed,2,0,,,,,0,3.5,-1.2,0.4,-50,0.3,0.2
envelope,TC-MPC+KF,5,runs/envelope/TC-MPC+KF/seed-5,ok,0,1,3.0,3.9,0.60,0.85,1,1.8,0.1,0.0,5,0.4,0
envelope,TC-MPC+KF,6,runs/envelope/TC-MPC+KF/seed-6,ok,0,1,2.4,3.2,0.52,0.81,1,2.7,-0.3,-0.3,-30,0.3,0.1
envelope,IBVS (no KF),1,$B,ok,0,1,3.4,3.4,0.70,0.90,1,2.5,0.5,0.3,-20,0.3,0
envelope,IBVS (no KF),2,runs/envelope/IBVS (no KF)/seed-2,ok,0,0,,,0.95,1.20,0,3.1,-0.9,0.1,12,0.3,0.1
envelope,IBVS (no KF),3,runs/envelope/IBVS (no KF)/seed-3,ok,0,0,,,1.10,1.30,0,2.0,1.4,-0.2,45,0.5,0
envelope,IBVS (no KF),4,runs/envelope/IBVS (no KF)/seed-4,ok,0,0,,,1.20,1.40,0,3.5,-1.2,0.4,-50,0.3,0.2
envelope,IBVS (no KF),5,runs/envelope/IBVS (no KF)/seed-5,ok,0,1,3.8,3.8,0.72,0.91,1,1.8,0.1,0.0,5,0.4,0
envelope,IBVS (no KF),6,runs/envelope/IBVS (no KF)/seed-6,ok,0,1,3.6,3.6,0.71,0.90,1,2.7,-0.3,-0.3,-30,0.3,0.1
EOF
{
  echo "scenario,variant,runs,failed,success,success_rate,convergence_time_s_mean,convergence_time_s_std,convergence_time_s_n,rmse_error_mean,rmse_error_std,rmse_joint_mean,rmse_joint_std,settling_time_s_mean,settling_time_s_std,oscillation_hz_mean,oscillation_hz_std,input_violations_mean,state_violations_mean,tag_out_of_view_frames_mean,softened_steps_mean,frames_coasted_mean,gate_crossed,gate_runs,qp_solve_us_median_mean,qp_solve_us_p99_mean,representative_seed"
  echo "nominal,TC-MPC+KF,1,0,1,1,2.2,,1,0.50,,0.80,,3.1,,1.2,,0,0,0,10,3,1,1,0,0,1"
  echo "nominal,IBVS (no KF),1,0,0,0,,,0,0.70,,0.90,,,,2.0,,0,0,0,0,0,0,1,0,0,1"
  echo "envelope,TC-MPC+KF,6,1,4,0.6667,2.55,0.34,4,0.634,0.16,0.876,0.13,3.4,0.36,1.1,0.2,0,0,3,8,4,4,6,0,0,1"
  echo "envelope,IBVS (no KF),6,0,3,0.5,3.6,0.2,3,0.897,0.21,1.068,0.22,3.6,0.2,2.1,0.4,0,0,6,0,0,3,6,0,0,1"
} >"$OUT/table.csv"

"${PLOT[@]}" compare "$OUT" >"$tmp/compare.log" 2>&1 || {
  cat "$tmp/compare.log" >&2
  fail "plot.py compare exited non-zero"
}
for f in bars_nominal bars_envelope run_nominal_TC-MPC+KF run_nominal_IBVS_no_KF \
  run_envelope_TC-MPC+KF run_envelope_IBVS_no_KF velocity_nominal velocity_envelope \
  envelope_envelope; do
  check_png "$OUT/plots/$f.png"
done
n=$(find "$OUT/plots" -name '*.png' | wc -l)
((n == 9)) || fail "compare wrote $n PNGs, expected 9"
# --scenario: that scenario's plots again, byte for byte the same; the others untouched.
mkdir "$tmp/first"
cp "$OUT"/plots/*_nominal*.png "$tmp/first/"
rm "$OUT"/plots/*_nominal*.png "$OUT/plots/bars_envelope.png"
"${PLOT[@]}" compare "$OUT" --scenario nominal >/dev/null || fail "compare --scenario exited $?"
[[ ! -f $OUT/plots/bars_envelope.png ]] || fail "compare --scenario nominal wrote envelope's"
for f in "$tmp"/first/*.png; do
  cmp -s "$f" "$OUT/plots/$(basename "$f")" ||
    fail "$(basename "$f"): the same input plotted twice gives other bytes"
done

# Missing inputs: non-zero with a message
expect_error() {
  local what=$1
  shift
  if "${PLOT[@]}" "$@" >/dev/null 2>"$tmp/err"; then
    fail "$what: exit 0"
  elif [[ ! -s $tmp/err ]]; then
    fail "$what: no message"
  fi
}
expect_error "missing run folder" "$tmp/no-such-run"
mkdir "$tmp/empty"
expect_error "run folder without steps.csv" "$tmp/empty"
expect_error "missing compare folder" compare "$tmp/no-such-out"
expect_error "compare folder without table.csv" compare "$tmp/empty"
expect_error "unknown scenario" compare "$OUT" --scenario nope

if ((failures)); then
  echo "plot_test: $failures check(s) failed" >&2
  exit 1
fi
echo "plot_test: all checks passed"
