#!/usr/bin/python3
"""Plot tcmpc-ibvs runs and compare outputs as PNG (Debian's python3-matplotlib, Agg).

Usage:
  scripts/plot.py RUN_DIR [-o OUT.png]
      One run (simulate, replay or live) in the paper's Fig. 3-4 form: vx, vy, vz (m/s) and
      the yaw rate wz (rad/s) over time, commanded (solid) and actual (dashed, simulation
      truth; replay and live have none), and the feature error norm |e| with the convergence
      threshold and the convergence and settling times. Default output: RUN_DIR/plot.png.
  scripts/plot.py RUN_DIR RUN_DIR ... -o OUT.png
      Several runs stacked, one row per run, on shared axes (default output: ./plot.png).
  scripts/plot.py compare OUT [--scenario S]
      A `tcmpc-ibvs compare` output folder (OUT/table.csv, OUT/runs.csv, OUT/runs/...): writes
      OUT/plots/bars_<scenario>.png, run_<scenario>_<variant>.png (the representative seed),
      velocity_<scenario>.png (every variant stacked) and, for scenarios with random starts,
      envelope_<scenario>.png. Without --scenario, old plots of those four kinds are removed
      first.

The same input gives the same PNG bytes (no dates or versions in the files).
Exit codes: 0 done; 1 python3-matplotlib missing, or some plot of compare could not be drawn
(the others are written); 2 bad usage; 3 a missing or unreadable input, or an output that
cannot be written.
"""
import argparse
import csv
import glob
import json
import math
import os
import re
import sys
import textwrap

PROG = "plot.py"

plt = Line2D = Patch = None  # matplotlib, imported once the inputs have been read


def load_matplotlib():
    """Import matplotlib (Agg) and set the style; exit 1 with the package to install."""
    global plt, Line2D, Patch
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
    except ImportError:
        sys.exit(f"{PROG}: needs python3-matplotlib (apt-get install python3-matplotlib)")
    # Deterministic files: fixed hash salt (SVG ids), no software/date metadata in the PNG.
    matplotlib.rcParams.update({
        "svg.hashsalt": "tcmpc-ibvs",
        "font.size": 9,
        "axes.titlesize": 9,
        "axes.labelsize": 9,
        "legend.fontsize": 8,
        "xtick.labelsize": 8,
        "ytick.labelsize": 8,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "figure.dpi": 100,
    })


PNG_META = {"Software": None}
DPI = 120

# Okabe-Ito colours (colour-blind safe); commanded and actual of one axis share its colour,
# solid vs dashed tells them apart (also in greyscale).
AXIS_COLOURS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7"]
VARIANT_COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
                   "#000000", "#F0E442"]
OK_COLOUR, FAIL_COLOUR, CRASH_COLOUR = "#009E73", "#D55E00", "#000000"
PRED_SHADE, HOVER_SHADE = "#F0E442", "#999999"
ACTUAL_DASH = (0, (4, 2))
# (column in steps.csv of the command, of the truth, y label); body FRD frame
AXES = [
    ("u_vx", "true_vx", r"$v_x$ forward (m/s)"),
    ("u_vy", "true_vy", r"$v_y$ right (m/s)"),
    ("u_vz", "true_vz", r"$v_z$ down (m/s)"),
    ("u_wz", "true_wz", r"$\omega_z$ yaw rate (rad/s)"),
]
E_LABEL = r"feature error $\|e\|$ (–)"
CONTROLLERS = {"ibvs": "IBVS", "mpc": "MPC", "mpc1": "MPC1", "mpc2": "MPC2", "tcmpc": "TC-MPC"}


class InputError(Exception):
    """A missing or unreadable input: exit 3 with its message."""


def warn(msg):
    print(f"{PROG}: {msg}", file=sys.stderr)


def sanitize(name):
    """A file-name part from [A-Za-z0-9._+-]; runs of anything else become one '_'."""
    s = re.sub(r"[^A-Za-z0-9._+-]+", "_", name).strip("_")
    return s or "unnamed"


