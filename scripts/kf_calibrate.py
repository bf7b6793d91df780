#!/usr/bin/env python3
"""Derives the Kalman filter's noise from flight logs (docs/filter.md): no hand tuning.

For each run folder (steps.csv and summary.json of `tcmpc-ibvs simulate`):
  * velocity lag: the time constant tau per input (vx, vy, vz, wz) of a first-order
    response v' = (u - v) / tau that best explains the true velocity (true_v*, true_wz)
    from the commands sent (u_*), over the servo phase; and the rms of what it leaves,
    the velocity-tracking error: kf.velocity_lag_s, and kf.velocity_noise_std for
    kf.tracking_error=white;
  * the tracking error as a state (kf.tracking_error=gauss_markov): its level against
    what the lag model has still to follow, e^2 = std^2 + (gain |u - v|)^2 (least
    squares), and its correlation time (autocorrelation down to 1/e):
    kf.tracking_error_std, kf.tracking_error_gain, kf.tracking_error_time_s (a starting
    point: the innovation statistics below are the check, and the last word);
  * corner noise: the sigma that makes the median measurement NEES (summary.json's
    meas_nees_median, under the kf_pixel_noise_std the run assumed) equal to
    chi-square(4)'s median 3.357: sigma = assumed * sqrt(median / 3.357), the
    kf.pixel_noise_std for which R describes the detector (corner_jitter_px beside it).
  * innovation statistics (the filter's own check, from the nu_* columns of steps.csv):
    over the fused updates (kf_status accepted, mission not done), the mean NIS (4 when
    the models are right), each component's normalised innovation variance
    mean(nu_i^2) (1) and its lag-1 autocorrelation over consecutive updates (0: white),
    per run and pooled.
Prints the values pooled over all runs as a `--set` line. Standard library only.

    scripts/kf_calibrate.py runs/cal-1 runs/cal-2 ...
"""
import argparse
import csv
import json
import math
import os
import sys

INPUTS = [("vx", "true_vx"), ("vy", "true_vy"), ("vz", "true_vz"), ("wz", "true_wz")]
CHI2_4_MEDIAN = 3.357  # median of chi-square with 4 dof
TAUS = [0.0] + [round(0.01 * k, 2) for k in range(1, 151)]  # s


