#!/usr/bin/env python3
"""Tune every variant of the paper's comparison by one rule, and write config/compare_tuned.yaml.

The untuned comparison (config/compare_paper.yaml) flies every controller with the program's
default gains, which favours whichever controller those defaults suit. Here each variant gets
a small grid of its own gains, every grid point is flown by `tcmpc-ibvs compare` on 20
training starts, and one rule, the same for all, picks the point:

  1. most training starts settled (compare's `success`: |e| < 0.1 to the end of the run);
  2. then the lowest mean settling time (s) + RULE_WEIGHT_S x mean RMSE_joint generated,
     both over the settled starts;
  3. then the point nearest the default gains (grid steps), then grid order.

Settling time, not the first crossing of 0.1, so that a gain that overshoots is not
rewarded; RMSE_joint generated (the paper's, before the 1 m/s limiter), so that a gain
that reaches the goal by asking for speeds the vehicle never flies pays for it. With
RULE_WEIGHT_S = 5 s a 10 % change of either term weighs about the same at the untuned
table's typical values (3.5 s, 0.7).

The grid (the default gains are on it): IBVS control.ibvs.lambda = the default times
LAMBDA_FACTORS; the MPCs control.mpc.q = the default times Q_SCALES and
control.mpc.r_delta = each of R_DELTAS on all four inputs. R stays at its default: a
common factor on Q and R (and R_delta) scales the whole cost and leaves every plan the same
(q = 20, r = 2 against 10, 1 gives the same flight to 1e-14), so a Q scale is the Q/R ratio.

The training starts: config/compare_envelope.yaml's start generator and scene (geometric
camera, its ranges and settings), one start from each envelope_seed 101..120 (the first
draw of each; every start's simulator seed is 1). The evaluation is the paper's scenarios
(nominal, dropout, edge; seeds 1-5, rendered), none of which is a training start.

  /usr/bin/python3 scripts/tune.py --jobs 2           # search, then write the tuned config
  /usr/bin/python3 scripts/tune.py --select-only      # the same choice from runs/tune's runs
  /usr/bin/python3 scripts/tune.py table runs/paper runs/tuned   # the side-by-side table

Standard library only. The same inputs give the same choice: the runs are deterministic
(compare runs them with --no-timing) and every tie is broken by a fixed order.
"""

import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass, field

RULE_WEIGHT_S = 5.0
LAMBDA_FACTORS = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)
Q_SCALES = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
R_DELTAS = (0.0, 3.0, 30.0)
TRAIN_SEEDS = tuple(range(101, 121))

PAPER_CONFIG = "config/compare_paper.yaml"
ENVELOPE_CONFIG = "config/compare_envelope.yaml"
DEFAULT_CONFIG = "config/default.yaml"
TUNED_CONFIG = "config/compare_tuned.yaml"

VARIANT_LINE = re.compile(
    r"^\s*- \{name: (?P<name>[^,{}]+), controller: (?P<controller>\w+), "
    r"kf: (?P<kf>true|false)(?:, set: \[(?P<set>.*)\])?\}\s*$")


class TuneError(Exception):
    """A config this script cannot read, or a compare that did not finish."""


@dataclass(frozen=True)
class Variant:
    name: str
    controller: str
    kf: bool
    sets: tuple = ()


@dataclass(frozen=True)
class GainPoint:
    """One grid point of one variant: its axes' values and the set entries they make."""
    variant: Variant
    index: int             # position in the variant's grid (the last tie-break)
    values: tuple          # ((axis, value), ...)
    steps_from_default: int
    sets: tuple

    @property
    def name(self):
        """The variant's name and the point's gains, e.g. 'MPC2 q5 rd3' (q: its first entry)."""
        return self.variant.name + " " + " ".join(
            re.sub(r"^control\.\w+\.(\w+)=\[?([^,\]]*).*$", r"\1\2", s).replace("r_delta", "rd")
            for s in self.sets)


