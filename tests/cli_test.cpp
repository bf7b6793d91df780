// End-to-end: run build/bin/tcmpc-ibvs as a user would.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code{-1};
  std::string output;  // stdout and stderr
};

// Unique per test: ctest runs the tests of this file in parallel processes.
std::string testName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return std::string(info->test_suite_name()) + "_" + info->name();
}

Result run(const std::string& args) {
  const fs::path log = fs::path(::testing::TempDir()) / ("cli_output_" + testName() + ".txt");
  const std::string cmd = std::string(TCMPC_CLI) + " " + args + " >" + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  return r;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

fs::path outDir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("tcmpc_cli_" + testName() + "_" + name);
  fs::remove_all(d);
  return d;
}

nlohmann::json summaryOf(const fs::path& dir) {
  return nlohmann::json::parse(slurp(dir / "summary.json"));
}

TEST(Cli, IbvsGeometricConvergesWithin10sKeepsSpeedAndWritesTheThreeFiles) {
  const fs::path d = outDir("ibvs");
  const Result r = run(
      "simulate --controller ibvs --no-kf --camera-mode geometric --seed 1 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(d / "config.yaml"));
  EXPECT_TRUE(fs::exists(d / "steps.csv"));
  const nlohmann::json s = summaryOf(d);
  ASSERT_FALSE(s["convergence_time_s"].is_null()) << s.dump(2);
  EXPECT_LE(s["convergence_time_s"].get<double>(), 10.0);
  EXPECT_LE(s["max_speed"].get<double>(), 1.0 + 1e-9);
  EXPECT_EQ(s["controller"], "ibvs");
}

TEST(Cli, SameSeedGivesByteIdenticalSteps) {
  const fs::path a = outDir("det_a"), b = outDir("det_b");
  ASSERT_EQ(run("simulate --controller ibvs --no-kf --seed 7 --duration 5 -q --out " + a.string())
                .exit_code,
            0);
  ASSERT_EQ(run("simulate --controller ibvs --no-kf --seed 7 --duration 5 -q --out " + b.string())
                .exit_code,
            0);
  const std::string sa = slurp(a / "steps.csv");
  EXPECT_GT(sa.size(), 1000u);
  EXPECT_EQ(sa, slurp(b / "steps.csv"));
  EXPECT_EQ(slurp(a / "config.yaml"), slurp(b / "config.yaml"));
}

TEST(Cli, EffectiveConfigReproducesTheRun) {
  const fs::path a = outDir("rerun_a"), b = outDir("rerun_b");
  ASSERT_EQ(run("simulate --controller ibvs --no-kf --seed 3 --duration 4 -q --set "
                "control.ibvs.lambda=0.9 --out " +
                a.string())
                .exit_code,
            0);
  ASSERT_EQ(
      run("simulate --no-kf -q --config " + (a / "config.yaml").string() + " --out " + b.string())
          .exit_code,
      0);
  EXPECT_EQ(slurp(a / "steps.csv"), slurp(b / "steps.csv"));
}

TEST(Cli, DefaultRunIsTcMpcWithKalmanFilterAndPrintsMetrics) {
  const fs::path d = outDir("default");
  const Result r = run("simulate --seed 1 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["controller"], "tcmpc");
  EXPECT_TRUE(s["kf"].get<bool>());
  EXPECT_EQ(s["input_violations"].get<int>(), 0);
  EXPECT_FALSE(s["convergence_time_s"].is_null());
  for (const char* k : {"convergence time", "rmse_error", "rmse_joint", "QP solve"})
    EXPECT_NE(r.output.find(k), std::string::npos) << k;
}

TEST(Cli, NoTimingMakesMpcRunsByteIdenticalIncludingSummary) {
  const fs::path a = outDir("tc_a"), b = outDir("tc_b");
  for (const fs::path& d : {a, b})
    ASSERT_EQ(run("simulate --controller tcmpc --kf --no-timing --seed 4 --duration 6 -q --out " +
                  d.string())
                  .exit_code,
              0);
  EXPECT_EQ(slurp(a / "steps.csv"), slurp(b / "steps.csv"));
  EXPECT_EQ(slurp(a / "summary.json"), slurp(b / "summary.json"));
}

// Frame numbers of the steps.csv rows whose `servoing` column is 1.
std::vector<int> servoingFrames(const fs::path& steps_csv) {
  std::ifstream in(steps_csv);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) header.push_back(c);
  const auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    EXPECT_NE(it, header.end()) << name;
    return static_cast<size_t>(it - header.begin());
  };
  const size_t frame = col("frame"), servoing = col("servoing");
  std::vector<int> frames;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
    if (cells.size() > std::max(frame, servoing) && cells[servoing] == "1")
      frames.push_back(std::stoi(cells[frame]));
  }
  return frames;
}

