#!/usr/bin/python3
"""A course flight as one picture: the top view of the path through the gates (sim.course
of the run's config.yaml, the true positions of steps.csv) and one camera image of a
--save-images run with the opening the features measured drawn over it.

usage: course_figure.py PATH_RUN IMAGE_RUN FRAME OUT.png
  PATH_RUN   a simulate run folder (config.yaml, steps.csv) of the course
  IMAGE_RUN  a simulate --save-images run folder (run_Images/, steps.csv, config.yaml)
  FRAME      the frame of IMAGE_RUN to show (one with detected = 1)
The measured opening is the square the features q = (x_n, y_n, a_n, theta) describe: its
centre x_n / a_n, y_n / a_n (normalised), its side sqrt(a) with a_n = Z* sqrt(a* / a), turned
by theta, in the level virtual camera (the image's roll and pitch are small while servoing).
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402


def load(run):
    with open(run + "/config.yaml") as f:
        cfg = yaml.safe_load(f)
    with open(run + "/steps.csv") as f:
        rows = list(csv.DictReader(f))
    return cfg, rows


def top_view(ax, cfg, rows):
    c = cfg["sim"]["course"]
    ax.plot([float(r["true_y"]) for r in rows], [float(r["true_x"]) for r in rows],
            color="tab:blue", lw=1.2, label="path (true)")
    for i in range(0, len(c), 5):
        n, e, _, yaw, size = c[i:i + 5]
        psi = math.radians(yaw)
        re, rn = math.cos(psi), -math.sin(psi)  # right of the gate, (east, north)
        h = 0.5 * size
        ax.plot([e - h * re, e + h * re], [n - h * rn, n + h * rn], color="tab:orange", lw=4)
        ax.annotate("gate %d" % (i // 5 + 1), (e + 0.4, n - 0.3), fontsize=8)
        ax.arrow(e, n, 0.5 * math.sin(psi), 0.5 * math.cos(psi), head_width=0.12,
                 color="tab:orange")
    ax.plot(float(rows[0]["true_y"]), float(rows[0]["true_x"]), "ko", ms=4, label="start")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("top view", fontsize=9)


def level_to_real(x, y, roll, pitch):
    """A normalised point of the level virtual camera in the real (tilted) forward camera:
    the ray turned back by the pitch about the camera's x axis, then by the roll about its
    optical axis (checked by eye on a rendered gate: the square lands on the opening)."""
    pitch, roll = -pitch, -roll
    cp, sp = math.cos(pitch), math.sin(pitch)
    y1, z1 = cp * y - sp, sp * y + cp
    x, y = x / z1, y1 / z1
    cr, sr = math.cos(roll), math.sin(roll)
    return cr * x + sr * y, -sr * x + cr * y


def camera_view(ax, cfg, rows, run, frame):
    img = mpimg.imread("%s/run_Images/img_%06d.png" % (run, frame))
    ax.imshow(img, cmap="gray", vmin=0, vmax=1)
    r = rows[frame]
    cam, tgt = cfg["camera"], cfg["target"]
    k = cam["intrinsics"] if "intrinsics" in cam else cam
    px, py, u0, v0 = k["px"], k["py"], k["u0"], k["v0"]
    gate = tgt["kind"] == "gate"
    side, depth = (tgt["gate_size"], tgt["gate_distance"]) if gate else (
        tgt["tag_size"], tgt["desired_distance"])
    if r["detected"] == "1":
        xn, yn, an, th = (float(r[c]) for c in ("z_xn", "z_yn", "z_an", "z_theta"))
        xg, yg = xn / an, yn / an
        s = side / depth * depth / an  # side in normalised units: sqrt(a*) Z* / a_n
        corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)]
        ct, st = math.cos(th), math.sin(th)
        roll, pitch = float(r["true_roll"]), float(r["true_pitch"])
        us, vs = [], []
        for a, b in corners:
            x, y = xg + s * (ct * a - st * b), yg + s * (st * a + ct * b)
            x, y = level_to_real(x, y, roll, pitch)
            us.append(u0 + px * x)
            vs.append(v0 + py * y)
        ax.plot(us, vs, color="lime", lw=1.5, label="measured opening")
        ax.legend(fontsize=8, loc="lower right")
    ax.set_title("camera, t = %s s (%s detector)" % (r["t"][:5], tgt["kind"]), fontsize=9)
    ax.axis("off")


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    path_run, image_run, frame, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1, 1.3]})
    cfg, rows = load(path_run)
    top_view(a, cfg, rows)
    icfg, irows = load(image_run)
    camera_view(b, icfg, irows, image_run, frame)
    fig.tight_layout()
    fig.savefig(out, dpi=80)


if __name__ == "__main__":
    main()
