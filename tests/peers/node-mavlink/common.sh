# Sourced by run_test.sh and check_selftest.sh (bash).
PEER_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
NODE=${NODE:-node}

die() {
  echo "node-mavlink test: $*" >&2
  exit 1
}

# Fails with the fix when node or the npm packages are missing.
require_node() {
  command -v "$NODE" >/dev/null 2>&1 || die "node not found: run scripts/setup.sh --tests"
  [[ -f $PEER_DIR/node_modules/node-mavlink/package.json ]] ||
    die "node_modules missing: run scripts/setup.sh --tests"
}

# start_peer OUT_JSON LOG [peer options...]: starts peer.mjs on an ephemeral port in the
# background; sets PEER_PID and PEER_PORT.
start_peer() {
  local out=$1 log=$2
  shift 2
  start_peers 1 "$log" --out "$out" "$@"
  PEER_PORT=${PEER_PORTS[0]}
}

# start_peers N LOG [peer options with N --out...]: starts one peer.mjs hosting N listeners,
# each on its own ephemeral port, in the background; sets PEER_PID and PEER_PORTS (in the
# order of the --out options).
start_peers() {
  local n=$1 log=$2
  shift 2
  : >"$log"
  # A young generation of at most 1 MB: a long-lived peer's grows to 16 MB, and a scavenge of
  # that, run in slices on a starved CPU, held every datagram up to 0.17 s (the arrival times
  # gap and the heartbeat criteria judge); small ones kept that to a few hundredths.
  "$NODE" --max-semi-space-size=1 "$PEER_DIR/peer.mjs" --port 0 "$@" >"$log" 2>&1 &
  PEER_PID=$!
  local i word port
  for ((i = 0; i < 400; i++)); do  # up to 20 s (a cold start on a busy machine)
    PEER_PORTS=()
    while read -r word port; do
      if [[ $word == listening ]]; then PEER_PORTS+=("$port"); fi
    done <"$log"
    ((${#PEER_PORTS[@]} >= n)) && return 0
    kill -0 "$PEER_PID" 2>/dev/null || break
    sleep 0.05
  done
  cat "$log" >&2
  die "peer.mjs did not start listening"
}

# stop_peer: lets datagrams in flight arrive, then has the peer write its report and exit.
stop_peer() {
  [[ -n ${PEER_PID:-} ]] || return 0
  sleep 0.3
  kill -TERM "$PEER_PID" 2>/dev/null || true
  local rc=0
  wait "$PEER_PID" || rc=$?
  PEER_PID=
  return $rc
}

kill_peer() {
  if [[ -n ${PEER_PID:-} ]]; then
    kill -TERM "$PEER_PID" 2>/dev/null || true
    wait "$PEER_PID" 2>/dev/null || true
    PEER_PID=
  fi
}

# work_folder NAME: a fresh folder in $TMPDIR (sets tmp), removed at exit only once the
# script has set keep=0 (a failure keeps it, and says where); the peer is stopped either way.
work_folder() {
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/$1.XXXXXX")
  keep=1
  trap cleanup_work_folder EXIT
}
cleanup_work_folder() {
  kill_peer
  if ((keep)); then echo "node-mavlink test: work folder kept: $tmp" >&2; else rm -rf "$tmp"; fi
}