// GIVEN tcmpc, which solves one QP on every frame it servoes, WHEN dumping QPs, THEN
// there is one record per servoing frame of steps.csv (same frame numbers, in order),
// each a well-formed problem of the controller's size (4N variables, + 8 slacks when
// softened) whose x satisfies its own constraints.
TEST(Cli, DumpQpWritesOneFeasibleProblemPerServoingFrame) {
  const fs::path d = outDir("dump");
  const fs::path dump = d.string() + "_qp.jsonl";
  ASSERT_EQ(run("simulate --controller tcmpc --duration 1 -q --out " + d.string() + " --dump-qp " +
                dump.string())
                .exit_code,
            0);
  const int n = 4 * 10;  // default control.mpc.horizon = 10
  std::ifstream in(dump);
  std::vector<int> dumped;
  int softened = 0;
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    for (const char* k : {"step", "H", "f", "G", "w", "x", "status", "objective"})
      ASSERT_TRUE(j.contains(k)) << k;
    dumped.push_back(j["step"].get<int>());
    const size_t vars = j["x"].size();
    ASSERT_TRUE(vars == static_cast<size_t>(n) || vars == static_cast<size_t>(n + 8)) << vars;
    softened += vars == static_cast<size_t>(n + 8);
    ASSERT_EQ(j["H"].size(), vars);
    ASSERT_EQ(j["f"].size(), vars);
    ASSERT_EQ(j["G"].size(), j["w"].size());
    ASSERT_GE(j["G"].size(), static_cast<size_t>(16 * 10 + 8));
    for (size_t r = 0; r < j["G"].size(); ++r) {
      ASSERT_EQ(j["G"][r].size(), vars);
      double gx = 0.0;
      for (size_t c = 0; c < vars; ++c) gx += j["G"][r][c].get<double>() * j["x"][c].get<double>();
      ASSERT_LE(gx, j["w"][r].get<double>() + 1e-6) << "step " << dumped.back() << " row " << r;
    }
  }
  EXPECT_GT(dumped.size(), 20u);
  EXPECT_GT(softened, 0);  // the default start is out of the terminal set's reach at first
  EXPECT_EQ(dumped, servoingFrames(d / "steps.csv"));
  EXPECT_EQ(static_cast<int>(dumped.size()), summaryOf(d)["servoing_frames"].get<int>());
}

TEST(Cli, KfAndNoKfExcludeEachOther) {
  EXPECT_EQ(run("simulate --kf --no-kf --out " + outDir("x").string()).exit_code, 2);
}

TEST(Cli, MissingConfigFileExits2NamingIt) {
  const Result r = run("simulate --config no-such.yaml --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("no-such.yaml"), std::string::npos) << r.output;
}

TEST(Cli, UnknownKeyExits2NamingIt) {
  const Result r = run("simulate --set no.such.key=1 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  // The full dotted key, quoted: "no" alone would also match "unknown".
  EXPECT_NE(r.output.find("unknown key 'no.such.key'"), std::string::npos) << r.output;
}

TEST(Cli, BadValueExits2NamingKeyValueAndRule) {
  const Result r = run("simulate --set sim.dt=-1 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("sim.dt = -1: must be in [1e-05, 0.05]"), std::string::npos) << r.output;
}

TEST(Cli, UnwritableOutputExits3NamingThePath) {
  const fs::path file = fs::path(::testing::TempDir()) / ("tcmpc_not_a_dir_" + testName());
  std::ofstream(file) << "x";
  const Result r = run("simulate --duration 1 --out " + (file / "sub").string());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.output.find(file.string()), std::string::npos) << r.output;
}

TEST(Cli, DurationShorterThanOneFrameExits2) {
  const Result r = run("simulate --duration 0.01 --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("sim.duration"), std::string::npos) << r.output;
}

TEST(Cli, TagNeverInViewIsReportedAndTheVehicleHovers) {
  const fs::path d = outDir("blind");
  const Result r = run("simulate --duration 2 --set sim.start_yaw_deg=180 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("never detected"), std::string::npos) << r.output;
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["detected_frames"].get<int>(), 0);
  EXPECT_EQ(s["max_speed"].is_null() ? 0.0 : s["max_speed"].get<double>(), 0.0);
}

TEST(Cli, UnknownControllerNameExits2) {
  const Result r = run("simulate --controller pid --out " + outDir("x").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("controller"), std::string::npos) << r.output;
}

TEST(Cli, HelpExplainsFlagsWithUnits) {
  const Result r = run("simulate --help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* s : {"--controller", "--seed", "--duration", "--set", "--out", "--kf"})
    EXPECT_NE(r.output.find(s), std::string::npos) << s;
  EXPECT_NE(r.output.find(", s"), std::string::npos);  // durations carry their unit
}

}  // namespace