@dataclass
class Score:
    """A grid point's training result (means over its settled starts)."""
    point: GainPoint
    runs: int = 0
    successes: int = 0
    settling_s: list = field(default_factory=list)
    rmse_joint_generated: list = field(default_factory=list)

    @property
    def settling_mean(self):
        return mean(self.settling_s)

    @property
    def rmse_joint_generated_mean(self):
        return mean(self.rmse_joint_generated)

    @property
    def value(self):
        """The rule's second key: mean settling time + RULE_WEIGHT_S x mean RMSE_joint."""
        if not self.successes:
            return math.inf
        return self.settling_mean + RULE_WEIGHT_S * self.rmse_joint_generated_mean


def mean(xs):
    return sum(xs) / len(xs) if xs else math.nan


def fmt(x):
    """A number as the config and the names carry it: the shortest exact-enough form."""
    return format(float(x), ".6g")


def rule_key(score):
    """The rule as a sort key: the smallest key is the chosen point."""
    return (-score.successes, round(score.value, 9), score.point.steps_from_default,
            score.point.index)


def choose(scores):
    """The chosen Score of one variant's grid (see the module docstring for the rule)."""
    if not scores:
        raise TuneError("no grid point was flown")
    return min(scores, key=rule_key)


# --- the configs -----------------------------------------------------------------------


def read_text(path):
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise TuneError(f"{path}: cannot read ({e.strerror})") from e


def read_variants(text, path):
    """The variants of a compare config written one flow mapping per line (as the shipped
    configs are); any other form is refused rather than guessed at."""
    block = variants_block(text, path)
    variants = []
    for line in block[1:]:
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        m = VARIANT_LINE.match(line)
        if not m:
            raise TuneError(f"{path}: cannot read the variant line {line.strip()!r} "
                            "(expected '- {name: N, controller: C, kf: B[, set: [k=v, ...]]}')")
        variants.append(Variant(m["name"].strip(), m["controller"], m["kf"] == "true",
                                set_entries(m["set"] or "", line, path)))
    if not variants:
        raise TuneError(f"{path}: no variants")
    return variants


def set_entries(text, line, path):
    """A variant's set list: plain `k=v, k=v` (no brackets), or quoted strings as
    variant_line writes them (values such as [1,1,1,1] hold brackets and commas)."""
    text = text.strip()
    if text.startswith('"'):
        try:
            return tuple(json.loads("[" + text + "]"))
        except ValueError as e:
            raise TuneError(f"{path}: cannot read the set list of {line.strip()!r}") from e
    if "[" in text or "]" in text:
        raise TuneError(f"{path}: quote the set entries of {line.strip()!r}")
    return tuple(s.strip() for s in text.split(",") if s.strip())


def variants_block(text, path):
    """The lines of the top-level `variants:` key, from it to the next top-level key."""
    lines = text.splitlines()
    try:
        start = lines.index("variants:")
    except ValueError as e:
        raise TuneError(f"{path}: no top-level 'variants:' line") from e
    end = start + 1
    while end < len(lines) and (not lines[end] or lines[end][0] in " #"):
        end += 1
    return lines[start:end]


def replace_variants(text, path, variant_lines):
    block = variants_block(text, path)
    lines = text.splitlines()
    start = lines.index("variants:")
    return "\n".join(lines[:start] + ["variants:"] + variant_lines +
                     lines[start + len(block):]) + "\n"


def read_defaults(path):
    """control.ibvs.lambda, control.mpc.q and control.mpc.r_delta from the defaults file
    (two-space block mappings, as scripts/write-default-config.sh writes it)."""
    found, stack = {}, []
    for line in read_text(path).splitlines():
        body = line.split("#", 1)[0].rstrip()
        if not body.strip() or ":" not in body:
            continue
        depth = (len(body) - len(body.lstrip())) // 2
        key, value = (s.strip() for s in body.split(":", 1))
        stack = stack[:depth] + [key]
        found[".".join(stack)] = value
    try:
        lam = float(found["control.ibvs.lambda"])
        q = [float(x) for x in found["control.mpc.q"].strip("[]").split(",")]
        rd = [float(x) for x in found["control.mpc.r_delta"].strip("[]").split(",")]
    except (KeyError, ValueError) as e:
        raise TuneError(f"{path}: cannot read the default gains ({e})") from e
    return {"lambda": lam, "q": q, "r_delta": rd}