def fnum(s):
    """A CSV field as float; empty (undefined) or unparsable: NaN."""
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def read_csv(path, need=()):
    try:
        with open(path, newline="") as f:
            r = csv.DictReader(f)
            rows = list(r)
            fields = r.fieldnames or []
    except FileNotFoundError:
        raise InputError(f"{path}: missing")
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror})")
    missing = [c for c in need if c not in fields]
    if missing:
        raise InputError(f"{path}: no column {', '.join(missing)}")
    return rows


def save(fig, path):
    try:
        fig.savefig(path, dpi=DPI, metadata=PNG_META)
    except OSError as e:
        plt.close(fig)
        raise InputError(f"{path}: cannot write ({e.strerror})")
    plt.close(fig)
    print(f"wrote {path}")


# ---------------------------------------------------------------------------- one run


class Run:
    """steps.csv and summary.json of one run folder."""

    def __init__(self, run_dir):
        if not os.path.isdir(run_dir):
            raise InputError(f"{run_dir}: no such run folder")
        self.dir = run_dir
        rows = read_csv(os.path.join(run_dir, "steps.csv"),
                        need=["t", "servoing", "detected", "predicted", "hover", "e_norm",
                              "u_vx", "u_vy", "u_vz", "u_wz"])
        if not rows:
            raise InputError(f"{os.path.join(run_dir, 'steps.csv')}: no frames")
        try:
            with open(os.path.join(run_dir, "summary.json")) as f:
                self.summary = json.load(f)
        except FileNotFoundError:
            warn(f"{os.path.join(run_dir, 'summary.json')}: missing; no title or times")
            self.summary = {}
        except (OSError, ValueError) as e:
            raise InputError(f"{os.path.join(run_dir, 'summary.json')}: unreadable ({e})")
        col = lambda k: [fnum(r.get(k)) for r in rows]
        self.t = col("t")
        self.u = [col(c) for c, _, _ in AXES]
        # Frames with neither a measurement nor a prediction have no error: leave a gap.
        known = [r["servoing"] == "1" or r["detected"] == "1" for r in rows]
        self.e = [v if ok else math.nan for v, ok in zip(col("e_norm"), known)]
        truth = [col(c) for _, c, _ in AXES]
        self.has_truth = any(not math.isnan(v) for v in truth[0])
        self.true = truth if self.has_truth else None
        te = col("true_e_norm")
        self.e_true = te if any(not math.isnan(v) for v in te) else None
        # summary.json counts its times from the first servoing frame (modules/metrics)
        self.t_servo = next((t for t, r in zip(self.t, rows) if r["servoing"] == "1"), self.t[0])
        self.predicted = [r["predicted"] == "1" for r in rows]
        self.hover = [r["hover"] == "1" for r in rows]
        self.phases = []  # (t, name) at each change after the first frame
        prev = None
        for t, r in zip(self.t, rows):
            p = r.get("phase", "")
            if prev is not None and p != prev and p:
                self.phases.append((t, p))
            prev = p
        self.threshold = self._threshold()

    def _threshold(self):
        """metrics.convergence_threshold of the run's config.yaml (0.1 if not found)."""
        try:
            with open(os.path.join(self.dir, "config.yaml")) as f:
                text = f.read()
            m = re.search(r"^\s*convergence_threshold:\s*([0-9.eE+-]+)", text, re.M)
            if m:
                return float(m.group(1))
        except (OSError, ValueError):
            pass
        return 0.1

    def visible_phases(self):
        """The phase changes worth a line: not the one right at the start (acquire, one frame)."""
        span = self.t[-1] - self.t[0]
        return [(t, p) for t, p in self.phases if t - self.t[0] > 0.03 * span]

    def times(self):
        """convergence_time_s and settling_time_s of summary.json (None: never), if there."""
        return {k: self.summary[k] for k, _, _, _ in TIME_MARKS
                if k in self.summary and (self.summary[k] is None or
                                          isinstance(self.summary[k], (int, float)))}

    def times_text(self):
        parts = []
        for key, name, _, _ in TIME_MARKS:
            if key in self.times():
                v = self.times()[key]
                parts.append(f"{name} {v:.2f} s" if v is not None else f"{name}: never")
        return ", ".join(parts)

    def get(self, key):
        return self.summary.get(key)

    def source(self):
        """'simulate', 'replay' or 'live' (what the run came from)."""
        sc = self.get("scenario")
        if sc in ("replay", "live"):
            return sc
        return "simulate" if self.has_truth else "replay or live"

    def describe(self):
        """E.g. 'TC-MPC + KF, seed 3, gate scenario, geometric camera'."""
        s = self.summary
        if not s:
            return os.path.basename(os.path.normpath(self.dir))
        ctrl = CONTROLLERS.get(s.get("controller"), s.get("controller", "?"))
        kf = " + KF" if s.get("kf") else " (no KF)"
        parts = [f"{ctrl}{kf}"]
        if s.get("seed") is not None and self.has_truth:
            parts.append(f"seed {s['seed']}")
        if s.get("scenario"):
            parts.append(f"{s['scenario']} scenario")
        if s.get("camera_mode"):
            parts.append(f"{s['camera_mode']} camera")
        return ", ".join(parts)


