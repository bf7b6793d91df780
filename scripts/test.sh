#!/usr/bin/env bash
# Set-up, build, then every test: unit tests of each module and end-to-end tests of the
# CLI (ctest runs both). --tests: also node and the npm packages of the test peers.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --tests
ctest --test-dir build --output-on-failure -j"${JOBS:-$(nproc)}" --timeout 600
