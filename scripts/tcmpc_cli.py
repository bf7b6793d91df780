"""The built CLI, for the scripts beside it (kf_compare.py, seed_table.py)."""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
CLI = os.path.join(HERE, "..", "build", "bin", "tcmpc-ibvs")


def require_cli(who):
    if not os.access(CLI, os.X_OK):
        sys.exit(f"{who}: {CLI} not built (run scripts/setup.sh)")


def simulate(args, out, who):
    """Runs `tcmpc-ibvs simulate ARGS -q --no-timing --out OUT`; returns its summary.json."""
    cmd = [CLI, "simulate", *args, "-q", "--no-timing", "--out", out]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{who}: {' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)