def grid(variant, defaults):
    """The variant's grid points, the default among them."""
    if variant.controller == "ibvs":
        axes = [("lambda", LAMBDA_FACTORS, 1.0)]
    else:
        rd0 = defaults["r_delta"]
        if len(set(rd0)) != 1 or rd0[0] not in R_DELTAS:
            raise TuneError(f"the default control.mpc.r_delta {rd0} is not on the grid {R_DELTAS}")
        axes = [("q", Q_SCALES, 1.0), ("rd", R_DELTAS, rd0[0])]
    for name, values, default in axes:
        if default not in values:
            raise TuneError(f"the default of {name} ({default}) is not on the grid {values}")
    points = []
    combos = [[]]
    for name, values, _ in axes:
        combos = [c + [(name, v)] for c in combos for v in values]
    for i, combo in enumerate(combos):
        steps = sum(abs(values.index(v) - values.index(default))
                    for (_, v), (_, values, default) in zip(combo, axes))
        points.append(GainPoint(variant, i, tuple(combo), steps, gain_sets(combo, defaults)))
    return points


def gain_sets(combo, defaults):
    """The `set:` entries of one grid point: absolute gains, so the config reads alone."""
    sets = []
    for axis, v in combo:
        if axis == "lambda":
            sets.append(f"control.ibvs.lambda={fmt(v * defaults['lambda'])}")
        elif axis == "q":
            sets.append("control.mpc.q=[" + ",".join(fmt(v * q) for q in defaults["q"]) + "]")
        elif axis == "rd":
            sets.append("control.mpc.r_delta=[" + ",".join([fmt(v)] * 4) + "]")
    return tuple(sets)


def variant_line(name, v, sets):
    """One variant as a flow mapping; set entries quoted (they hold '[' and ',')."""
    entries = ", ".join(json.dumps(s) for s in v.sets + tuple(sets))
    kf = "true" if v.kf else "false"
    tail = f", set: [{entries}]" if entries else ""
    return f"  - {{name: {name}, controller: {v.controller}, kf: {kf}{tail}}}"


def training_config(envelope_text, seed, points):
    """The envelope config with one start from `seed` and every grid point as a variant."""
    text, n = re.subn(r"(?m)^envelope_seed: \d+$", f"envelope_seed: {seed}", envelope_text)
    text, m = re.subn(r"(?m)^(\s+)starts: \d+$", r"\g<1>starts: 1", text)
    if n != 1 or m != 1:
        raise TuneError(f"{ENVELOPE_CONFIG}: expected one 'envelope_seed:' and one 'starts:' line")
    lines = [variant_line(p.name, p.variant, p.sets) for p in points]
    head = (f"# Written by scripts/tune.py: {ENVELOPE_CONFIG}'s scene, one start from "
            f"envelope_seed {seed}, every grid point a variant.\n")
    return head + replace_variants(text, ENVELOPE_CONFIG, lines)


# --- the search ------------------------------------------------------------------------


def run_compare(cli, config, out, jobs):
    """One compare sweep; its runs are the program's own (compare's child processes)."""
    cmd = [cli, "compare", "--config", config, "--jobs", str(jobs), "--no-plots", "-q",
           "--out", out]
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise TuneError(f"{' '.join(cmd)}: exit {r.returncode}\n{r.stderr.strip()}")


def search(args, points):
    """Fly every grid point on every training start; one compare sweep per start."""
    envelope = read_text(os.path.join(args.source, ENVELOPE_CONFIG))
    os.makedirs(args.out, exist_ok=True)
    t0 = time.monotonic()
    for k, seed in enumerate(args.seeds):
        config = os.path.join(args.out, f"train-{seed}.yaml")
        with open(config, "w", encoding="utf-8") as f:
            f.write(training_config(envelope, seed, points))
        print(f"tune: start {k + 1}/{len(args.seeds)} (envelope_seed {seed}): "
              f"{len(points)} runs ...", end="", flush=True)
        run_compare(args.cli, config, os.path.join(args.out, f"train-{seed}"), args.jobs)
        el = time.monotonic() - t0
        eta = el / (k + 1) * (len(args.seeds) - k - 1)
        print(f" done, {el:.0f} s elapsed, ETA {eta:.0f} s", flush=True)


