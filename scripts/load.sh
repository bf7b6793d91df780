#!/usr/bin/env bash
# Runs a command under a background CPU load, for checking that real-time tests judge
# behaviour and not a schedule: starts N busy loops (default 2, one per core of the
# project's 2-core machines), runs the command, stops the loops, exits with its status.
#
#   scripts/load.sh [-n N] COMMAND [ARGS...]
#   scripts/load.sh ctest --test-dir build -R "live|sitl|node|interrupt"
#   scripts/load.sh -n 4 scripts/test.sh
#
# The loops are plain shell `while :; do :; done` processes at normal priority; they are
# stopped by their process ids on every way out (Ctrl-C included).
set -euo pipefail

n=2
if [[ ${1:-} == -n ]]; then
  [[ ${2:-} =~ ^[0-9]+$ ]] || { echo "load.sh: -n needs a whole number" >&2; exit 2; }
  n=$2
  shift 2
fi
(($# > 0)) || { echo "usage: scripts/load.sh [-n N] COMMAND [ARGS...]" >&2; exit 2; }

pids=()
stop_loops() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  pids=()
}
trap stop_loops EXIT
trap 'exit 130' INT TERM
for ((i = 0; i < n; i++)); do
  bash -c 'while :; do :; done' &
  pids+=($!)
done
echo "load.sh: $n busy loops (pids ${pids[*]}) while running: $*" >&2
rc=0
"$@" || rc=$?
stop_loops
echo "load.sh: loops stopped; the command exited $rc" >&2
exit "$rc"
