#!/usr/bin/env bash
# Regenerates config/default.yaml from the program's built-in defaults (run after changing
# a default; config_test checks that the file and the program agree).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
build/bin/tcmpc-ibvs simulate --duration 0.1 -q --out "$tmp"
{
  echo "# Built-in defaults of tcmpc-ibvs (every key, with units), as the program writes them."
  echo "# Regenerate with scripts/write-default-config.sh; config_test checks they agree."
  sed 's/^  duration: 0.1  # s$/  duration: 20  # s/' "$tmp/config.yaml"
} > config/default.yaml
echo "wrote config/default.yaml"
