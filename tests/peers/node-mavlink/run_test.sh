#!/usr/bin/env bash
# End-to-end test of the PX4 link with an independent decoder: peer.mjs (node-mavlink) plays a
# PX4 on an ephemeral UDP port of 127.0.0.1, tcmpc-ibvs replays the dataset in real time
# streaming to it, then check.mjs compares what node-mavlink decoded with the run's steps.csv
# (criteria: node check.mjs --help, and README.md here).
#
#   run_test.sh BIN DATASET_DIR [extra replay options...]
#
# Runs: BIN replay --input DATASET_DIR/run.rawlog --pace realtime
#           --px4 udp://127.0.0.1:PORT --out TMP/run -q --no-kf [extra...]
# --no-kf: with the filter this dataset's replay never leaves hover (every command is zero),
# which would leave the value check with nothing to compare; without it every frame commands.
# The program must exit 0. On a failure the work folder is kept and its path printed.
set -euo pipefail
source "$(dirname "$0")/common.sh"
(($# >= 2)) || die "usage: run_test.sh BIN DATASET_DIR [extra replay options...]"
BIN=$1
DATA=$2
shift 2
[[ -x $BIN ]] || die "$BIN: not an executable (build first)"
[[ -f $DATA/run.rawlog ]] || die "$DATA/run.rawlog: missing"
require_node

work_folder node-mavlink-test

"$NODE" "$PEER_DIR/known_frames.mjs" >"$tmp/known.txt" ||
  { cat "$tmp/known.txt"; die "node-mavlink fails the reference's known frames"; }

# The peer finishes by itself 3 s after the last datagram or after 120 s; normally it is told
# to finish once the program has exited.
start_peer "$tmp/peer.json" "$tmp/peer.log" --idle 3 --max 120
echo "peer: node-mavlink on udp://127.0.0.1:$PEER_PORT"
cmd=("$BIN" replay --input "$DATA/run.rawlog" --pace realtime --px4 "udp://127.0.0.1:$PEER_PORT"
  --out "$tmp/run" -q --no-kf "$@")
echo "run: ${cmd[*]}"
rc=0
timeout 120 "${cmd[@]}" >"$tmp/run.log" 2>&1 || rc=$?
stop_peer || true
if ((rc != 0)); then
  cat "$tmp/run.log" >&2
  case $rc in
    124) die "tcmpc-ibvs did not finish within 120 s" ;;
    4) die "tcmpc-ibvs exited 4 (lost the autopilot's HEARTBEAT; the peer sends it at 1 Hz)" ;;
    *) die "tcmpc-ibvs exited $rc" ;;
  esac
fi
[[ -f $tmp/run/steps.csv ]] || die "no $tmp/run/steps.csv"
[[ -s $tmp/peer.json ]] || { cat "$tmp/peer.log" >&2; die "the peer wrote no report"; }

rc=0
"$NODE" "$PEER_DIR/check.mjs" --peer "$tmp/peer.json" --steps "$tmp/run/steps.csv" --strict-digits || rc=$?
((rc == 0)) || die "check.mjs: FAIL (peer report $tmp/peer.json, steps $tmp/run/steps.csv)"
keep=0
