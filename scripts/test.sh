#!/usr/bin/env bash
# Set-up, build, then every test: unit tests of each module and end-to-end tests of the
# CLI (ctest runs both). --tests: also node and the npm packages of the test peers.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --tests
# Two slots per core and one more: the real-time tests (live, the PX4 link, Ctrl-C) spend
# most of their time waiting on the clock, and the extra slots overlap them with the
# CPU-bound ones, so both cores stay busy to the end (docs/testing.md). They judge
# behaviour, not a schedule, so the load does not fail them.
ctest --test-dir build --output-on-failure -j"${JOBS:-$((2 * $(nproc) + 1))}" --timeout 600
