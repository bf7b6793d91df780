#!/usr/bin/env bash
# Set-up, build, then the default simulated flight (best controller: TC-MPC + KF),
# printing its metrics. Outputs land in runs/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
exec build/bin/tcmpc-ibvs simulate --seed 1 --out runs/demo "$@"
