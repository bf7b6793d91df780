#!/usr/bin/env python3
"""scripts/tune.py's rule, its reading of compare's outputs and its grid, on small fixed
tables (no runs are flown). Usage: python3 tests/tune_test.py SOURCE_DIR"""

import csv
import json
import os
import sys
import tempfile
import unittest

SOURCE = sys.argv.pop(1) if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
sys.path.insert(0, os.path.join(SOURCE, "scripts"))
import tune  # noqa: E402

MPC2 = tune.Variant("MPC2", "mpc2", False)


def point(index, steps=1, variant=MPC2):
    return tune.GainPoint(variant, index, (("q", float(index)),), steps,
                          (f"control.mpc.q=[{index},{index},{index},{index}]",))


def score(index, successes, settling, rmse, steps=1, runs=20):
    """A Score whose settled runs all have the given settling time and RMSE_joint."""
    s = tune.Score(point(index, steps), runs=runs, successes=successes)
    s.settling_s = [settling] * successes
    s.rmse_joint_generated = [rmse] * successes
    return s


class Rule(unittest.TestCase):
    def test_more_settled_starts_win_over_a_better_score(self):
        fewer = score(0, 19, 2.0, 0.5)
        more = score(1, 20, 4.0, 0.9)
        self.assertIs(tune.choose([fewer, more]), more)

    def test_among_equally_settled_the_lowest_settling_plus_weighted_rmse_wins(self):
        # Settling time alone would pick `fast`, RMSE_joint alone `smooth`; with the weight
        # of 5 s: fast 3.0 + 4.0 = 7.0, middle 3.5 + 3.0 = 6.5, smooth 4.2 + 2.5 = 6.7.
        self.assertEqual(tune.RULE_WEIGHT_S, 5.0)
        fast = score(0, 20, 3.0, 0.8)
        middle = score(1, 20, 3.5, 0.6)
        smooth = score(2, 20, 4.2, 0.5)
        self.assertIs(tune.choose([fast, middle, smooth]), middle)

    def test_an_equal_score_keeps_the_point_nearest_the_default(self):
        far = score(0, 20, 3.0, 0.6, steps=2)
        default = score(1, 20, 3.0, 0.6, steps=0)
        near = score(2, 20, 3.0, 0.6, steps=1)
        self.assertIs(tune.choose([far, default, near]), default)

    def test_a_point_that_never_settled_is_not_chosen_over_one_that_did(self):
        never = score(0, 0, 0.0, 0.0, steps=0)
        once = score(1, 1, 9.0, 2.0)
        self.assertIs(tune.choose([never, once]), once)


class ReadScores(unittest.TestCase):
    def test_unsettled_runs_count_as_runs_and_only_settled_ones_are_averaged(self):
        pts = [point(1), point(2)]
        runs = {  # (variant, dir) -> success, settling_time_s, rmse_joint_generated
            101: [(pts[0], "a", 1, 2.0, 0.6), (pts[1], "b", 0, None, 3.0)],
            102: [(pts[0], "a", 1, 4.0, 0.8), (pts[1], "b", 1, 5.0, 0.7)],
        }
        with tempfile.TemporaryDirectory() as out:
            for seed, rows in runs.items():
                write_training_folder(os.path.join(out, f"train-{seed}"), rows)
            got = tune.read_scores(out, (101, 102), pts)
        self.assertEqual([(s.runs, s.successes) for s in got], [(2, 2), (2, 1)])
        self.assertAlmostEqual(got[0].settling_mean, 3.0)
        self.assertAlmostEqual(got[0].rmse_joint_generated_mean, 0.7)
        self.assertAlmostEqual(got[1].settling_mean, 5.0)
        self.assertAlmostEqual(got[1].rmse_joint_generated_mean, 0.7)  # not (3.0 + 0.7) / 2