def load(run):
    path = os.path.join(run, "steps.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"kf_calibrate: {path}: {e.strerror}")
    if not rows or "true_wz" not in rows[0]:
        sys.exit(f"kf_calibrate: {path}: no true velocity columns (a simulate run is needed)")
    return rows


def residuals(rows, name, truth, tau, ts, lead=None):
    """Mean true velocity over each frame interval minus the model's, servo phase only;
    `lead` (a list) gets |u - v_model| at the start of each interval beside them."""
    out = []
    v_model = float(rows[0][truth])
    for k in range(1, len(rows)):
        u = float(rows[k - 1]["u_" + name])
        v0 = v_model
        if tau > 0.0:
            a = math.exp(-ts / tau)
            v_model = u + (v0 - u) * a
            mean_model = u + (v0 - u) * tau / ts * (1.0 - a)
        else:
            v_model = mean_model = u
        if rows[k - 1]["phase"] != "servo":
            v_model = float(rows[k][truth])  # other phases: restart on the truth
            continue
        mean_true = 0.5 * (float(rows[k - 1][truth]) + float(rows[k][truth]))
        out.append(mean_true - mean_model)
        if lead is not None:
            lead.append(abs(u - v0))
    return out


NU = ["nu_xn", "nu_yn", "nu_an", "nu_theta"]


def innovations(rows):
    """The fused updates' NIS and normalised innovations, None between non-consecutive ones."""
    out = []
    for r in rows:
        if r.get("kf_status") == "accepted" and r.get("phase") != "done" and r.get(NU[0]):
            out.append((float(r["nis"]), [float(r[c]) for c in NU]))
        elif out and out[-1] is not None:
            out.append(None)
    return out


def innovation_stats(seq):
    """(updates, mean NIS, [variance per component], [lag-1 autocorrelation per component])."""
    ups = [x for x in seq if x is not None]
    if not ups:
        return None
    nis = sum(x[0] for x in ups) / len(ups)
    var = [sum(x[1][i] ** 2 for x in ups) / len(ups) for i in range(4)]
    ac = []
    for i in range(4):
        pairs = [(a[1][i], b[1][i]) for a, b in zip(seq, seq[1:]) if a is not None and b is not None]
        num = sum(a * b for a, b in pairs)
        den = math.sqrt(sum(a * a for a, _ in pairs) * sum(b * b for _, b in pairs))
        ac.append(num / den if den > 0 else float("nan"))
    return len(ups), nis, var, ac


def print_innovations(names, logs):
    if not logs or NU[0] not in logs[0][0]:
        print("innovations: no nu_* columns in steps.csv (a run with the filter is needed)")
        return
    print("innovations (fused updates): NIS mean | nu variance x_n y_n a_n theta | lag-1 autocorr.")
    pooled = []
    for name, rows in zip(names, logs):
        seq = innovations(rows)
        pooled += seq + [None]
        st = innovation_stats(seq)
        if st:
            print(f"  {name}: {st[0]} updates, NIS {st[1]:.2f} | "
                  + " ".join(f"{v:.2f}" for v in st[2]) + " | " + " ".join(f"{a:.2f}" for a in st[3]))
    st = innovation_stats(pooled)
    if st:
        print(f"  pooled: {st[0]} updates, NIS {st[1]:.2f} | "
              + " ".join(f"{v:.2f}" for v in st[2]) + " | " + " ".join(f"{a:.2f}" for a in st[3]))


def tracking_error_fit(logs, name, truth, tau, ts):
    """The gauss_markov model of the tracking error e that the lag tau leaves:
    e^2 = std^2 + (gain |u - v|)^2 by least squares on the squares (non-negative), and the
    correlation time T: the lag at which e's autocorrelation (pooled over the runs) falls
    to 1/e, in s."""
    res, lead, series = [], [], []
    for rows in logs:
        ld = []
        r = residuals(rows, name, truth, tau, ts, ld)
        res += r
        lead += ld
        series.append(r)
    n = len(res)
    if n < 3:
        return float("nan"), float("nan"), float("nan")
    xs = [l * l for l in lead]
    ys = [e * e for e in res]
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    slope = max(0.0, sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx) if sxx > 0 else 0.0
    base = max(0.0, my - slope * mx)
    var0 = sum(ys)
    T = float("nan")
    for lag in range(1, 200):
        c = sum(a * b for r in series for a, b in zip(r, r[lag:]))
        if var0 > 0 and c / var0 < math.exp(-1.0):
            T = lag * ts
            break
    return math.sqrt(base), math.sqrt(slope), T


def rms(v):
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders of tcmpc-ibvs simulate")
    args = ap.parse_args()
    logs = [load(r) for r in args.runs]
    print_innovations(args.runs, logs)
    ts = float(logs[0][1]["t"]) - float(logs[0][0]["t"])
    lags, noise = [], []
    te_std, te_gain, te_time = [], [], []
    for name, truth in INPUTS:
        best = None
        for tau in TAUS:
            res = [x for rows in logs for x in residuals(rows, name, truth, tau, ts)]
            s = rms(res)
            if best is None or s < best[1]:
                best = (tau, s)
        raw = rms([x for rows in logs for x in residuals(rows, name, truth, 0.0, ts)])
        lags.append(best[0])
        noise.append(best[1])
        print(f"{name}: tau {best[0]:.2f} s, tracking error rms {best[1]:.4f} "
              f"(command as flown: {raw:.4f})")
        std0, gain, T = tracking_error_fit(logs, name, truth, best[0], ts)
        te_std.append(std0)
        te_gain.append(gain)
        te_time.append(T)
        print(f"    gauss_markov: std {std0:.4f} + gain {gain:.3f} x |u - v|, correlation time {T:.2f} s")
    sigmas, jitter = [], []
    for run in args.runs:
        try:
            with open(os.path.join(run, "summary.json")) as f:
                summary = json.load(f)
        except (OSError, ValueError):
            continue
        med, assumed = summary.get("meas_nees_median"), summary.get("kf_pixel_noise_std")
        if med and assumed:
            sigmas.append(assumed * math.sqrt(med / CHI2_4_MEDIAN))
        if summary.get("corner_jitter_px") is not None:
            jitter.append(summary["corner_jitter_px"])
    sets = [f"kf.velocity_lag_s=[{', '.join(f'{x:.2f}' for x in lags)}]",
            f"kf.tracking_error_std=[{', '.join(f'{x:.4f}' for x in te_std)}]",
            f"kf.tracking_error_gain=[{', '.join(f'{x:.3f}' for x in te_gain)}]",
            f"kf.tracking_error_time_s=[{', '.join(f'{x:.2f}' for x in te_time)}]"]
    print(f"white model (kf.tracking_error=white): --set kf.velocity_noise_std="
          f"[{', '.join(f'{x:.3f}' for x in noise)}]")
    if sigmas:
        px = math.sqrt(sum(x * x for x in sigmas) / len(sigmas))
        j = f", corner jitter {sum(jitter) / len(jitter):.3f} px" if jitter else ""
        print(f"corner noise {px:.3f} px (median NEES over {len(sigmas)} runs){j}")
        sets.append(f"kf.pixel_noise_std={px:.3f}")
    else:
        print("corner noise: no meas_nees_median in the summaries (run with the filter on)")
    print("--set " + " --set ".join(sets))


if __name__ == "__main__":
    main()
