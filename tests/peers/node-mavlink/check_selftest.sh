#!/usr/bin/env bash
# Proves that the node-mavlink checks can fail. First node-mavlink itself on the reference's
# known frames (known_frames.mjs) and fake_sender.py's own encoder on the same frames; then
# fake_sender.py (a stand-in for tcmpc-ibvs written from the protocol facts with Python's
# struct) streams to peer.mjs once cleanly, which must PASS, and once per planted fault, each
# of which must FAIL exactly the criteria listed for it.
set -euo pipefail
source "$(dirname "$0")/common.sh"
require_node
# Debian's python3 when there is one: a pyenv shim costs a second per start
if [[ -z ${PYTHON:-} ]]; then
  if [[ -x /usr/bin/python3 ]]; then PYTHON=/usr/bin/python3; else PYTHON=python3; fi
fi

tmp=$(mktemp -d)
trap 'kill_peer; rm -rf "$tmp"' EXIT

"$NODE" "$PEER_DIR/known_frames.mjs" >"$tmp/known.txt" || { cat "$tmp/known.txt"; die "known frames failed"; }
"$PYTHON" "$PEER_DIR/fake_sender.py" --selftest || die "fake_sender.py encodes the known frames wrongly"
echo "known frames: node-mavlink and fake_sender.py agree with the reference"

# run_case NAME "EXPECTED" [fake_sender options]: EXPECTED is PASS or the ids that must FAIL;
# writes its verdict to $tmp/NAME/verdict (first line "ok ..." or "FAIL ...").
run_case() {
  local name=$1 expected=$2
  shift 2
  local d=$tmp/$name
  mkdir -p "$d"
  trap kill_peer EXIT
  start_peer "$d/peer.json" "$d/peer.log" --idle 2 --max 30
  local rc=0
  # --loss 5: the stand-in's own autopilot-loss exit is no criterion here; at its 1.5 s it
  # tripped when the peer was starved on a loaded machine, and the case then judged nothing.
  "$PYTHON" "$PEER_DIR/fake_sender.py" --port "$PEER_PORT" --steps "$d/steps.csv" --loss 5 "$@" \
    2>"$d/sender.err" || rc=$?
  stop_peer || true
  if ((rc != 0)); then
    { echo "FAIL $name: fake_sender.py exited $rc"; sed 's/^/     /' "$d/sender.err" "$d/peer.log"; } >"$d/verdict"
    return
  fi
  rc=0
  "$NODE" "$PEER_DIR/check.mjs" --frame 8 --peer "$d/peer.json" --steps "$d/steps.csv" >"$d/check.txt" || rc=$?
  local got want=""
  got=$(sed -n 's/^FAIL \[\([a-z-]*\)\].*/\1/p' "$d/check.txt" | sort | tr '\n' ' ' | sed 's/ $//')
  [[ $expected == PASS ]] || want=$(tr ' ' '\n' <<<"$expected" | sort | tr '\n' ' ' | sed 's/ $//')
  # A planted fault must fail its criteria and no other, except the scheduling ones (gap,
  # rate-tail, heartbeat-interval, heartbeat-coverage) when this Python stand-in was starved
  # of CPU on a loaded machine: those are noted, and the clean cases get no such allowance.
  local extra="" c
  if [[ -n $want && $rc == 1 ]]; then
    for c in $got; do
      [[ " $want " == *" $c "* ]] && continue
      case $c in gap | rate-tail | heartbeat-interval | heartbeat-coverage) extra+=" $c" ;; *) extra=BAD; break ;; esac
    done
    if [[ $extra != BAD ]] && [[ $(tr ' ' '\n' <<<"$got" | grep -cxFf <(tr ' ' '\n' <<<"$want")) == $(wc -w <<<"$want") ]]; then
      echo "ok   $name: $want FAIL as planted${extra:+ (also, the stand-in starved:$extra)}" >"$d/verdict"
      return
    fi
  fi
  if [[ $got == "$want" ]] && { [[ -z $want && $rc == 0 ]] || [[ -n $want && $rc == 1 ]]; }; then
    echo "ok   $name: ${want:-PASS}${want:+ FAIL as planted}" >"$d/verdict"
  else
    { echo "FAIL $name: expected ${want:-PASS}, got ${got:-PASS} (exit $rc)"
      sed 's/^/     /' "$d/check.txt"; } >"$d/verdict"
  fi
}

# A few cases at once (each is a light, real-time 2-3 s run); verdicts print in order.
JOBS=${SELFTEST_JOBS:-3}
names=()
case_() {
  names+=("$1")
  while (($(jobs -rp | wc -l) >= JOBS)); do wait -n || true; done
  run_case "$@" >"$tmp/$1.harness" 2>&1 &
}

case_ clean PASS
case_ csv-9-digits PASS --csv-digits 9
case_ wrong-mask "mask" --mask 0x0DC7
case_ wrong-frame "frame" --frame 9
case_ timer-15hz "rate-tail" --rate 15
case_ one-ulp-off "values-order values-set hold" --ulp-row 10
case_ bad-crc "crc framing seq" --bad-crc-at 5
case_ missing-row "values-order hold" --drop-row 12
case_ swapped-rows "values-order hold" --swap-rows 25
case_ stale-after-new "hold" --stale-row 15
# a frame 0.8 s late (a busy machine): the failsafe's zeros after 0.5 s are the promise
case_ late-frame PASS --stall-row 15 --stall 0.8
case_ zero-while-fresh "hold" --zero-row 12
case_ silent-0.6s "gap" --pause-row 12
case_ stale-repeated "hold" --stall-row 15 --stall 0.8 --no-failsafe
case_ heartbeat-0.5hz "heartbeat-interval heartbeat-coverage" --hb-rate 0.5 --frames 75
case_ heartbeat-type "heartbeat-fields" --hb-type 6
case_ over-speed "speed" --speed-row 20
case_ unused-nonzero "unused" --unused-x 0.5
case_ wrong-target "targets" --target-system 2
case_ seq-gap "seq" --seq-gap-at 20
case_ padded-payload "truncation" --pad 3
case_ extra-msgid "msgids" --extra-msgid 30
case_ short-tail "tail" --post 0.1

wait
failures=0
for n in "${names[@]}"; do
  if [[ -f $tmp/$n/verdict ]]; then
    cat "$tmp/$n/verdict"
  else
    echo "FAIL $n: no verdict (the harness failed):"
    sed 's/^/     /' "$tmp/$n.harness"
  fi
  grep -q '^ok ' "$tmp/$n/verdict" 2>/dev/null || failures=$((failures + 1))
done
if ((failures)); then
  die "$failures of ${#names[@]} self-test cases failed"
fi
echo "node-mavlink checker self-test: PASS (${#names[@]} cases)"