class Orderings(unittest.TestCase):
    def test_an_ordering_holds_only_when_every_neighbouring_pair_is_strictly_in_order(self):
        table = {("s", n): {"rmse_error_mean": x} for n, x in
                 (("IBVS", "0.5"), ("MPC", "0.4"), ("MPC1", "0.3"), ("MPC2", "0.3"))}
        names = ("IBVS", "MPC", "MPC1", "MPC2")
        pairs = tune.ordering(table, "s", names, "rmse_error_mean", ">")
        self.assertEqual([p[2] for p in pairs], [True, True, False])  # MPC1 = MPC2: not below
        self.assertEqual(pairs[2][3], True)
        rising = tune.ordering(table, "s", names[:3], "rmse_error_mean", "<")
        self.assertEqual([p[2] for p in rising], [False, False])
        self.assertIsNone(tune.ordering(table, "s", ("IBVS", "TC-MPC"), "rmse_error_mean", ">"))


def write_training_folder(folder, rows):
    """runs.csv and each run's summary.json, as compare writes them (the columns read)."""
    os.makedirs(folder)
    with open(os.path.join(folder, "runs.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["scenario", "variant", "seed", "dir", "status", "exit_code", "success"])
        for p, d, ok, settling, rmse in rows:
            w.writerow(["envelope", p.name, 1, d, "ok", 0, ok])
            os.makedirs(os.path.join(folder, d))
            with open(os.path.join(folder, d, "summary.json"), "w") as s:
                json.dump({"settling_time_s": settling, "rmse_joint_generated": rmse}, s)


class Grid(unittest.TestCase):
    def setUp(self):
        self.defaults = tune.read_defaults(os.path.join(SOURCE, tune.DEFAULT_CONFIG))
        paper = os.path.join(SOURCE, tune.PAPER_CONFIG)
        self.variants = tune.read_variants(tune.read_text(paper), paper)

    def test_every_variants_grid_holds_its_default_gains_at_zero_steps(self):
        lam, q, rd = (self.defaults[k] for k in ("lambda", "q", "r_delta"))
        for v in self.variants:
            at_default = [p for p in tune.grid(v, self.defaults) if p.steps_from_default == 0]
            self.assertEqual(len(at_default), 1, v.name)
            want = ((f"control.ibvs.lambda={tune.fmt(lam)}",) if v.controller == "ibvs" else
                    ("control.mpc.q=[" + ",".join(map(tune.fmt, q)) + "]",
                     "control.mpc.r_delta=[" + ",".join(map(tune.fmt, rd)) + "]"))
            self.assertEqual(at_default[0].sets, want, v.name)

    def test_the_tuned_config_is_the_papers_with_the_chosen_set_entries_added(self):
        chosen = {v.name: tune.Score(tune.grid(v, self.defaults)[-1]) for v in self.variants}
        paper = tune.read_text(os.path.join(SOURCE, tune.PAPER_CONFIG))
        text = tune.tuned_config(paper, chosen, "cmd", (101, 120))
        got = tune.read_variants(text, "tuned")
        self.assertEqual([v.name for v in got], [v.name for v in self.variants])
        for old, new in zip(self.variants, got):
            self.assertEqual(new.controller, old.controller)
            self.assertEqual(new.kf, old.kf)
            self.assertEqual(new.sets, old.sets + chosen[old.name].point.sets)
        self.assertEqual(text.split("\nscenarios:\n", 1)[1], paper.split("\nscenarios:\n", 1)[1])


class HostileArguments(unittest.TestCase):
    def test_a_cli_that_is_not_an_executable_is_a_clear_error_before_anything_runs(self):
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "tune")
            rc = tune.main(["--source", SOURCE, "--cli", os.path.join(d, "no-such-binary"),
                            "--out", out, "--write", os.path.join(d, "tuned.yaml")])
            self.assertEqual(rc, 2)
            self.assertFalse(os.path.exists(out))


if __name__ == "__main__":
    unittest.main()
