// End-to-end: `tcmpc-ibvs compare` and `compare-merge` as a user runs them: the table
// does not depend on --jobs or on sharding, a failed run is counted and the sweep goes on,
// and the regression gate passes on today's code and fails on a deliberately worse one.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

using Result = tcmpc::testing::CliResult;

Result run(const std::string& args) { return tcmpc::testing::runCli(TCMPC_CLI, args); }

fs::path outDir(const std::string& name) { return tcmpc::testing::freshDir("tcmpc_cmp", name); }

const std::string kData = std::string(TCMPC_SOURCE_DIR) + "/tests/data/";
const std::string kSmall = kData + "compare_small.yaml";

TEST(CompareCli, JobsAndShardsDoNotChangeOneByteOfTheTable) {
  const fs::path one = outDir("j1"), two = outDir("j2"), s1 = outDir("s1"), s2 = outDir("s2"),
                 s3 = outDir("s3"), merged = outDir("merged");
  // Two of its three scenarios (one of them the envelope): enough, and half the time.
  const std::string base =
      "compare --config " + kSmall + " --scenario nominal --scenario envelope --no-plots -q ";
  ASSERT_EQ(run(base + "--jobs 1 --out " + one.string()).exit_code, 0);
  ASSERT_EQ(run(base + "--jobs 2 --out " + two.string()).exit_code, 0);
  ASSERT_EQ(run(base + "--jobs 2 --shard 1/3 --out " + s1.string()).exit_code, 0);
  ASSERT_EQ(run(base + "--jobs 2 --shard 2/3 --out " + s2.string()).exit_code, 0);
  ASSERT_EQ(run(base + "--jobs 2 --shard 3/3 --out " + s3.string()).exit_code, 0);
  const Result m = run("compare-merge " + s3.string() + " " + s1.string() + " " + s2.string() +
                       " --no-plots -q --out " + merged.string());
  ASSERT_EQ(m.exit_code, 0) << m.output;
  for (const char* f : {"table.csv", "table.md", "runs.csv"}) {
    const std::string a = slurp(one / f);
    ASSERT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, slurp(two / f)) << f << ": --jobs 1 and --jobs 2 differ";
    EXPECT_EQ(a, slurp(merged / f)) << f << ": merged shards differ from the whole sweep";
  }
  EXPECT_NE(slurp(s1 / "table.csv"), slurp(one / "table.csv"));  // a shard alone is partial
  // A folder of another sweep is refused.
  const fs::path other = outDir("other");
  ASSERT_EQ(run(base + "--repeats 1 --shard 1/2 --out " + other.string()).exit_code, 0);
  const Result bad = run("compare-merge " + s1.string() + " " + other.string() +
                         " --no-plots -q --out " + outDir("bad").string());
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("not shards of the same sweep"), std::string::npos) << bad.output;
}

TEST(CompareCli, TheRegressionGatePassesTodayAndFailsOnAWorseVariantNamingIt) {
  const std::string gate = " --baseline " + kData + "compare_small_baseline.csv --tolerance " +
                           kData + "compare_tolerance.yaml --no-plots -q --out ";
  const Result ok = run("compare --config " + kSmall + gate + outDir("ok").string());
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  const Result worse =
      run("compare --config " + kData + "compare_small_worse.yaml" + gate + outDir("bad").string());
  EXPECT_EQ(worse.exit_code, 5) << worse.output;
  EXPECT_NE(worse.output.find("regression: TC-MPC+KF on nominal: convergence_time_s_mean"),
            std::string::npos)
      << worse.output;
  EXPECT_EQ(worse.output.find("regression: IBVS"), std::string::npos) << worse.output;
}