def shade(ax, t, mask, colour, alpha):
    """Spans over the frames where mask holds (each frame lasts to the next one's time)."""
    start = None
    for i, m in enumerate(list(mask) + [False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            end = t[i] if i < len(t) else t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0)
            ax.axvspan(t[start], end, color=colour, alpha=alpha, lw=0, zorder=0)
            start = None


def mark_phases(ax, run, label=True):
    for k, (t, name) in enumerate(run.visible_phases()):
        ax.axvline(t, color="0.4", lw=0.8, ls="-.", zorder=1)
        if label:  # staggered: two changes close together stay readable
            ax.text(t, 1.0 if k % 2 == 0 else 0.9, f" {name}", transform=ax.get_xaxis_transform(),
                    fontsize=7, color="0.3", ha="left", va="top", zorder=5)


def decorate(ax, run, phase_labels=True):
    shade(ax, run.t, run.predicted, PRED_SHADE, 0.35)
    shade(ax, run.t, run.hover, HOVER_SHADE, 0.25)
    mark_phases(ax, run, phase_labels)


def draw_velocity(ax, run, i, ylabel=True):
    ax.plot(run.t, run.u[i], color=AXIS_COLOURS[i], lw=1.6, zorder=3)
    if run.true is not None:
        ax.plot(run.t, run.true[i], color=AXIS_COLOURS[i], lw=1.3, ls=ACTUAL_DASH, zorder=3)
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=1)
    if ylabel:
        ax.set_ylabel(AXES[i][2])


TIME_MARKS = (("convergence_time_s", "convergence", "#0072B2", "--"),
              ("settling_time_s", "settling", "#009E73", (0, (1, 1))))


def error_handles(threshold, e_true, times=None):
    """Legend entries of the |e| panel; times: the run's (key -> value) or None (generic)."""
    h = [Line2D([], [], color="k", lw=1.6, label=r"$\|e\|$ the controller used")]
    if e_true:
        h.append(Line2D([], [], color="0.45", lw=1.2, ls=ACTUAL_DASH,
                        label=r"$\|e\|$ true (from the simulated pose)"))
    h.append(Line2D([], [], color="#D55E00", lw=1.0, ls=":", label=f"threshold {threshold:g}"))
    for key, name, colour, ls in TIME_MARKS:
        if times is None:
            h.append(Line2D([], [], color=colour, lw=1.4, ls=ls,
                            label=f"{name} time" + (" (both from the servo start)"
                                                    if name == "settling" else "")))
        elif key in times:
            v = times[key]
            h.append(Line2D([], [], color=colour if v is not None else "none", lw=1.4, ls=ls,
                            label=f"{name} {v:.2f} s" if v is not None else f"{name}: never"))
    return h


def draw_error(ax, run, ylabel=True, legend=True):
    """|e| (log scale) with the threshold and the convergence and settling times."""
    ax.plot(run.t, run.e, color="k", lw=1.6, zorder=3)
    if run.e_true is not None:
        ax.plot(run.t, run.e_true, color="0.45", lw=1.2, ls=ACTUAL_DASH, zorder=3)
    ax.axhline(run.threshold, color="#D55E00", lw=1.0, ls=":", zorder=2)
    ax.set_yscale("log")
    vals = [v for v in run.e + (run.e_true or []) if v > 0 and not math.isnan(v)]
    if vals:
        lo = min(min(vals), run.threshold) / 1.5
        hi = max(max(vals), run.threshold) * 1.5
        ax.set_ylim(lo, hi)
    for key, _, colour, ls in TIME_MARKS:
        v = run.get(key)
        if isinstance(v, (int, float)):
            ax.axvline(run.t_servo + v, color=colour, lw=1.4, ls=ls, zorder=4)
    if ylabel:
        ax.set_ylabel(E_LABEL)
    if legend:
        ax.legend(handles=error_handles(run.threshold, run.e_true is not None, run.times()),
                  loc="best", framealpha=0.9,
                  title=f"times from the servo start (t = {run.t_servo:.2f} s)"
                  if any(v is not None for v in run.times().values()) else None,
                  title_fontsize=7.5)