def read_scores(out, seeds, points):
    """Every grid point's Score from the sweeps' runs.csv and the runs' summary.json."""
    by_name = {p.name: Score(p) for p in points}
    for seed in seeds:
        folder = os.path.join(out, f"train-{seed}")
        path = os.path.join(folder, "runs.csv")
        try:
            with open(path, newline="", encoding="utf-8") as f:
                rows = list(csv.DictReader(f))
        except OSError as e:
            raise TuneError(f"{path}: cannot read (run the search first)") from e
        for row in rows:
            score = by_name.get(row["variant"])
            if score is None:
                raise TuneError(f"{path}: variant {row['variant']!r} is not on this grid "
                                "(the grid changed: run the search again)")
            add_run(score, row, folder)
    return [by_name[p.name] for p in points]


def add_run(score, row, folder):
    """One run into its point's Score: counted, and its values when it settled."""
    score.runs += 1
    if row["success"] != "1":
        return
    with open(os.path.join(folder, row["dir"], "summary.json"), encoding="utf-8") as f:
        s = json.load(f)
    score.successes += 1
    score.settling_s.append(s["settling_time_s"])
    score.rmse_joint_generated.append(s["rmse_joint_generated"])


def write_scores(path, scores, chosen):
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["variant", "point", "sets", "runs", "success", "settling_time_s_mean",
                    "rmse_joint_generated_mean", "score", "steps_from_default", "chosen"])
        for s in scores:
            w.writerow([s.point.variant.name, s.point.name, " ".join(s.point.sets), s.runs,
                        s.successes, f"{s.settling_mean:.4f}", f"{s.rmse_joint_generated_mean:.4f}",
                        f"{s.value:.4f}", s.point.steps_from_default,
                        int(s is chosen[s.point.variant.name])])


def describe(score):
    """One chosen point and its training result, for the config's header and the console."""
    if not score.point.sets:
        return f"{score.point.variant.name}: not tuned (default gains)"
    return (f"{score.point.name}: {score.successes}/{score.runs} settled, "
            f"{score.settling_mean:.3f} s, {score.rmse_joint_generated_mean:.4f}")


def tuned_config(paper_text, chosen, command, seeds):
    """compare_paper.yaml's scenarios with every variant's chosen gains as set entries."""
    body = paper_text.splitlines()
    while body and body[0].startswith("#"):
        body.pop(0)
    rule = (
        f"The rule, the same for every variant: on {len(seeds)} training starts "
        f"({ENVELOPE_CONFIG}'s generator and scene, one start from each envelope_seed "
        f"{seeds[0]}..{seeds[-1]}, geometric camera), the grid point with the most settled "
        f"starts, then the lowest mean settling time + {fmt(RULE_WEIGHT_S)} s x mean "
        "RMSE_joint generated (over the settled starts), then the one nearest the default "
        "gains. The grid: IBVS lambda = default x " + ", ".join(map(fmt, LAMBDA_FACTORS)) +
        "; the MPCs Q = default x " + ", ".join(map(fmt, Q_SCALES)) + " and R_delta = " +
        ", ".join(map(fmt, R_DELTAS)) + " (R at its default: only Q/R matters). "
        "Evaluated on the paper's scenes:")
    head = ["# tcmpc-ibvs compare: config/compare_paper.yaml with every variant's gains tuned.",
            "# Generated by scripts/tune.py (do not edit; run it again):", f"#   {command}"]
    head += ["# " + line for line in textwrap.wrap(rule, 88)]
    head += ["#   build/bin/tcmpc-ibvs compare --config config/compare_tuned.yaml --jobs 2 "
             "--out runs/tuned",
             "# Training result per variant (settled starts, mean settling s, RMSE_joint "
             "generated):"]
    for s in chosen.values():
        head.append(f"#   {describe(s)}")
    lines = [variant_line(s.point.variant.name, s.point.variant, s.point.sets)
             for s in chosen.values()]
    return "\n".join(head) + "\n" + replace_variants("\n".join(body) + "\n", PAPER_CONFIG, lines)


# --- the side-by-side table --------------------------------------------------------------

TABLE_COLUMNS = (("time (s)", "convergence_time_s_mean", 3),
                 ("settling (s)", "settling_time_s_mean", 3), ("RMSE_error", "rmse_error_mean", 4),
                 ("RMSE_joint generated", "rmse_joint_generated_mean", 4),
                 ("RMSE_joint flown", "rmse_joint_mean", 4))

