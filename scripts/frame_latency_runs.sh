#!/usr/bin/env bash
# Settling of `live --device sim:// --arm` with a delayed camera, per-frame latency against
# a fixed one (docs/filter.md, "Per-frame latency"): for each case and seed one real-time
# run, then a table of the summaries' settling and convergence times (measured error) and
# the median image age. The runs are real time: run them one after another, on a machine
# that is not saturated, or the frame rate (and so the result) drops.
#
#   scripts/frame_latency_runs.sh [-b BINARY] [-s "1 2 3"] [-d DURATION_S] [-o DIR] [-c "CASE..."]
set -euo pipefail

bin=build/bin/tcmpc-ibvs
seeds="1 2 3"
duration=10
out=runs/frame-latency
only=""
while getopts "b:s:d:o:c:" opt; do
  case $opt in
    b) bin=$OPTARG ;;
    s) seeds=$OPTARG ;;
    d) duration=$OPTARG ;;
    o) out=$OPTARG ;;
    c) only=$OPTARG ;;
    *) echo "usage: $0 [-b BINARY] [-s SEEDS] [-d DURATION_S] [-o DIR] [-c CASES]" >&2; exit 2 ;;
  esac
done

# name | sim:// query | config overrides
cases=(
  "jitter_per_frame|camera_delay=20,80|"
  "fixed50_told|camera_delay=50,50|--set kf.latency=fixed --set kf.latency_s=0.05"
  "jitter_untold|camera_delay=20,80|--set kf.latency=fixed --set kf.latency_s=0"
  "jitter_fixed50|camera_delay=20,80|--set kf.latency=fixed --set kf.latency_s=0.05"
  "fixed50_per_frame|camera_delay=50,50|"
)

port=14800
for c in "${cases[@]}"; do
  IFS='|' read -r name query sets <<<"$c"
  if [[ -n $only && " $only " != *" $name "* ]]; then continue; fi
  for seed in $seeds; do
    port=$((port + 1))
    dir=$out/$name/seed$seed
    rm -rf "$dir"
    # shellcheck disable=SC2086  # $sets is a list of flags
    "$bin" live --device "sim://?$query" --px4 "udp://127.0.0.1:$port" --arm \
      --duration "$duration" --set "sim.seed=$seed" $sets -q --out "$dir"
  done
done

python3 - "$out" <<'EOF'
import csv, json, pathlib, statistics, sys
root = pathlib.Path(sys.argv[1])
print(f"{'case':20} {'seed':>5} {'settling_s':>10} {'converged_s':>11} {'age_ms_med':>10} {'fps':>5}")
for case in sorted(p for p in root.iterdir() if p.is_dir()):
    settle = []
    for run in sorted(case.iterdir()):
        s = json.loads((run / "summary.json").read_text())
        rows = list(csv.DictReader(open(run / "steps.csv")))
        ages = [float(r["image_age_ms"]) for r in rows if r["image_age_ms"]]
        fps = len(rows) / (float(rows[-1]["t"]) - float(rows[0]["t"]))
        st, cv = s.get("settling_time_s"), s.get("convergence_time_s")
        settle.append(st if st is not None else float("inf"))
        fmt = lambda x: "never" if x is None else f"{x:.2f}"
        print(f"{case.name:20} {run.name[4:]:>5} {fmt(st):>10} {fmt(cv):>11} "
              f"{statistics.median(ages):10.1f} {fps:5.1f}")
    print(f"{case.name:20} {'mean':>5} {statistics.mean(settle):10.2f}")
    if len(settle) > 1:
        print(f"{case.name:20} {'med':>5} {statistics.median(settle):10.2f}  sd {statistics.stdev(settle):.3f}")
# Paired by seed against fixed50_told: settling is quantised to a frame (33 ms) and varies
# by several frames from seed to seed, so a difference is real only when it is well
# outside its standard error.
def settling(case):
    out = {}
    for run in (root / case).iterdir() if (root / case).is_dir() else []:
        st = json.loads((run / "summary.json").read_text()).get("settling_time_s")
        out[run.name] = st if st is not None else float("inf")
    return out
ref = settling("fixed50_told")
for case in ("jitter_per_frame", "jitter_untold", "jitter_fixed50", "fixed50_per_frame"):
    cur = settling(case)
    d = [cur[k] - ref[k] for k in sorted(cur) if k in ref]
    if len(d) > 1:
        se = statistics.stdev(d) / len(d) ** 0.5
        print(f"{case} - fixed50_told, paired over {len(d)} seeds: mean {statistics.mean(d):+.3f} s "
              f"(standard error {se:.3f}), median {statistics.median(d):+.3f} s")
EOF