def style_handles(runs, replay_note="replay/live"):
    """The figure legend: line styles, and the shadings and marks that the runs have."""
    any_truth = any(r.has_truth for r in runs)
    all_truth = all(r.has_truth for r in runs)
    h = [Line2D([], [], color="0.2", lw=1.6, label="commanded (u, sent)")]
    if all_truth:
        h.append(Line2D([], [], color="0.2", lw=1.3, ls=ACTUAL_DASH,
                        label="actual (simulated body velocity)"))
    elif any_truth:
        h.append(Line2D([], [], color="0.2", lw=1.3, ls=ACTUAL_DASH,
                        label=f"actual (simulated; none for {replay_note} rows)"))
    else:
        h.append(Line2D([], [], color="none",
                        label=f"no actual velocity ({replay_note}: no truth)"))
    if any(any(r.predicted) for r in runs):
        h.append(Patch(facecolor=PRED_SHADE, alpha=0.35, label="KF prediction (no measurement)"))
    if any(any(r.hover) for r in runs):
        h.append(Patch(facecolor=HOVER_SHADE, alpha=0.25, label="hover"))
    if any(r.visible_phases() for r in runs):
        h.append(Line2D([], [], color="0.4", lw=0.8, ls="-.", label="mission phase change"))
    return h


def plot_run(run, out, title=None):
    """The paper's Fig. 3-4 form for one run: four velocity panels and |e|."""
    fig = plt.figure(figsize=(11, 8.6), layout="constrained")
    gs = fig.add_gridspec(4, 2, height_ratios=[0.16, 1, 1, 1.15])
    leg_ax = fig.add_subplot(gs[0, :])
    leg_ax.axis("off")
    axes = [fig.add_subplot(gs[1, 0])]
    axes += [fig.add_subplot(gs[1, 1], sharex=axes[0]),
             fig.add_subplot(gs[2, 0], sharex=axes[0]),
             fig.add_subplot(gs[2, 1], sharex=axes[0])]
    eax = fig.add_subplot(gs[3, :], sharex=axes[0])
    for i, ax in enumerate(axes):
        decorate(ax, run)
        draw_velocity(ax, run, i)
        ax.tick_params(labelbottom=True)
        ax.set_xlabel("time t (s)")
    decorate(eax, run)
    draw_error(eax, run)
    eax.set_xlabel("time t (s)")
    eax.set_xlim(run.t[0], run.t[-1])
    note = "replay" if run.source() == "replay" else (
        "live" if run.source() == "live" else "replay/live")
    leg_ax.legend(handles=style_handles([run], note), loc="center",
                  ncol=5, frameon=False, fontsize=8.5)
    fig.suptitle(title or f"Body velocity (FRD) and feature error: {run.describe()}",
                 fontsize=11)
    save(fig, out)