# The paper's orderings (its Table 1): metric column, the order claimed, and its direction.
ORDERINGS = (("RMSE_error", "rmse_error_mean", ("IBVS", "MPC", "MPC1", "MPC2"), ">"),
             ("RMSE_joint generated", "rmse_joint_generated_mean",
              ("IBVS", "MPC", "MPC1", "MPC2"), ">"),
             ("time", "convergence_time_s_mean", ("IBVS", "MPC", "MPC2", "MPC1"), "<"))


def read_table(folder):
    path = os.path.join(folder, "table.csv")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return {(r["scenario"], r["variant"]): r for r in csv.DictReader(f)}
    except OSError as e:
        raise TuneError(f"{path}: cannot read (run that compare first)") from e


def cell(row, column):
    v = row.get(column, "") if row else ""
    return float(v) if v not in ("", None) else None


def side_by_side(untuned, tuned, scenario, columns, gains):
    """Markdown: per variant, each column untuned | tuned, and the tuned gains."""
    variants = [v for (s, v) in untuned if s == scenario]
    head = (["method"] + [f"{h} {w}" for h, _, _ in columns for w in ("untuned", "tuned")] +
            ["tuned gains"])
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for v in variants:
        f = [v]
        for _, col, dec in columns:
            for t in (untuned, tuned):
                x = cell(t.get((scenario, v)), col)
                f.append("—" if x is None else f"{x:.{dec}f}")
        f.append(gains.get(v, "—"))
        out.append("| " + " | ".join(f) + " |")
    return "\n".join(out)


def tuned_gains(untuned_folder, tuned_folder):
    """Per variant, the set entries the tuned sweep's config adds, shortened ('q 5, rd 3')."""
    def sets(folder):
        path = os.path.join(folder, "compare.yaml")
        return {v.name: v.sets for v in read_variants(read_text(path), path)}
    before, after = sets(untuned_folder), sets(tuned_folder)
    gains = {}
    for name, entries in after.items():
        added = [e for e in entries if e not in before.get(name, ())]
        gains[name] = ", ".join(
            re.sub(r"^control\.\w+\.(\w+)=\[?([^,\]]*).*$", r"\1 \2", e).replace("r_delta", "rd")
            for e in added) or "default"
    return gains


def ordering(table, scenario, names, column, direction):
    """The claimed order's neighbouring pairs: (a, b, holds) at the table's decimals, or
    None when a value is missing."""
    xs = [cell(table.get((scenario, n)), column) for n in names]
    if any(x is None for x in xs):
        return None
    better = (lambda a, b: a > b) if direction == ">" else (lambda a, b: a < b)
    return [(f"{a} {x:.4g}", f"{b} {y:.4g}", better(x, y), x == y)
            for a, b, x, y in zip(names, names[1:], xs, xs[1:])]


def orderings_report(untuned, tuned, scenario):
    """Each of the paper's orderings, with the paper's MPC2 and with MPC2 (held), the
    default formulation: whether all of it holds, untuned and tuned, and which
    neighbouring pairs do."""
    lines = []
    for label, column, names, d in ORDERINGS:
        for ns in (names, tuple("MPC2 (held)" if n == "MPC2" else n for n in names)):
            parts = []
            for which, t in (("untuned", untuned), ("tuned", tuned)):
                pairs = ordering(t, scenario, ns, column, d)
                if pairs is None:
                    parts.append(f"{which}: —")
                    continue
                detail = ", ".join(f"{a} {d} {b} {'yes' if ok else ('no, equal' if eq else 'no')}"
                                   for a, b, ok, eq in pairs)
                parts.append(f"{which}: {'yes' if all(p[2] for p in pairs) else 'no'} ({detail})")
            lines.append(f"- {label} {f' {d} '.join(ns)}: " + "; ".join(parts))
    return "\n".join(lines)


