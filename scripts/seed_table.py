#!/usr/bin/python3
"""Rendered vs geometric camera over seeds: the README's scenario table, from the CLI.

Usage: scripts/seed_table.py [--seeds 1-10] [--out runs/seed_table] [--set KEY=VALUE]...
Runs `tcmpc-ibvs simulate --camera-mode render|geometric --seed N --no-timing` on the
default gate, config/sim_gate_dropout.yaml and config/sim_landing.yaml, and prints one
markdown row per scenario and camera mode: runs converged, convergence and settling time
(mean [min, max] over the runs that have one), rmse_error, rmse_joint, gate crossings and
the share of servo frames with the tag detected. Python standard library only.
"""
import argparse
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from tcmpc_cli import require_cli, simulate  # noqa: E402

SCENARIOS = [("default gate", None), ("dropout", "config/sim_gate_dropout.yaml"),
             ("landing", "config/sim_landing.yaml")]


def run(args, out):
    return simulate(args, out, "seed_table.py")


def span(values):
    if not values:
        return "never"
    return f"{statistics.mean(values):.3f} [{min(values):.3f}, {max(values):.3f}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1-10", help="first-last")
    ap.add_argument("--out", default="runs/seed_table")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args()
    require_cli("seed_table.py")
    lo, hi = (int(x) for x in a.seeds.split("-"))
    sets = [x for kv in a.set for x in ("--set", kv)]
    print("| scenario | camera | converged | conv. time (s), mean [min, max] | settling (s) "
          "| rmse_error | rmse_joint | gate crossed | tag detected in servo |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, config in SCENARIOS:
        for mode in ("render", "geometric"):
            runs = []
            for seed in range(lo, hi + 1):
                args = (["--config", os.path.join(HERE, "..", config)] if config else [])
                args += ["--camera-mode", mode, "--seed", str(seed), *sets]
                runs.append(run(args, os.path.join(a.out, f"{name.split()[0]}-{mode}-{seed}")))
            n = len(runs)
            conv = [r["convergence_time_s"] for r in runs if r["convergence_time_s"] is not None]
            settle = [r["settling_time_s"] for r in runs if r["settling_time_s"] is not None]
            crossed = [r["gate_crossed"] for r in runs if r["gate_crossed"] is not None]
            det = statistics.mean(r["servo_detection_rate"] or 0.0 for r in runs)
            print(f"| {name} | {mode} | {len(conv)}/{n} | {span(conv)} | {span(settle)} "
                  f"| {statistics.mean(r['rmse_error'] for r in runs):.4f} "
                  f"| {statistics.mean(r['rmse_joint'] for r in runs):.4f} "
                  f"| {f'{sum(crossed)}/{n}' if crossed else '(no gate)'} | {100 * det:.1f} % |")
            print(f"{name} {mode} done", file=sys.stderr)


if __name__ == "__main__":
    main()