TEST(CompareCli, AFailedRunIsReportedAndCountedAndTheSweepGoesOn) {
  const fs::path d = outDir("fail");
  const fs::path cfg = d.string() + ".yaml";
  std::ofstream(cfg) << "seeds: [1, 2]\ncamera_mode: geometric\nvariants:\n"
                        "  - {name: IBVS, controller: ibvs, kf: false}\n"
                        "  - {name: Broken, controller: ibvs, set: [target.tag_id=9999]}\n"
                        "scenarios:\n  - {name: nominal, set: [mission.enabled=false, "
                        "sim.duration=3]}\n";
  const Result r = run("compare --config " + cfg.string() + " --no-plots --out " + d.string());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("failed: runs/nominal/Broken/seed-1 (exit 2"), std::string::npos)
      << r.output;
  const std::string csv = slurp(d / "table.csv");
  EXPECT_NE(csv.find("nominal,IBVS,2,0,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("nominal,Broken,2,2,0,"), std::string::npos) << csv;
  EXPECT_NE(slurp(d / "runs/nominal/Broken/seed-1/log.txt").find("target.tag_id = 9999"),
            std::string::npos);
}

TEST(CompareCli, AReplayedDatasetIsAScenarioWithOneRunPerVariant) {
  const fs::path d = outDir("replay");
  const fs::path cfg = d.string() + ".yaml";
  std::ofstream(cfg) << "variants:\n  - {name: TC-MPC+KF, controller: tcmpc}\n"
                        "  - {name: IBVS, controller: ibvs, kf: false}\n"
                        "scenarios:\n  - {name: recorded, replay: "
                     << TCMPC_SOURCE_DIR << "/datasets/sim_gate_approach/run.rawlog}\n";
  const Result r = run("compare --config " + cfg.string() + " --no-plots -q --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string runs = slurp(d / "runs.csv");
  EXPECT_NE(runs.find("recorded,TC-MPC+KF,0,runs/recorded/TC-MPC+KF/seed-0,ok,0"),
            std::string::npos)
      << runs;
  EXPECT_NE(runs.find("recorded,IBVS,0,runs/recorded/IBVS/seed-0,ok,0"), std::string::npos) << runs;
  // The replay's own summary: 60 frames of the shipped sequence.
  EXPECT_NE(slurp(d / "runs/recorded/IBVS/seed-0/summary.json").find("\"frames_read\": 60"),
            std::string::npos);
}

TEST(CompareCli, AVariantThatMakesNoValidConfigExits2BeforeAnyRun) {
  const fs::path d = outDir("badkey");
  const fs::path cfg = d.string() + ".yaml";
  std::ofstream(cfg) << "variants:\n  - {name: X, controller: ibvs, set: [control.nope=1]}\n"
                        "scenarios:\n  - {name: s}\n";
  const Result r = run("compare --config " + cfg.string() + " --no-plots --out " + d.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("variant X on s"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("control.nope"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "runs"));
  const Result missing = run("compare --config /nonexistent.yaml --out " + d.string());
  EXPECT_EQ(missing.exit_code, 2) << missing.output;
  const Result half = run("compare --config " + kSmall + " --baseline x.csv --out " + d.string());
  EXPECT_EQ(half.exit_code, 2) << half.output;
  EXPECT_NE(half.output.find("--baseline requires --tolerance"), std::string::npos) << half.output;
  EXPECT_FALSE(fs::exists(d / "runs"));
}

TEST(CompareCli, CheckValidatesTheConfigAndRunsAndWritesNothing) {
  const fs::path d = outDir("check");
  const Result ok = run("compare --config " + kSmall + " --check --out " + d.string());
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_NE(ok.output.find("runs, every configuration valid (nothing run)"), std::string::npos)
      << ok.output;
  EXPECT_FALSE(fs::exists(d)) << "--check wrote into --out";
  const fs::path cfg = d.string() + ".yaml";
  std::ofstream(cfg) << "variants:\n  - {name: X, controller: mpc, set: [\"control.mpc.q=[1,1]\"]}\n"
                        "scenarios:\n  - {name: s}\n";
  const Result bad = run("compare --config " + cfg.string() + " --check --out " + d.string());
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.output.find("variant X on s: control.mpc.q"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(d));
}

/// The `name:` of every variant line of a compare config, in order.
std::vector<std::string> variantNames(const std::string& text) {
  std::vector<std::string> names;
  const std::string key = "  - {name: ";
  for (size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + 1))
    names.push_back(text.substr(at + key.size(), text.find(',', at) - at - key.size()));
  return names;
}

// scripts/tune.py writes config/compare_tuned.yaml; the lead's and the user's compare would
// refuse a set entry that makes no valid configuration only when the sweep starts.
TEST(CompareCli, TheShippedCompareConfigsPassTheUpFrontCheck) {
  for (const char* name : {"compare_paper.yaml", "compare_envelope.yaml", "compare_tuned.yaml"}) {
    const std::string cfg = std::string(TCMPC_SOURCE_DIR) + "/config/" + name;
    const Result r = run("compare --config " + cfg + " --check -q --out " +
                         outDir(std::string("shipped_") + name).string());
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.output;
  }
}

TEST(CompareCli, TheTunedConfigFliesThePapersVariantsOnThePapersScenarios) {
  const std::string dir = std::string(TCMPC_SOURCE_DIR) + "/config/";
  const std::string paper = slurp(dir + "compare_paper.yaml");
  const std::string tuned = slurp(dir + "compare_tuned.yaml");
  EXPECT_EQ(variantNames(tuned), variantNames(paper));
  ASSERT_NE(paper.find("\nscenarios:\n"), std::string::npos);
  ASSERT_NE(tuned.find("\nscenarios:\n"), std::string::npos);
  EXPECT_EQ(tuned.substr(tuned.find("\nscenarios:\n")), paper.substr(paper.find("\nscenarios:\n")))
      << "config/compare_tuned.yaml's scenarios are not config/compare_paper.yaml's: run "
         "scripts/tune.py again";
}

}  // namespace
