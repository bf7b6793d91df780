#!/usr/bin/env bash
# A compare sweep spread over N local processes or machines with GNU parallel, then merged:
#   scripts/compare_parallel.sh config/compare_paper.yaml 4 runs/paper
# Each shard is `compare --shard i/N` in OUT/shard-i; compare-merge joins them into OUT (the
# same table, byte for byte, as one unsharded run). Give parallel --sshlogin to use more
# machines (each needs the built tcmpc-ibvs at the same path and the repository).
set -euo pipefail
cd "$(dirname "$0")/.."
CONFIG=${1:?usage: compare_parallel.sh CONFIG SHARDS OUT}
N=${2:?usage: compare_parallel.sh CONFIG SHARDS OUT}
OUT=${3:?usage: compare_parallel.sh CONFIG SHARDS OUT}
command -v parallel >/dev/null || { echo "needs GNU parallel (apt-get install parallel)" >&2; exit 2; }
seq 1 "$N" | parallel --halt now,fail=1 \
  build/bin/tcmpc-ibvs compare --config "$CONFIG" --shard {}/"$N" --jobs 1 --no-plots -q \
  --out "$OUT/shard-{}"
shards=()
for i in $(seq 1 "$N"); do shards+=("$OUT/shard-$i"); done
build/bin/tcmpc-ibvs compare-merge "${shards[@]}" --out "$OUT"
