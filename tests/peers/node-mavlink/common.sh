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
  : >"$log"
  "$NODE" "$PEER_DIR/peer.mjs" --port 0 --out "$out" "$@" >"$log" 2>&1 &
  PEER_PID=$!
  PEER_PORT=
  local i
  for ((i = 0; i < 400; i++)); do  # up to 20 s (a cold start on a busy machine)
    PEER_PORT=$(awk '/^listening /{print $2; exit}' "$log" || true)
    [[ -n $PEER_PORT ]] && return 0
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
