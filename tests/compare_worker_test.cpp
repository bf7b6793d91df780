// End-to-end: compare's worker processes (compare/worker.h). A worker runs many runs in one
// process, keeping the detector and the renderer's context; each run folder must be the
// same bytes as the run made by its own process, a worker killed mid-run loses that run
// only, and a stop signal sent to compare ends the runs in progress.
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

fs::path outDir(const std::string& name) { return tcmpc::testing::freshDir("tcmpc_wrk", name); }

/// A compare config written next to `dir` (dir.yaml).
fs::path writeConfig(const fs::path& dir, const std::string& text) {
  const fs::path cfg = dir.string() + ".yaml";
  std::ofstream(cfg) << text;
  return cfg;
}

/// The command line compare ran for a run folder (its marker: "...: PROG ARGS... --out DIR"),
/// after the program, with --out replaced by `out`.
std::vector<std::string> markerArgs(const fs::path& run_dir, const fs::path& out) {
  const std::string line = slurp(run_dir / "compare_job.txt");
  std::istringstream in(line.substr(line.find(": ") + 2));
  std::vector<std::string> args;
  for (std::string a; in >> a;) args.push_back(a);
  args.erase(args.begin());  // the program
  EXPECT_GE(args.size(), 2u);
  EXPECT_EQ(args[args.size() - 2], "--out");
  args.back() = out.string();
  return args;
}

std::string joined(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += " " + a;
  return s;
}

nlohmann::json summaryOf(const fs::path& run_dir) {
  return nlohmann::json::parse(slurp(run_dir / "summary.json"));
}

TEST(CompareWorkers, EveryRenderedRunFolderIsTheBytesOfTheRunAsItsOwnProcess) {
  // One worker (--jobs 1) runs all four runs: the second to fourth reuse the detector and
  // the offscreen context of the first, with other controllers, seeds and the filter.
  const fs::path d = outDir("same");
  const fs::path cfg = writeConfig(
      d, "seeds: [1, 2]\ncamera_mode: render\nvariants:\n"
         "  - {name: IBVS, controller: ibvs, kf: false}\n"
         "  - {name: TC-MPC+KF, controller: tcmpc, kf: true}\n"
         "scenarios:\n  - {name: nominal, set: [mission.enabled=false, sim.duration=1.5]}\n");
  const auto r = tcmpc::testing::runCli(
      TCMPC_CLI, "compare --config " + cfg.string() + " --jobs 1 --no-plots -q --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  int runs = 0;
  for (const char* v : {"IBVS", "TC-MPC+KF"})
    for (const char* s : {"seed-1", "seed-2"}) {
      const fs::path run = d / "runs/nominal" / v / s;
      ASSERT_TRUE(fs::exists(run / "steps.csv")) << run;
      const fs::path alone = outDir(std::string(v) + "_" + s);
      const auto a = tcmpc::testing::runCli(TCMPC_CLI, joined(markerArgs(run, alone)));
      ASSERT_EQ(a.exit_code, 0) << a.output;
      for (const char* f : {"steps.csv", "summary.json", "config.yaml"})
        EXPECT_EQ(slurp(run / f), slurp(alone / f)) << run / f << " differs from its own process";
      EXPECT_GT(summaryOf(run)["detected_frames"].get<int>(), 0) << run;  // the detector ran
      ++runs;
    }
  EXPECT_EQ(runs, 4);
}

/// A geometric sweep of one variant (`name`, `controller`, no filter) whose first run
/// (scenario "long") lasts an hour of simulated time and whose two others are short, run
/// into `d` by compare with one worker and `sig` sent, once the long run is under way, to
/// compare (children false) or to its worker (true).
tcmpc::testing::CliResult interruptLongFirstSweep(const fs::path& d, const std::string& name,
                                                  const std::string& controller, int sig,
                                                  bool children) {
  const fs::path cfg = writeConfig(
      d, "seeds: [1]\ncamera_mode: geometric\nvariants:\n  - {name: " + name +
             ", controller: " + controller + ", kf: false}\n"
             "scenarios:\n"
             "  - {name: long, set: [mission.enabled=false, sim.duration=3600]}\n"
             "  - {name: short, set: [mission.enabled=false, sim.duration=2]}\n"
             "  - {name: other, set: [mission.enabled=false, sim.duration=2, sim.seed=5]}\n");
  tcmpc::testing::Interruption how;
  how.wait_for = d / "runs/long" / name / "seed-1/steps.csv";
  how.min_bytes = 20000;  // the long run is under way
  how.sig = sig;
  how.children = children;
  return tcmpc::testing::interruptCli(
      TCMPC_CLI,
      {"compare", "--config", cfg.string(), "--jobs", "1", "--no-plots", "--out", d.string()},
      how);
}

TEST(CompareWorkers, AWorkerKilledMidRunLosesThatRunOnlyAndTheSweepGoesOn) {
  const fs::path d = outDir("kill");
  // To the one worker (--jobs 1), not compare.
  const auto r = interruptLongFirstSweep(d, "IBVS", "ibvs", SIGKILL, true);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("failed: runs/long/IBVS/seed-1 (exit 137"), std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("failed: runs/short"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("failed: runs/other"), std::string::npos) << r.output;
  // A new worker ran the others to the end.
  for (const char* s : {"short", "other"}) {
    const nlohmann::json j = summaryOf(d / "runs" / s / "IBVS/seed-1");
    EXPECT_FALSE(j["interrupted"].get<bool>()) << s;
    EXPECT_EQ(j["frames"].get<int>(), 60) << s;
  }
  const std::string csv = slurp(d / "table.csv");
  EXPECT_NE(csv.find("long,IBVS,1,1,"), std::string::npos) << csv;   // 1 run, 1 failed
  EXPECT_NE(csv.find("short,IBVS,1,0,"), std::string::npos) << csv;  // 1 run, none failed
}

TEST(CompareWorkers, SigintToCompareAloneEndsTheRunInProgressAndExits130) {
  const fs::path d = outDir("stop");
  // To compare's pid only, as `kill -INT` does.
  const auto r = interruptLongFirstSweep(d, "MPC2", "mpc2", SIGINT, false);
  EXPECT_EQ(r.exit_code, 130) << r.output;
  EXPECT_NE(r.output.find("interrupted: wrote the table"), std::string::npos) << r.output;
  const nlohmann::json j = summaryOf(d / "runs/long/MPC2/seed-1");
  EXPECT_TRUE(j["interrupted"].get<bool>());  // ended early, with the hover
  EXPECT_LT(j["frames"].get<int>(), 108000);
  EXPECT_FALSE(fs::exists(d / "runs/short/MPC2/seed-1"));  // never started
}

}  // namespace