def print_tables(args):
    untuned, tuned = read_table(args.untuned), read_table(args.tuned)
    gains = tuned_gains(args.untuned, args.tuned)
    columns = [c for c in TABLE_COLUMNS if not args.brief or c[1] != "settling_time_s_mean"]
    scenarios = args.scenario or sorted({s for s, _ in untuned}, key=lambda s: (s != "nominal", s))
    for s in scenarios:
        print(f"### {s}\n\n{side_by_side(untuned, tuned, s, columns, gains)}\n")
        if not args.brief:
            print(orderings_report(untuned, tuned, s) + "\n")


# --- the command -------------------------------------------------------------------------


def seed_range(text):
    m = re.fullmatch(r"(\d+)-(\d+)", text)
    if not m or int(m[1]) > int(m[2]):
        raise argparse.ArgumentTypeError(f"{text!r}: expected FIRST-LAST, e.g. 101-120")
    return tuple(range(int(m[1]), int(m[2]) + 1))


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command")
    t = sub.add_parser("table", help="the untuned and tuned tables side by side, and the "
                       "paper's orderings in each")
    t.add_argument("untuned", help="compare folder of config/compare_paper.yaml")
    t.add_argument("tuned", help="compare folder of config/compare_tuned.yaml")
    t.add_argument("--scenario", action="append", help="only this scenario (repeatable)")
    t.add_argument("--brief", action="store_true", help="no settling column, no orderings")
    p.add_argument("--source", default=".", help="the checkout (default: .)")
    p.add_argument("--cli", default="build/bin/tcmpc-ibvs", help="the tcmpc-ibvs binary")
    p.add_argument("--out", default="runs/tune", help="the training sweeps' folder")
    p.add_argument("--jobs", type=int, default=2, help="compare --jobs (default 2)")
    p.add_argument("--seeds", type=seed_range, default=TRAIN_SEEDS,
                   help="envelope seeds of the training starts (default 101-120)")
    p.add_argument("--variant", action="append", help="tune only this variant (repeatable; "
                   "the others keep their default gains in the written config)")
    p.add_argument("--select-only", action="store_true",
                   help="choose from the runs already in --out; fly nothing")
    p.add_argument("--write", default=TUNED_CONFIG,
                   help=f"the tuned config (default {TUNED_CONFIG})")
    return p.parse_args(argv)


def tune(args):
    if not args.select_only and not (os.path.isfile(args.cli) and os.access(args.cli, os.X_OK)):
        raise TuneError(f"--cli {args.cli}: not an executable (build it first, or pass the "
                        "tcmpc-ibvs binary)")
    paper_path = os.path.join(args.source, PAPER_CONFIG)
    paper = read_text(paper_path)
    variants = read_variants(paper, paper_path)
    if args.variant:
        unknown = set(args.variant) - {v.name for v in variants}
        if unknown:
            raise TuneError(f"--variant {sorted(unknown)[0]!r}: not a variant of {PAPER_CONFIG}")
    defaults = read_defaults(os.path.join(args.source, DEFAULT_CONFIG))
    tuned = [v for v in variants if not args.variant or v.name in args.variant]
    points = [p for v in tuned for p in grid(v, defaults)]
    print(f"tune: {len(tuned)} variants, {len(points)} grid points, "
          f"{len(args.seeds)} training starts: {len(points) * len(args.seeds)} runs")
    if not args.select_only:
        search(args, points)
    scores = read_scores(args.out, args.seeds, points)
    chosen = {v.name: choose([s for s in scores if s.point.variant == v]) for v in tuned}
    write_scores(os.path.join(args.out, "scores.csv"), scores, chosen)
    for v in variants:  # untuned ones keep the defaults: a point with no set entries
        if v.name not in chosen:
            chosen[v.name] = Score(GainPoint(v, 0, (), 0, ()))
    chosen = {v.name: chosen[v.name] for v in variants}
    command = "/usr/bin/python3 scripts/tune.py --jobs 2" + "".join(
        f" --variant '{n}'" for n in (args.variant or []))
    with open(args.write, "w", encoding="utf-8") as f:
        f.write(tuned_config(paper, chosen, command, args.seeds))
    for s in chosen.values():
        print(f"  {describe(s)}")
    print(f"  wrote {args.write} and {os.path.join(args.out, 'scores.csv')}")


def main(argv):
    args = parse_args(argv)
    try:
        if args.command == "table":
            print_tables(args)
        else:
            tune(args)
    except TuneError as e:
        print(f"tune.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
