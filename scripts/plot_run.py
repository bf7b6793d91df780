#!/usr/bin/python3
"""Plot one or more tcmpc-ibvs runs: feature error and velocity commands over time.

Usage: scripts/plot_run.py RUN_DIR [RUN_DIR ...] [-o OUT.png]

Reads RUN_DIR/steps.csv (and summary.json for the legend). One run: writes
RUN_DIR/plot.png by default. Several runs: overlays them (one colour per run) and writes
-o OUT.png (default: plot.png in the current folder). Frames where the command came from the
Kalman filter's prediction are shaded light blue, hover frames grey.

Needs Debian's python3-matplotlib (sudo apt-get install python3-matplotlib).
"""
import argparse
import csv
import json
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    sys.exit("plot_run.py needs matplotlib: sudo apt-get install python3-matplotlib")


def load(run_dir):
    path = os.path.join(run_dir, "steps.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"plot_run.py: cannot read {path}: {e.strerror}")
    if not rows:
        sys.exit(f"plot_run.py: {path} has no frames")
    label = os.path.basename(os.path.normpath(run_dir))
    try:
        with open(os.path.join(run_dir, "summary.json")) as f:
            s = json.load(f)
        conv = s.get("convergence_time_s")
        label = (f"{s['controller']}{' + KF' if s.get('kf') else ''}, seed {s['seed']}"
                 f" (conv. {conv:.2f} s)" if conv is not None else
                 f"{s['controller']}{' + KF' if s.get('kf') else ''}, seed {s['seed']} (no conv.)")
    except (OSError, KeyError, ValueError):
        pass
    col = lambda k: [float(r[k]) if r[k] != "" else float("nan") for r in rows]
    # Frames with neither a measurement nor a prediction have no error: leave a gap.
    known = [r["servoing"] == "1" or r["detected"] == "1" for r in rows]
    err = lambda k: [v if ok else float("nan") for v, ok in zip(col(k), known)]
    return {
        "label": label,
        "t": col("t"),
        "e": [err(k) for k in ("e_xn", "e_yn", "e_an", "e_theta")],
        "e_norm": err("e_norm"),
        "u": [col(k) for k in ("u_vx", "u_vy", "u_vz", "u_wz")],
        "predicted": [r["predicted"] == "1" for r in rows],
        "hover": [r["hover"] == "1" for r in rows],
    }


def shade(ax, t, mask, color):
    start = None
    for i, m in enumerate(mask + [False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            end = t[min(i, len(t) - 1)]
            ax.axvspan(t[start], end, color=color, alpha=0.25, lw=0)
            start = None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders (each with steps.csv)")
    ap.add_argument("-o", "--output", help="PNG to write")
    a = ap.parse_args()
    runs = [load(r) for r in a.runs]
    out = a.output or (os.path.join(a.runs[0], "plot.png") if len(runs) == 1 else "plot.png")

    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    e_names = ["e_xn (m)", "e_yn (m)", "e_an (m)", "e_theta (rad)"]
    u_names = ["vx (m/s)", "vy (m/s)", "vz (m/s)", "wz (rad/s)"]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, r in enumerate(runs):
        c = colors[k % len(colors)]
        if len(runs) == 1:
            for ax in axes.flat:
                shade(ax, r["t"], r["predicted"], "tab:blue")
                shade(ax, r["t"], r["hover"], "grey")
        axes[0, 0].plot(r["t"], r["e_norm"], color=c, label=r["label"])
        for i in range(4):
            ls = ["-", "--", ":", "-."][i]
            axes[1, 0].plot(r["t"], r["e"][i], color=c, ls=ls,
                            label=e_names[i] if k == 0 else None)
        for i in range(3):
            axes[0 if i < 2 else 1, 1].plot(r["t"], r["u"][i], color=c, ls=["-", "--", ":"][i],
                                            label=u_names[i] if k == 0 else None)
        axes[2, 1].plot(r["t"], r["u"][3], color=c)
        speed = [(vx * vx + vy * vy + vz * vz) ** 0.5 for vx, vy, vz in zip(*r["u"][:3])]
        axes[2, 0].plot(r["t"], speed, color=c)
    axes[0, 0].axhline(0.1, color="k", lw=0.8, ls=":")
    axes[0, 0].set_ylabel("|e|  (threshold 0.1)")
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].set_ylabel("feature error")
    axes[1, 0].legend(fontsize=8, ncol=2)
    axes[2, 0].set_ylabel("|v| commanded (m/s)")
    axes[2, 0].axhline(1.0, color="r", lw=0.8, ls=":")
    axes[0, 1].set_ylabel("vx, vy (m/s)")
    axes[0, 1].legend(fontsize=8)
    axes[1, 1].set_ylabel("vz (m/s)")
    axes[2, 1].set_ylabel("wz (rad/s)")
    for ax in axes[2]:
        ax.set_xlabel("t (s)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle("tcmpc-ibvs: feature error and body velocity commands"
                 + ("  (blue: KF prediction, grey: hover)" if len(runs) == 1 else ""))
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
