#!/usr/bin/env bash
# Recovery figures of mpc2 and tcmpc from 20 seeded starts with the tag outside the
# visibility window (tests/recovery_test.cpp), for the defaults and for each option given:
#   scripts/recovery_figures.sh [build-dir] ['key=value;key=value' ...]
# e.g. scripts/recovery_figures.sh build 'control.mpc.r_delta=[1,1,1,1]'
set -u
build=${1:-build}
shift || true
bin="$build/tests/recovery_test"
[ -x "$bin" ] || { echo "recovery_figures: $bin not found (cmake --build $build --target recovery_test)" >&2; exit 2; }
for sets in "" "$@"; do
  echo "== ${sets:-defaults}"
  TCMPC_RECOVERY_SET="$sets" "$bin" 2>&1 | grep -E " starts: "
done