def plot_stacked(runs, labels, out, title):
    """One row per run: vx, vy, vz, wz and |e| on shared axes (the paper's comparison)."""
    n = len(runs)
    fig = plt.figure(figsize=(17, 1.3 + 2.35 * n), layout="constrained")
    fig.suptitle(title, fontsize=12)
    subs = fig.subfigures(n + 1, 1, height_ratios=[0.62] + [2.35] * n)
    handles = style_handles(runs)
    handles += error_handles(runs[0].threshold, any(r.e_true is not None for r in runs))
    subs[0].legend(handles=handles, loc="center", ncol=(len(handles) + 1) // 2,
                   frameon=False, fontsize=8.5)
    grid = []
    for k, (run, label) in enumerate(zip(runs, labels)):
        sf = subs[k + 1]
        axs = sf.subplots(1, 5, gridspec_kw={"width_ratios": [1, 1, 1, 1, 1.25]})
        if run.times_text():
            label += f":  {run.times_text()}"
        if not run.has_truth:
            label += "  (commanded only: no truth)"
        sf.suptitle(label, x=0.01, ha="left", fontsize=10, fontweight="bold")
        for i in range(4):
            decorate(axs[i], run, phase_labels=(i == 0))
            draw_velocity(axs[i], run, i)
        decorate(axs[4], run, phase_labels=False)
        draw_error(axs[4], run, legend=False)
        for ax in axs:
            ax.set_xlabel("time t (s)")
        grid.append(axs)
    # Shared scales: one time range for all, one y range per column.
    t0 = min(r.t[0] for r in runs)
    t1 = max(r.t[-1] for r in runs)
    for c in range(5):
        lo = min(g[c].get_ylim()[0] for g in grid)
        hi = max(g[c].get_ylim()[1] for g in grid)
        for g in grid:
            g[c].set_xlim(t0, t1)
            g[c].set_ylim(lo, hi)
    save(fig, out)


# ---------------------------------------------------------------------------- compare


TABLE_NEED = ["scenario", "variant", "runs", "failed", "success", "success_rate",
              "convergence_time_s_mean", "convergence_time_s_std", "convergence_time_s_n",
              "rmse_error_mean", "rmse_error_std", "rmse_joint_mean", "rmse_joint_std",
              "representative_seed"]
RUNS_NEED = ["scenario", "variant", "seed", "dir", "status", "success", "distance_m",
             "lateral_m", "vertical_m", "yaw_deg"]


def ordered(rows, key):
    seen = []
    for r in rows:
        if r[key] not in seen:
            seen.append(r[key])
    return seen


def plot_bars(scenario, rows, out):
    """Success rate, convergence time, RMSE_error and RMSE_joint per variant (mean ± std)."""
    variants = [r["variant"] for r in rows]
    colours = [VARIANT_COLOURS[i % len(VARIANT_COLOURS)] for i in range(len(rows))]
    x = list(range(len(rows)))
    panels = [
        ("success_rate", None, None, "success rate (%)", "success"),
        ("convergence_time_s_mean", "convergence_time_s_std", "convergence_time_s_n",
         "convergence time (s)", "convergence time"),
        ("rmse_error_mean", "rmse_error_std", None, r"RMSE$_\mathrm{error}$ (–)",
         "RMSE of the feature error"),
        ("rmse_joint_mean", "rmse_joint_std", None, r"RMSE$_\mathrm{joint}$ (–)",
         r"RMSE of $\|e\|$ and speed $\|v\|$ (joint)"),
    ]
    n = len(rows)
    if n <= 3:  # one row of four panels; more variants: two rows of two
        fig, axes = plt.subplots(1, 4, figsize=(max(11.0, 2.0 + 3.4 * n), 4.6),
                                 layout="constrained")
    else:
        fig, axes = plt.subplots(2, 2, figsize=(max(11.0, 1.0 + 2.4 * n), 8.6),
                                 layout="constrained")
    axes = list(axes.flat)
    tick_labels = [textwrap.fill(v, 16) for v in variants]
    for ax, (mean_k, std_k, n_k, ylabel, name) in zip(axes, panels):
        means = [fnum(r.get(mean_k)) for r in rows]
        if mean_k == "success_rate":
            means = [100.0 * m for m in means]
        stds = [fnum(r.get(std_k)) if std_k else math.nan for r in rows]
        drawn = [0.0 if math.isnan(m) else m for m in means]
        errs = [0.0 if math.isnan(s) else s for s in stds]
        ax.bar(x, drawn, color=colours, edgecolor="k", lw=0.6, width=0.7, zorder=2,
               yerr=errs if std_k else None, capsize=4 if std_k else 0,
               error_kw={"elinewidth": 1.0, "ecolor": "k"})
        top = max([m + s for m, s in zip(drawn, errs)] + [0.0])
        if mean_k == "success_rate":
            top = 100.0
        elif top <= 0.0:  # nothing defined: an empty panel with its n/a notes
            top = 1.0
        ax.set_ylim(0, top * 1.18)
        for xi, r, m, s in zip(x, rows, means, stds):
            if mean_k == "success_rate":
                text = f"{r['success']}/{r['runs']}"
                if fnum(r.get("failed")) > 0:
                    text += f"\n{r['failed']} failed"
            elif math.isnan(m):
                text = "none\nconverged" if n_k else "n/a"
            else:
                d = 2 if n_k else 3
                text = f"{m:.{d}f}" + (f"\n±{s:.{d}f}" if not math.isnan(s) else "")
                if n_k:
                    text += f"\nn={r.get(n_k) or '?'}"
            y = (m if not math.isnan(m) else 0.0) + (0.0 if math.isnan(s) else s)
            ax.annotate(text, (xi, y), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=7.5, zorder=4)
        ax.set_xticks(x)
        ax.set_xticklabels(tick_labels)
        ax.set_ylabel(ylabel)
        ax.set_title(name)
        ax.grid(axis="x", visible=False)
        ax.set_axisbelow(True)
    counts = sorted({r["runs"] for r in rows}, key=lambda c: fnum(c))
    runs_txt = f"{', '.join(counts)} run{'' if counts == ['1'] else 's'}"
    fig.suptitle(f"Scenario {scenario}: mean ± std over the runs of each variant "
                 f"({runs_txt} each; times over the n converged runs)", fontsize=11)
    save(fig, out)


