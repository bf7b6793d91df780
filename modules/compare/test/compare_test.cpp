// The sweep's pieces without running a simulation: config checks, the job list and its
// shards, the aggregation of run summaries into the table, the regression gate.
#include "tcmpc/compare/compare.h"
#include "tcmpc/runner/summary.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "tcmpc/testing/files.h"

namespace tcmpc::compare {
namespace {

namespace fs = std::filesystem;

fs::path tmpDir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("tcmpc_compare_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path writeText(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p;
}

const char* kConfig = R"(seeds: [1, 2, 3]
camera_mode: geometric
variants:
  - {name: IBVS, controller: ibvs, kf: false}
  - {name: TC-MPC+KF, controller: tcmpc, set: [control.mpc.horizon=12]}
scenarios:
  - {name: nominal, set: [mission.enabled=false]}
  - name: envelope
    type: envelope
    starts: 4
    ranges: {lateral: [-0.5, 0.5], yaw_deg: [-10, 10]}
)";

TEST(CompareConfig, ReadsVariantsScenariosAndSeeds) {
  const fs::path d = tmpDir("read");
  const CompareConfig c = loadCompareConfig(writeText(d / "c.yaml", kConfig).string());
  ASSERT_EQ(c.variants.size(), 2u);
  EXPECT_EQ(c.variants[1].name, "TC-MPC+KF");
  EXPECT_TRUE(c.variants[1].kf);  // the default
  EXPECT_FALSE(c.variants[0].kf);
  EXPECT_EQ(c.variants[1].sets, std::vector<std::string>{"control.mpc.horizon=12"});
  ASSERT_EQ(c.scenarios.size(), 2u);
  EXPECT_TRUE(c.scenarios[1].envelope);
  EXPECT_EQ(c.scenarios[1].ranges.lateral[0], -0.5);
  EXPECT_EQ(c.seeds, (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(loadCompareConfig((d / "c.yaml").string(), 5).seeds.size(), 5u);  // --repeats
}

TEST(CompareConfig, EveryMistakeIsNamed) {
  const fs::path d = tmpDir("bad");
  const auto fails = [&](const std::string& text, const std::string& says) {
    try {
      loadCompareConfig(writeText(d / "c.yaml", text).string());
      ADD_FAILURE() << "accepted: " << text;
    } catch (const CompareConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  fails("variants: []\nscenarios: [{name: a}]\n", "variants");
  fails("variants: [{name: a, controller: ibvs}]\n", "scenarios");
  fails("variants: [{name: a, controller: ibvs, colour: red}]\nscenarios: [{name: s}]\n",
        "variants[0].colour: unknown key");
  fails(
      "variants: [{name: a, controller: ibvs}, {name: a, controller: mpc}]\nscenarios: "
      "[{name: s}]\n",
      "used twice");
  fails("variants: [{name: a, controller: ibvs}]\nscenarios: [{name: s, type: sweep}]\n",
        "must be simulate or envelope");
  fails("variants: [{name: a, controller: ibvs}]\nscenarios: [{name: s, type: envelope}]\n",
        "starts");
  fails("variants: [{name: a, controller: ibvs, set: [nokey]}]\nscenarios: [{name: s}]\n",
        "not key=value");
  fails("variants: [{name: a, controller: ibvs}]\nscenarios: [{name: s}]\nseeds: [-1]\n", "seeds");
  fails("[1, 2]\n", "mapping");
  // Names checked against the controllers' and the simulator's name tables.
  fails("variants: [{name: a, controller: pid}]\nscenarios: [{name: s}]\n",
        "variants[0].controller = pid: must be one of ibvs, mpc, mpc1, mpc2, tcmpc");
  fails(
      "variants: [{name: a, controller: ibvs}, {name: b, controller: TCMPC}]\n"
      "scenarios: [{name: s}]\n",
      "variants[1].controller = TCMPC");
  fails("camera_mode: fisheye\nvariants: [{name: a, controller: ibvs}]\nscenarios: [{name: s}]\n",
        "camera_mode = fisheye: must be one of geometric, render");
}

TEST(CompareConfig, ANameMustBeOnePlainFolderAndASeedListedOnce) {
  const fs::path d = tmpDir("names");
  const auto bad = [&](const std::string& seeds, const std::string& variant,
                       const std::string& scenario, const std::string& says) {
    const std::string text = "seeds: " + seeds + "\nvariants: [{name: " + variant +
                             ", controller: ibvs}]\nscenarios: [{name: " + scenario + "}]\n";
    try {
      loadCompareConfig(writeText(d / "c.yaml", text).string());
      ADD_FAILURE() << "accepted: " << text;
    } catch (const CompareConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  bad("[1, 2, 1]", "a", "s", "seeds: 1 is listed twice");
  bad("[1, 2]", "'..'", "s", "variants[0].name = '..': is a path step");
  bad("[1, 2]", "'.'", "s", "variants[0].name = '.': is a path step");
  bad("[1, 2]", "''", "s", "variants[0].name = '': is empty");
  bad("[1, 2]", "'a/b'", "s", "variants[0].name = 'a/b': has a '/'");
  bad("[1, 2]", "'/abs'", "s", "variants[0].name = '/abs': has a '/'");
  bad("[1, 2]", "'a\\b'", "s", "variants[0].name = 'a\\b': has a '/'");
  bad("[1, 2]", "\"a\\0b\"", "s", "variants[0].name = 'a\\0b': has a '/', '\\' or NUL");
  bad("[1, 2]", "a", "'..'", "scenarios[0].name = '..': is a path step");
  bad("[1, 2]", "a", "'x/../..'", "scenarios[0].name = 'x/../..': has a '/'");
  // A name of dots that is no path step is a plain folder.
  EXPECT_NO_THROW(loadCompareConfig(
      writeText(d / "c.yaml", "variants: [{name: '...', controller: ibvs}]\nscenarios: "
                              "[{name: s}]\n")
          .string()));
}

TEST(CompareSweep, JobsAreScenarioMajorWithTheirOwnFoldersAndArguments) {
  const fs::path d = tmpDir("expand");
  const CompareConfig c = loadCompareConfig(writeText(d / "c.yaml", kConfig).string());
  const std::vector<Job> jobs = expand(c, /*timing=*/false);
  ASSERT_EQ(jobs.size(), 2u * 3u + 2u * 4u);
  EXPECT_EQ(jobs[0].dir, "runs/nominal/IBVS/seed-1");
  EXPECT_EQ(jobs[3].dir, "runs/nominal/TC-MPC+KF/seed-1");
  EXPECT_EQ(jobs[6].dir, "runs/envelope/IBVS/start-1");
  std::set<std::string> dirs;
  for (const Job& j : jobs) dirs.insert(j.dir);
  EXPECT_EQ(dirs.size(), jobs.size());
  const auto has = [](const Job& j, const std::string& a) {
    return std::find(j.args.begin(), j.args.end(), a) != j.args.end();
  };
  EXPECT_TRUE(has(jobs[3], "control.mpc.horizon=12"));
  EXPECT_TRUE(has(jobs[3], "--kf"));
  EXPECT_TRUE(has(jobs[0], "--no-kf"));
  EXPECT_TRUE(has(jobs[0], "--no-timing"));
  EXPECT_TRUE(has(jobs[0], "mission.enabled=false"));
  EXPECT_FALSE(has(expand(c, true)[0], "--no-timing"));
  // Envelope starts: inside their ranges, the same for every variant, and repeatable.
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(jobs[6 + k].start && jobs[10 + k].start);
    const EnvelopeStart& a = *jobs[6 + k].start;
    const EnvelopeStart& b = *jobs[10 + k].start;
    EXPECT_GE(a.lateral, -0.5);
    EXPECT_LE(a.lateral, 0.5);
    EXPECT_GE(a.yaw_deg, -10.0);
    EXPECT_LE(a.yaw_deg, 10.0);
    EXPECT_EQ(a.lateral, b.lateral);
    EXPECT_EQ(a.yaw_deg, b.yaw_deg);
  }
  EXPECT_FALSE(jobs[0].start);  // not an envelope
  EXPECT_EQ(expand(c, false)[7].start->lateral, jobs[7].start->lateral);
  EXPECT_NE(jobs[6].start->lateral, jobs[7].start->lateral);
}

TEST(CompareSweep, TheJobListIsRefusedWhenItNamesAFolderOutsideTheRuns) {
  const fs::path d = tmpDir("jobs");
  const std::string head =
      "index,scenario,variant,envelope,seed,dir,distance_m,lateral_m,vertical_m,yaw_deg,"
      "pixel_noise_px,dropout_rate\n";
  const auto refused = [&](const std::string& lines, const std::string& says) {
    try {
      readJobs(writeText(d / "jobs.csv", head + lines).string());
      ADD_FAILURE() << "accepted: " << lines;
    } catch (const CompareConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  refused("0,s,v,0,1,runs/s/../../../x/seed-1,,,,,,\n", "not a run folder: runs/s/../../../x");
  refused("0,s,v,0,1,/tmp/x,,,,,,\n", "not a run folder: /tmp/x");
  refused("0,s,v,0,1,runs/s/v/seed-1,,,,,,\n1,s,v,0,1,runs/s/v/seed-1,,,,,,\n",
          "run folder named twice: runs/s/v/seed-1");
  EXPECT_EQ(readJobs(writeText(d / "jobs.csv", head + "0,s,v,0,1,runs/s/v/seed-1,,,,,,\n")
                         .string())
                .size(),
            1u);
  EXPECT_TRUE(isRunDir("runs/nominal/TC-MPC+KF/start-12"));
  EXPECT_FALSE(isRunDir("runs/nominal/../seed-1"));
  EXPECT_FALSE(isRunDir("runs/nominal/IBVS/seed-"));
}

TEST(CompareRecord, TheConfigHashIsRepeatableAndChangesWithTheConfigAndTiming) {
  const fs::path d = tmpDir("hash");
  const CompareConfig c = loadCompareConfig(writeText(d / "c.yaml", kConfig).string());
  const std::string h = configHash(c, expand(c, false), false);
  EXPECT_EQ(h.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(h.size(), 8u + 16u);
  EXPECT_EQ(h, configHash(loadCompareConfig((d / "c.yaml").string()), expand(c, false), false));
  EXPECT_NE(h, configHash(c, expand(c, true), true));
  CompareConfig other = c;
  other.text += "# another file\n";
  EXPECT_NE(h, configHash(other, expand(other, false), false));
  const std::vector<Job> all = expand(c, false);
  EXPECT_NE(h, configHash(c, shard(all, 1, 2), false));  // another job list
}

TEST(CompareRecord, ClearingRemovesOnlyTheMarkedRunFoldersOfThePreviousSweep) {
  const fs::path out = tmpDir("clear");
  const auto run_dir = [&](const std::string& dir, bool marked) {
    writeText(out / dir / "summary.json", "{}");
    if (marked) writeText(out / dir / kRunMarker, "compare\n");
  };
  run_dir("runs/s/v/seed-1", true);
  run_dir("runs/s/v/seed-2", true);
  run_dir("runs/s/w/seed-1", true);
  run_dir("runs/s/v/seed-3", false);  // listed, but not marked: left
  run_dir("runs/s/x/seed-1", true);   // marked, but neither listed nor needed: left
  writeText(out / "plots/bars_s.png", "png");
  writeText(out / "notes.txt", "mine");
  writeSweepRecord(out.string(), SweepRecord{"fnv1a64:0", 1, 1,
                                             {"runs/s/v/seed-1", "runs/s/v/seed-2",
                                              "runs/s/w/seed-1", "runs/s/v/seed-3"}});
  const auto left = clearPreviousSweep(out.string(), {"runs/s/v/seed-1"});
  EXPECT_EQ(left, std::vector<std::string>{"runs/s/v/seed-3"});
  EXPECT_FALSE(fs::exists(out / "runs/s/v/seed-1"));
  EXPECT_FALSE(fs::exists(out / "runs/s/v/seed-2"));
  EXPECT_FALSE(fs::exists(out / "runs/s/w"));  // its last run gone, the variant folder too
  EXPECT_TRUE(fs::exists(out / "runs/s/v/seed-3/summary.json"));
  EXPECT_TRUE(fs::exists(out / "runs/s/x/seed-1/summary.json"));
  EXPECT_FALSE(fs::exists(out / "plots"));
  EXPECT_TRUE(fs::exists(out / "notes.txt"));
  // A folder the sweep needs that compare did not write stops it, and nothing goes.
  run_dir("runs/s/v/seed-1", true);
  EXPECT_THROW(clearPreviousSweep(out.string(), {"runs/s/v/seed-1", "runs/s/v/seed-3"}),
               CompareConfigError);
  EXPECT_TRUE(fs::exists(out / "runs/s/v/seed-1/summary.json"));
}

TEST(CompareSweep, ShardsPartitionTheSweep) {
  const fs::path d = tmpDir("shard");
  const std::vector<Job> jobs =
      expand(loadCompareConfig(writeText(d / "c.yaml", kConfig).string()), false);
  std::multiset<int> seen;
  for (int i = 1; i <= 3; ++i)
    for (const Job& j : shard(jobs, i, 3)) seen.insert(j.index);
  EXPECT_EQ(seen.size(), jobs.size());
  for (const Job& j : jobs) EXPECT_EQ(seen.count(j.index), 1u);
  EXPECT_EQ(parseShard("2/4"), (std::pair<int, int>{2, 4}));
  EXPECT_THROW(parseShard("0/4"), CompareConfigError);
  EXPECT_THROW(parseShard("5/4"), CompareConfigError);
  EXPECT_THROW(parseShard("2-4"), CompareConfigError);
}

/// A summary.json object as the runner writes it, every key present.
nlohmann::json blankSummary() { return runner::RunSummary{}.toJson(); }

/// A run folder with a summary.json as `simulate` writes it (the keys the table reads).
void fakeRun(const fs::path& out, const Job& j, double conv, double rmse, bool settled,
             double osc = 0.5) {
  nlohmann::json s = blankSummary();
  s["convergence_time_s"] = conv;
  s["settling_time_s"] = settled ? nlohmann::json(conv + 1.0) : nlohmann::json(nullptr);
  s["rmse_error"] = rmse;
  s["rmse_joint"] = rmse + 0.1;
  s["oscillation_hz"] = {osc, osc, osc, osc};
  s["input_violations"] = 1;
  s["state_violations"] = 2;
  s["tag_out_of_view_frames"] = 3;
  s["softened_steps"] = 4;
  s["frames_coasted"] = 5;
  s["qp_solve_us_median"] = 0.0;
  s["qp_solve_us_p99"] = 0.0;
  s["phase_times"]["traverse"] = nullptr;
  s["gate_crossed"] = false;
  writeText(out / j.dir / "summary.json", s.dump());
}

TEST(CompareTable, RowsAreMeanAndSampleStdOverTheRunsWithFailuresCounted) {
  const fs::path d = tmpDir("table");
  const std::vector<Job> jobs =
      expand(loadCompareConfig(writeText(d / "c.yaml", kConfig).string()), false);
  std::map<int, int> codes;
  // nominal/IBVS: three runs, conv 2, 3, 4 s; rmse 0.5, 0.6, 0.7; the third never settles.
  fakeRun(d, jobs[0], 2.0, 0.5, true);
  fakeRun(d, jobs[1], 3.0, 0.6, true);
  fakeRun(d, jobs[2], 4.0, 0.7, false);
  codes[0] = codes[1] = codes[2] = 0;
  // nominal/TC-MPC+KF: one ok, one failed (exit 2: it wrote a summary, e.g. a diverged
  // simulation's abort_reason, but a failed run is a failure), one killed.
  fakeRun(d, jobs[3], 1.5, 0.4, true);
  fakeRun(d, jobs[4], 1.0, 0.1, true);
  codes[3] = 0;
  codes[4] = 2;
  codes[5] = 137;
  codes[6] = -1;  // envelope/IBVS start 1: never started (interrupted): not in the table
  const std::vector<Row> rows = writeResults(d.string(), jobs, codes);
  ASSERT_EQ(rows.size(), 2u);  // no envelope row: its one job never ran
  const Row& a = rows[0];
  EXPECT_EQ(a.variant, "IBVS");
  EXPECT_EQ(a.runs, 3);
  EXPECT_EQ(a.success, 2);
  EXPECT_NEAR(*a.values.at("convergence_time_s_mean"), 3.0, 1e-12);
  EXPECT_NEAR(*a.values.at("convergence_time_s_std"), 1.0, 1e-12);  // sample std of 2, 3, 4
  EXPECT_NEAR(*a.values.at("rmse_error_mean"), 0.6, 1e-12);
  EXPECT_NEAR(*a.values.at("success_rate"), 2.0 / 3.0, 1e-12);
  EXPECT_EQ(a.representative_seed, 2);                    // the median rmse
  EXPECT_FALSE(a.values.at("gate_crossed").has_value());  // no traverse: no gate to judge
  const Row& b = rows[1];
  EXPECT_EQ(b.runs, 3);
  EXPECT_EQ(b.failed, 2);
  EXPECT_EQ(b.success, 1);
  EXPECT_FALSE(b.values.at("rmse_error_std").has_value());  // one value: no std
  const std::string csv = testing::slurp(d / "table.csv");
  EXPECT_NE(csv.find("nominal,IBVS,3,0,2,0.667,3.000,1.000,3,0.6000,0.1000"), std::string::npos)
      << csv;
  const std::string runs = testing::slurp(d / "runs.csv");
  EXPECT_NE(runs.find("runs/nominal/TC-MPC+KF/seed-2,failed,2,0"), std::string::npos) << runs;
  const std::string md = testing::slurp(d / "table.md");
  EXPECT_NE(md.find("| IBVS | 2/3 | 3.000 ± 1.000 | 0.6000 ± 0.1000 |"), std::string::npos) << md;
  EXPECT_NE(md.find("1/3 (2 failed)"), std::string::npos) << md;
}

TEST(CompareTable, TheRepresentativeSeedOfAnEvenCountIsTheLowerMiddleRun) {
  const fs::path d = tmpDir("median");
  const std::vector<Job> jobs = expand(
      loadCompareConfig(writeText(d / "c.yaml",
                                  "seeds: [1, 2, 3, 4]\nvariants: [{name: A, controller: ibvs}]\n"
                                  "scenarios: [{name: s}]\n")
                            .string()),
      false);
  ASSERT_EQ(jobs.size(), 4u);
  // rmse by seed 1..4: 0.4, 0.1, 0.3, 0.2; sorted: seed 2, 4, 3, 1. The middle two are
  // seeds 4 and 3; the representative is the lower one, seed 4 (not the upper, seed 3).
  const double rmse[] = {0.4, 0.1, 0.3, 0.2};
  std::map<int, int> codes;
  for (int i = 0; i < 4; ++i) {
    fakeRun(d, jobs[static_cast<size_t>(i)], 2.0, rmse[i], true);
    codes[i] = 0;
  }
  const std::vector<Row> rows = writeResults(d.string(), jobs, codes);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].representative_seed, 4);
  // Two runs (the smallest even count): the better of the two.
  codes[2] = codes[3] = -1;
  EXPECT_EQ(writeResults(d.string(), jobs, codes)[0].representative_seed, 2);
  const auto csv = testing::lines(testing::slurp(d / "table.csv"));
  ASSERT_EQ(csv.size(), 2u);
  EXPECT_EQ(csv[1].substr(csv[1].rfind(',') + 1), "2") << csv[1];
}

/// A run whose mission flew the traverse and crossed (or missed) the gate.
void gateRun(const fs::path& out, const Job& j, bool crossed) {
  nlohmann::json s = blankSummary();
  s["settling_time_s"] = 3.0;
  s["rmse_error"] = 0.5;
  s["phase_times"]["traverse"] = 4.0;
  s["gate_crossed"] = crossed;
  writeText(out / j.dir / "summary.json", s.dump());
}

TEST(CompareGate, FewerGateCrossingsAreARegressionAndMoreAreNot) {
  const fs::path d = tmpDir("gate_dir");
  const std::vector<Job> jobs =
      expand(loadCompareConfig(writeText(d / "c.yaml", kConfig).string()), false);
  std::map<int, int> codes = {{0, 0}, {1, 0}, {2, 0}};
  const auto table = [&](const std::string& name, int crossed) {
    for (int i = 0; i < 3; ++i) gateRun(d / name, jobs[static_cast<size_t>(i)], i < crossed);
    return writeResults((d / name).string(), jobs, codes);
  };
  const auto two = table("two", 2);
  ASSERT_EQ(two[0].values.at("gate_crossed"), 2.0);
  EXPECT_EQ(two[0].values.at("gate_runs"), 3.0);
  const Baseline base = loadBaseline((d / "two" / "table.csv").string());
  const auto tol = loadTolerances(writeText(d / "tol.yaml", "gate_crossed: {abs: 0}\n").string());
  const auto fewer = regressions(table("one", 1), base, tol);
  ASSERT_EQ(fewer.size(), 1u);
  EXPECT_NE(fewer[0].find("IBVS on nominal: gate_crossed 1 is worse than the baseline 2"),
            std::string::npos)
      << fewer[0];
  EXPECT_TRUE(regressions(table("three", 3), base, tol).empty());
}

TEST(CompareGate, AColumnWithoutABetterDirectionCannotBeGated) {
  const fs::path d = tmpDir("gate_none");
  for (const char* c : {"runs", "gate_runs", "representative_seed", "scenario"}) {
    try {
      loadTolerances(writeText(d / "t.yaml", std::string(c) + ": {abs: 0}\n").string());
      ADD_FAILURE() << c << " accepted";
    } catch (const CompareConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(std::string(": ") + c + ": "), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(loadTolerances(writeText(d / "t.yaml", "failed: {abs: nope}\n").string()),
               CompareConfigError);
}

TEST(CompareGate, AMetricWorseThanItsToleranceIsARegressionNamingVariantAndMetric) {
  const fs::path d = tmpDir("gate");
  const std::vector<Job> jobs =
      expand(loadCompareConfig(writeText(d / "c.yaml", kConfig).string()), false);
  std::map<int, int> codes;
  for (int i = 0; i < 3; ++i) {
    fakeRun(d / "base", jobs[i], 2.0, 0.5, true);
    codes[i] = 0;
  }
  writeResults((d / "base").string(), jobs, codes);
  const fs::path tol =
      writeText(d / "tol.yaml", "rmse_error_mean: {rel: 0.1}\nsuccess_rate: {abs: 0.0}\n");
  // Within tolerance: +5 %.
  for (int i = 0; i < 3; ++i) fakeRun(d / "ok", jobs[i], 2.0, 0.525, true);
  const auto ok = writeResults((d / "ok").string(), jobs, codes);
  EXPECT_TRUE(regressions(ok, loadBaseline((d / "base" / "table.csv").string()),
                          loadTolerances(tol.string()))
                  .empty());
  // Worse: +20 % and one run not settling.
  fakeRun(d / "bad", jobs[0], 2.0, 0.6, true);
  fakeRun(d / "bad", jobs[1], 2.0, 0.6, true);
  fakeRun(d / "bad", jobs[2], 2.0, 0.6, false);
  const auto bad = writeResults((d / "bad").string(), jobs, codes);
  const auto r = regressions(bad, loadBaseline((d / "base" / "table.csv").string()),
                             loadTolerances(tol.string()));
  ASSERT_EQ(r.size(), 2u);
  EXPECT_NE(r[0].find("IBVS on nominal: rmse_error_mean 0.6"), std::string::npos) << r[0];
  EXPECT_NE(r[1].find("IBVS on nominal: success_rate"), std::string::npos) << r[1];
  EXPECT_THROW(loadBaseline(writeText(d / "junk.csv", "a,b\n1,2\n").string()), CompareConfigError);
  EXPECT_THROW(loadBaseline((d / "missing.csv").string()), CompareConfigError);
  EXPECT_THROW(loadTolerances(writeText(d / "t2.yaml", "rmse: {rel: 1}\n").string()),
               CompareConfigError);
}

}  // namespace
}  // namespace tcmpc::compare
