#!/usr/bin/env bash
# Proves that the node-mavlink checks can fail. First node-mavlink itself on the reference's
# known frames (known_frames.mjs) and fake_sender.py's own encoder on the same frames; then
# fake_sender.py (a stand-in for tcmpc-ibvs written from the protocol facts with Python's
# struct) streams to peer.mjs once cleanly, which must PASS, and once per planted fault, each
# of which must FAIL exactly the criteria listed for it.
#
# The cases share three processes instead of taking three each (node's start with node-mavlink
# costs more CPU than a case's whole stream): one peer.mjs hosting a listener per case (its own
# UDP port, state and report: the decoder run_test.sh uses, once per case), one
# fake_sender.py streaming the cases, a few at a time, each from its own socket to its own
# port, then one check.mjs judging every case's peer report against its steps.csv. On a
# failure the work folder is kept and its path printed.
set -euo pipefail
source "$(dirname "$0")/common.sh"
require_node
# Debian's python3 when there is one: a pyenv shim costs a second per start
if [[ -z ${PYTHON:-} ]]; then
  if [[ -x /usr/bin/python3 ]]; then PYTHON=/usr/bin/python3; else PYTHON=python3; fi
fi

work_folder node-mavlink-selftest

"$NODE" "$PEER_DIR/known_frames.mjs" >"$tmp/known.txt" || { cat "$tmp/known.txt"; die "known frames failed"; }
"$PYTHON" "$PEER_DIR/fake_sender.py" --selftest || die "fake_sender.py encodes the known frames wrongly"
echo "known frames: node-mavlink and fake_sender.py agree with the reference"

names=()
declare -A expected options
# case_ NAME "EXPECTED" [fake_sender options]: EXPECTED is PASS or the ids that must FAIL.
case_() {
  names+=("$1")
  expected[$1]=$2
  options[$1]=${*:3}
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

# One peer.mjs with a listener per case, then the streams, at most SELFTEST_JOBS (8) at once:
# under a starved CPU, 23 at once stalled the one peer by up to 0.5 s (gap failed in a clean
# case), 8 at once by no more than the original one-peer-per-case did (a few hundredths of a
# second: see common.sh for the peer's garbage collection). --loss 5: the stand-in's own
# autopilot-loss exit is no criterion here; at its 1.5 s it tripped when the peer was starved
# on a loaded machine, and the case then judged nothing.
cases=$tmp/cases
outs=()
for n in "${names[@]}"; do
  mkdir -p "$cases/$n"
  outs+=(--out "$cases/$n/peer.json")
done
start_peers "${#names[@]}" "$tmp/peer.log" --idle 2 --max 60 "${outs[@]}"
for i in "${!names[@]}"; do
  n=${names[i]}
  echo "$n --port ${PEER_PORTS[i]} --steps $cases/$n/steps.csv --loss 5 ${options[$n]}"
done >"$tmp/streams.txt"
declare -A sender_status check_status
rc=0
"$PYTHON" "$PEER_DIR/fake_sender.py" --cases "$tmp/streams.txt" --jobs "${SELFTEST_JOBS:-8}" \
  >"$tmp/sender.out" 2>"$tmp/sender.err" || rc=$?
stop_peer || true
((rc == 0)) || { cat "$tmp/sender.err" "$tmp/peer.log" >&2; die "fake_sender.py exited $rc"; }
while read -r n s; do sender_status[$n]=$s; done <"$tmp/sender.out"
"$NODE" "$PEER_DIR/check.mjs" --frame 8 --dir "$cases" >"$tmp/check.out" || die "check.mjs --dir failed"
while read -r n s; do check_status[$n]=$s; done <"$tmp/check.out"

# verdict NAME: prints "ok ..." (status 0) or "FAIL ..." with the evidence (status 1). A
# planted fault must fail its criteria and no other, except the scheduling ones (gap,
# rate-tail, heartbeat-interval, heartbeat-coverage) when this Python stand-in was starved of
# CPU on a loaded machine: those are noted, and the clean cases get no such allowance.
verdict() {
  local name=$1 want=${expected[$1]} line c
  local sent=${sender_status[$1]:-none} rc=${check_status[$1]:-none} d=$cases/$1
  if [[ $sent != 0 ]]; then
    echo "FAIL $name: fake_sender.py ended with status $sent"
    while IFS= read -r line; do [[ $line != "$name:"* ]] || echo "     $line"; done <"$tmp/sender.err"
    return 1
  fi
  local -A failed=()
  while IFS= read -r line; do
    if [[ $line =~ ^FAIL\ \[([a-z-]+)\] ]]; then failed[${BASH_REMATCH[1]}]=1; fi
  done <"$d/check.txt"
  local missing="" extra="" bad=""
  if [[ $want == PASS ]]; then
    [[ $rc == 0 && ${#failed[@]} == 0 ]] || bad=1
  else
    [[ $rc == 1 ]] || bad=1
    for c in $want; do [[ -n ${failed[$c]:-} ]] || missing+=" $c"; done
    for c in "${!failed[@]}"; do
      [[ " $want " != *" $c "* ]] || continue
      case $c in gap | rate-tail | heartbeat-interval | heartbeat-coverage) extra+=" $c" ;; *) bad=1 ;; esac
    done
  fi
  if [[ -z $bad && -z $missing ]]; then
    if [[ $want == PASS ]]; then echo "ok   $name: PASS"; else
      echo "ok   $name: $want FAIL as planted${extra:+ (also, the stand-in starved:$extra)}"; fi
    return 0
  fi
  local got="${!failed[*]}"
  echo "FAIL $name: expected $want, got ${got:-PASS} (exit $rc)"
  while IFS= read -r line; do echo "     $line"; done <"$d/check.txt"
  return 1
}

failures=0
for n in "${names[@]}"; do
  verdict "$n" || failures=$((failures + 1))
done
if ((failures)); then
  die "$failures of ${#names[@]} self-test cases failed"
fi
echo "node-mavlink checker self-test: PASS (${#names[@]} cases)"
keep=0