def nice_bins(values, nbins):
    """About nbins bins of a round width (1, 2, 2.5 or 5 x 10^k) covering the values."""
    values = [v for v in values if not math.isnan(v)] or [0.0, 1.0]
    lo, hi = min(values), max(values)
    if hi - lo < 1e-12:
        hi = lo + 1.0
    raw = (hi - lo) / nbins
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw * 0.999)
    start = math.floor(lo / step + 1e-9) * step
    edges = [start]
    while edges[-1] < hi - 1e-9:
        edges.append(edges[-1] + step)
    if len(edges) < 2:
        edges.append(start + step)
    return list(zip(edges[:-1], edges[1:])), step


def fmt_edge(z, step):
    """A bin edge with as many decimals as the bin width needs (0.5 -> 1, 2.5 -> 1, 20 -> 0)."""
    decimals = next((d for d in range(5) if abs(step * 10 ** d - round(step * 10 ** d)) < 1e-6), 4)
    return f"{z:.{decimals}f}"


def plot_envelope(scenario, variants, rows, out):
    """Starts (lateral offset vs yaw) with success/failure, and success rate over bins."""
    by_v = {v: [r for r in rows if r["variant"] == v] for v in variants}
    variants = [v for v in variants if by_v[v]]
    nv = len(variants)
    # The bin panels: |lateral|, |yaw| and distance when it varies.
    keys = [("lateral_m", r"|lateral offset| (m)", True), ("yaw_deg", r"|start yaw| (deg)", True)]
    dist = [fnum(r["distance_m"]) for r in rows]
    if dist and max(dist) - min(dist) > 1e-9:
        keys.append(("distance_m", "distance to the tag (m)", False))
    ncols = max(nv, len(keys))
    fig = plt.figure(figsize=(max(11.0, 3.9 * ncols), 8.4), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.15, 1])
    sax = top.subplots(1, nv, sharex=True, sharey=True, squeeze=False)[0]
    lat_all = [fnum(r["lateral_m"]) for r in rows]
    yaw_all = [fnum(r["yaw_deg"]) for r in rows]
    for ax, v in zip(sax, variants):
        rs = by_v[v]
        groups = [
            ("success", lambda r: r["status"] == "ok" and r["success"] == "1", "o",
             OK_COLOUR, "full"),
            ("failure", lambda r: r["status"] == "ok" and r["success"] != "1", "X",
             FAIL_COLOUR, "full"),
            ("run failed, exit ≠ 0", lambda r: r["status"] != "ok", "s", CRASH_COLOUR,
             "none"),
        ]
        for name, pick, marker, colour, fill in groups:
            sel = [r for r in rs if pick(r)]
            if not sel and name.startswith("run failed"):
                continue
            kw = {"facecolors": "none", "edgecolors": colour} if fill == "none" else {
                "color": colour, "edgecolors": "k" if marker == "o" else colour}
            ax.scatter([fnum(r["lateral_m"]) for r in sel], [fnum(r["yaw_deg"]) for r in sel],
                       marker=marker, s=46, linewidths=0.8, zorder=3,
                       label=f"{name} ({len(sel)})", **kw)
        ok = sum(r["success"] == "1" for r in rs)
        ax.set_title(f"{v}: {ok}/{len(rs)} succeeded", fontsize=9.5)
        ax.set_xlabel("start lateral offset (m, right +)")
        ax.axvline(0, color="0.6", lw=0.6, zorder=1)
        ax.axhline(0, color="0.6", lw=0.6, zorder=1)
        ax.legend(loc="best", fontsize=7.5, framealpha=0.9)
        ax.tick_params(labelleft=True)
    sax[0].set_ylabel("start yaw (deg)")
    if lat_all and yaw_all:
        lx = max(abs(v) for v in lat_all) * 1.12 or 1.0
        ly = max(abs(v) for v in yaw_all) * 1.12 or 1.0
        sax[0].set_xlim(-lx, lx)
        sax[0].set_ylim(-ly, ly)
    ranges = []
    for key, name, unit in (("distance_m", "distance", "m"), ("vertical_m", "vertical", "m"),
                            ("pixel_noise_px", "pixel noise", "px"),
                            ("dropout_rate", "dropout rate", "")):
        vals = [fnum(r.get(key)) for r in rows]
        vals = [v for v in vals if not math.isnan(v)]
        if vals:
            lo, hi = min(vals), max(vals)
            txt = f"{lo:.2f}" if hi - lo < 1e-12 else f"{lo:.2f} to {hi:.2f}"
            ranges.append(f"{name} {txt.replace('-', '−')}{' ' + unit if unit else ''}")
    top.suptitle(f"Scenario {scenario}: robustness envelope over {len(rows) // max(nv, 1)} "
                 f"random starts per variant" + (f"\n{', '.join(ranges)}" if ranges else ""),
                 fontsize=11)
    bax = bottom.subplots(1, len(keys), squeeze=False)[0]
    per_variant = max(len(by_v[v]) for v in variants)
    nbins = max(3, min(6, round(math.sqrt(per_variant))))
    w = 0.8 / nv
    for ax, (key, label, absolute) in zip(bax, keys):
        vals = [abs(fnum(r[key])) if absolute else fnum(r[key]) for r in rows]
        bins, step = nice_bins(vals + ([0.0] if absolute else []), nbins)
        for j, v in enumerate(variants):
            xs, ys, texts = [], [], []
            for k, (a, b) in enumerate(bins):
                last = k == len(bins) - 1
                sel = [r for r in by_v[v]
                       if a <= (abs(fnum(r[key])) if absolute else fnum(r[key])) <
                       b + (1e-9 if last else 0.0)]
                if not sel:
                    continue
                xs.append(k - 0.4 + w * (j + 0.5))
                ys.append(100.0 * sum(r["success"] == "1" for r in sel) / len(sel))
                texts.append(f"{sum(r['success'] == '1' for r in sel)}/{len(sel)}")
            ax.bar(xs, ys, width=w * 0.92, color=VARIANT_COLOURS[j % len(VARIANT_COLOURS)],
                   edgecolor="k", lw=0.5, label=v, zorder=2)
            for xv, yv, tx in zip(xs, ys, texts):
                ax.annotate(tx, (xv, yv), xytext=(0, 2), textcoords="offset points",
                            ha="center", va="bottom", fontsize=6.5, zorder=4)
        ax.set_xticks(range(len(bins)))
        ax.set_xticklabels([f"{fmt_edge(a, step)}–{fmt_edge(b, step)}" for a, b in bins])
        ax.set_xlabel(label)
        ax.set_ylabel("success rate (%)")
        ax.set_ylim(0, 118)
        ax.set_yticks([0, 25, 50, 75, 100])
        ax.grid(axis="x", visible=False)
        ax.set_axisbelow(True)
        ax.legend(loc="upper right", fontsize=7.5, ncol=min(nv, 3), framealpha=0.9)
    bottom.suptitle("success rate per bin (successes/starts above each bar)", fontsize=10)
    save(fig, out)


