#!/usr/bin/env python3
"""Derives the Kalman filter's noise from flight logs (docs/filter.md): no hand tuning.

For each run folder (steps.csv and summary.json of `tcmpc-ibvs simulate`):
  * velocity lag: the time constant tau per input (vx, vy, vz, wz) of a first-order
    response v' = (u - v) / tau that best explains the true velocity (true_v*, true_wz)
    from the commands sent (u_*), over the servo phase; and the rms of what it leaves,
    the velocity-tracking error: kf.velocity_lag_s and kf.velocity_noise_std;
  * corner noise: the sigma that makes the median measurement NEES (summary.json's
    meas_nees_median, under the kf_pixel_noise_std the run assumed) equal to
    chi-square(4)'s median 3.357: sigma = assumed * sqrt(median / 3.357), the
    kf.pixel_noise_std for which R describes the detector (corner_jitter_px beside it).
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


def residuals(rows, name, truth, tau, ts):
    """Mean true velocity over each frame interval minus the model's, servo phase only."""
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
    return out


def rms(v):
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders of tcmpc-ibvs simulate")
    args = ap.parse_args()
    logs = [load(r) for r in args.runs]
    ts = float(logs[0][1]["t"]) - float(logs[0][0]["t"])
    lags, noise = [], []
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
            f"kf.velocity_noise_std=[{', '.join(f'{x:.3f}' for x in noise)}]"]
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
