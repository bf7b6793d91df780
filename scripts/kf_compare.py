#!/usr/bin/python3
"""KF vs no-KF over seeds: the dropout table of docs/results.md, from the CLI's own outputs.

Usage: scripts/kf_compare.py [--config config/sim_gate_dropout.yaml] [--controller tcmpc]
                             [--seeds 1-10] [--out runs/kf_compare]
Runs `tcmpc-ibvs simulate ... --kf` and `--no-kf` for every seed and prints a markdown
table of convergence time, rmse_error, rmse_joint, oscillation and target_lost per seed,
with the means. Python standard library only.
"""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from tcmpc_cli import require_cli, simulate  # noqa: E402


def run(args, out):
    return simulate(args, out, "kf_compare.py")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default=os.path.join(HERE, "..", "config", "sim_gate_dropout.yaml"))
    ap.add_argument("--controller", default="tcmpc")
    ap.add_argument("--seeds", default="1-10", help="first-last")
    ap.add_argument("--out", default="runs/kf_compare")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="config override for every run (repeatable); the README's table uses "
                         "mission.enabled=false so both settings are scored on the same 20 s")
    a = ap.parse_args()
    require_cli("kf_compare.py")
    lo, hi = (int(x) for x in a.seeds.split("-"))
    rows, sums = [], {"kf": [0.0] * 5, "nokf": [0.0] * 5}
    conv = {"kf": 0, "nokf": 0}
    for seed in range(lo, hi + 1):
        res = {}
        for key, flag in (("kf", "--kf"), ("nokf", "--no-kf")):
            sets = [x for kv in a.set for x in ("--set", kv)]
            s = run(["--config", a.config, "--controller", a.controller, flag, "--seed", str(seed),
                     *sets], os.path.join(a.out, f"{key}_seed{seed}"))
            res[key] = s
            t = s["convergence_time_s"]
            conv[key] += t is not None
            vals = [t or 0.0, s["rmse_error"], s["rmse_joint"], sum(s["oscillation_hz"]),
                    float(s["target_lost"])]
            sums[key] = [x + y for x, y in zip(sums[key], vals)]
        rows.append((seed, res))
        print(f"seed {seed} done", file=sys.stderr)
    n = hi - lo + 1
    fmt_t = lambda t: f"{t:.2f}" if t is not None else "never"
    print("| seed | KF: conv. (s) | rmse_error | rmse_joint | osc. (1/s) | lost "
          "| no KF: conv. (s) | rmse_error | rmse_joint | osc. (1/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for seed, r in rows:
        k, b = r["kf"], r["nokf"]
        print(f"| {seed} | {fmt_t(k['convergence_time_s'])} | {k['rmse_error']:.4f} | "
              f"{k['rmse_joint']:.4f} | {sum(k['oscillation_hz']):.2f} | "
              f"{'yes' if k['target_lost'] else 'no'} | {fmt_t(b['convergence_time_s'])} | "
              f"{b['rmse_error']:.4f} | {b['rmse_joint']:.4f} | {sum(b['oscillation_hz']):.2f} |")
    K = [x / n for x in sums["kf"]]
    B = [x / n for x in sums["nokf"]]
    K[0] = sums["kf"][0] / max(conv["kf"], 1)
    B[0] = sums["nokf"][0] / max(conv["nokf"], 1)
    print(f"| **mean** | **{K[0]:.2f}** | **{K[1]:.4f}** | **{K[2]:.4f}** | **{K[3]:.2f}** | "
          f"{int(sums['kf'][4])}/{n} | **{B[0]:.2f}** | **{B[1]:.4f}** | **{B[2]:.4f}** | "
          f"**{B[3]:.2f}** |")
    def change(k, b):  # "31 % lower" / "12 % higher", with the KF
        d = 100 * (k / b - 1)
        return f"{abs(d):.0f} % {'lower' if d < 0 else 'higher'}"

    print(f"\nconverged: KF {conv['kf']}/{n}, no KF {conv['nokf']}/{n}; with the KF oscillation "
          f"{change(K[3], B[3])}, rmse_error {change(K[1], B[1])}, rmse_joint "
          f"{change(K[2], B[2])} (convergence time: mean over converged runs)")


if __name__ == "__main__":
    main()