def compare(out_dir, only_scenario):
    if not os.path.isdir(out_dir):
        raise InputError(f"{out_dir}: no such compare output folder")
    table = read_csv(os.path.join(out_dir, "table.csv"), TABLE_NEED)
    runs = read_csv(os.path.join(out_dir, "runs.csv"), RUNS_NEED)
    scenarios = ordered(table, "scenario")
    if only_scenario is not None:
        if only_scenario not in scenarios:
            raise InputError(f"{out_dir}/table.csv: no scenario '{only_scenario}' "
                             f"(it has: {', '.join(scenarios) or 'none'})")
        scenarios = [only_scenario]
    load_matplotlib()
    plots = os.path.join(out_dir, "plots")
    try:
        os.makedirs(plots, exist_ok=True)
    except OSError as e:
        raise InputError(f"{plots}: cannot create ({e.strerror})")
    if only_scenario is None:  # a folder never mixes plots of two compares
        for pat in ("bars_*.png", "run_*.png", "velocity_*.png", "envelope_*.png"):
            for f in glob.glob(os.path.join(glob.escape(plots), pat)):
                os.remove(f)
    used = set()

    def name(*parts):
        base = "_".join(sanitize(p) for p in parts)
        cand, k = base, 2
        while cand in used:  # two names that sanitize alike
            cand, k = f"{base}-{k}", k + 1
        used.add(cand)
        return os.path.join(plots, cand + ".png")

    problems = []
    for sc in scenarios:
        rows = [r for r in table if r["scenario"] == sc]
        plot_bars(sc, rows, name("bars", sc))
        reps, labels = [], []
        for r in rows:
            v, seed = r["variant"], r["representative_seed"]
            if seed == "":
                warn(f"scenario {sc}, variant {v}: no representative seed (no run succeeded?)"
                     "; no run plot")
                continue
            match = [x for x in runs if x["scenario"] == sc and x["variant"] == v and
                     x["seed"] == seed]
            if not match:
                problems.append(f"runs.csv has no run of scenario {sc}, variant {v}, seed {seed}")
                continue
            d = os.path.join(out_dir, match[0]["dir"])
            try:
                run = Run(d)
            except InputError as e:
                problems.append(str(e))
                continue
            plot_run(run, name("run", sc, v),
                     title=f"Compare scenario {sc}, variant {v}: representative seed {seed}\n"
                           f"{run.describe()}")
            reps.append(run)
            labels.append(f"{v}, seed {seed}")
        if reps:
            plot_stacked(reps, labels, name("velocity", sc),
                         f"Scenario {sc}: body velocity (FRD) and feature error of each "
                         f"variant's representative seed")
        env = [x for x in runs if x["scenario"] == sc and x["distance_m"] != ""]
        if env:
            plot_envelope(sc, [r["variant"] for r in rows], env, name("envelope", sc))
    for p in problems:
        warn(p)
    return 1 if problems else 0


# ---------------------------------------------------------------------------- main


def main(argv):
    # `compare` is the subcommand, unless it is alone and names a run folder
    if argv and argv[0] == "compare" and (len(argv) > 1 or not os.path.isdir("compare")):
        ap = argparse.ArgumentParser(prog=f"{PROG} compare",
                                     description="plots of a tcmpc-ibvs compare output folder")
        ap.add_argument("out", metavar="OUT", help="compare output folder (table.csv, runs.csv)")
        ap.add_argument("--scenario", help="only this scenario")
        a = ap.parse_args(argv[1:])
        return compare(a.out, a.scenario)
    ap = argparse.ArgumentParser(
        prog=PROG, description=__doc__.split("\n")[0],
        epilog=f"Also: {PROG} compare OUT [--scenario S] (see the top of this file).")
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run folder (steps.csv, "
                    "summary.json); several: stacked, one row per run")
    ap.add_argument("-o", "--output", metavar="OUT.png", help="PNG to write")
    a = ap.parse_args(argv)
    runs = [Run(d) for d in a.runs]
    load_matplotlib()
    if len(runs) == 1:
        plot_run(runs[0], a.output or os.path.join(a.runs[0], "plot.png"))
    else:
        plot_stacked(runs, [r.describe() for r in runs], a.output or "plot.png",
                     "Body velocity (FRD) and feature error")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except InputError as e:
        warn(str(e))
        sys.exit(3)
