// End-to-end: a run folder shows one run, and a run never destroys what it reads
// (docs/outputs.md, "The run folder"). Each case is reproduced through the CLI as a user
// would meet it; every input is checksummed before and after.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::CliResult;
using tcmpc::testing::slurp;
using tcmpc::testing::snapshot;

CliResult run(const std::string& args) { return tcmpc::testing::runCli(TCMPC_CLI, args); }

fs::path outDir(const std::string& name) {
  return tcmpc::testing::freshDir("tcmpc_folder", name);
}

int freePort() { return tcmpc::testing::freeUdpPort(); }

const std::string kDataset = std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach";

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

nlohmann::json summaryOf(const fs::path& dir) {
  return nlohmann::json::parse(slurp(dir / "summary.json"));
}

/// A folder as an earlier run of another front end left it: a complete summary, an
/// autopilot log (live sim://), stored images (--save-images) and a temporary file.
void leaveAnEarlierRun(const fs::path& d) {
  write(d / "summary.json", "{\"frames\": 999, \"interrupted\": false}\n");
  write(d / "steps.csv", "old\n");
  write(d / "autopilot.csv", "t,vx\n0,1\n");
  write(d / "run_Images" / "img_000000.png", "old image");
  write(d / "summary.json.tmp", "");
  write(d / "notes.txt", "the user's own file\n");
}

TEST(RunFolderCli, AReplayIntoTheFolderOfItsOwnInputExits2NamingBothAndChangesNothing) {
  const fs::path d = outDir("own_input");
  fs::copy(kDataset, d, fs::copy_options::recursive);
  const auto before = snapshot(d);
  const CliResult r = run("replay --input " + (d / "run.rawlog").string() + " --out " + d.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--out " + d.string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find((d / "run.rawlog").string()), std::string::npos) << r.output;
  EXPECT_EQ(snapshot(d), before);
}

TEST(RunFolderCli, AQpDumpOntoTheConfigExits2NamingItAndTheConfigIsKept) {
  const fs::path d = outDir("dump_config");
  const fs::path cfg = d / "mine.yaml";
  write(cfg, "sim: {duration: 1, camera_mode: geometric}\n");
  const auto before = snapshot(cfg);
  const CliResult r = run("simulate --config " + cfg.string() + " --dump-qp " + cfg.string() +
                          " --out " + (d / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--dump-qp " + cfg.string()), std::string::npos) << r.output;
  EXPECT_EQ(snapshot(cfg), before);
}

TEST(RunFolderCli, AnOutFolderInsideTheReplayedDatasetExits2) {
  const fs::path d = outDir("inside_input");
  fs::copy(kDataset, d, fs::copy_options::recursive);
  const auto before = snapshot(d);
  const CliResult r = run("replay --input " + (d / "run_Images").string() + " --camera " +
                          (d / "config.yaml").string() + " --out " +
                          (d / "run_Images" / "out").string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("lies inside the input"), std::string::npos) << r.output;
  EXPECT_EQ(snapshot(d), before);
}

// Two writers, one folder: the second is refused naming the first's pid, and the folder
// then shows the first run alone (its config, its rows, its summary).
TEST(RunFolderCli, ASecondRunIntoABusyFolderExits3NamingTheHolder) {
  const fs::path d = outDir("busy");
  const std::string out = d.string();
  const pid_t first = fork();
  if (first == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    if (null < 0 || dup2(null, STDOUT_FILENO) < 0 || dup2(null, STDERR_FILENO) < 0) _exit(127);
    // Rendered (a few ms a frame): an hour of it outlasts the test.
    execl(TCMPC_CLI, TCMPC_CLI, "simulate", "--duration", "3600", "--no-timing", "--seed", "11",
          "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_GT(first, 0);
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  for (;;) {
    std::error_code ec;
    const auto size = fs::file_size(d / "steps.csv", ec);
    if ((!ec && size > 5000) || std::chrono::steady_clock::now() > give_up) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const CliResult second =
      run("simulate --duration 1 --camera-mode geometric --seed 22 --out " + out);
  kill(first, SIGINT);
  int status = 0;
  waitpid(first, &status, 0);
  EXPECT_EQ(second.exit_code, 3) << second.output;
  EXPECT_NE(second.output.find("another run is writing into this folder (pid " +
                               std::to_string(first) + ")"),
            std::string::npos)
      << second.output;
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["seed"].get<int>(), 11);
  EXPECT_TRUE(s["interrupted"].get<bool>());
  EXPECT_NE(slurp(d / "config.yaml").find("seed: 11"), std::string::npos);
  const auto rows = tcmpc::testing::lines(slurp(d / "steps.csv"));
  EXPECT_EQ(s["frames"].get<size_t>() + 1, rows.size());
}

TEST(RunFolderCli, ASimulationIntoAFormerLiveFolderLeavesOnlyItsOwnFiles) {
  const fs::path d = outDir("former_live");
  leaveAnEarlierRun(d);
  const CliResult r = run("simulate --duration 1 --camera-mode geometric -q --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(d / "autopilot.csv"));
  EXPECT_FALSE(fs::exists(d / "run_Images"));
  EXPECT_FALSE(fs::exists(d / "summary.json.tmp"));
  EXPECT_EQ(summaryOf(d)["frames"].get<int>(), 30);
  EXPECT_EQ(slurp(d / "notes.txt"), "the user's own file\n");  // not a run file: kept
}

// A run that fails before its first frame leaves a summary.json that says so, never the
// previous run's complete one.
TEST(RunFolderCli, AReplayOfBadInputExits3AndItsSummarySaysWhy) {
  const fs::path d = outDir("bad_input");
  leaveAnEarlierRun(d / "out");
  write(d / "broken.rawlog", "not a rawlog at all");
  const auto before = snapshot(d / "broken.rawlog");
  const CliResult r = run("replay --input " + (d / "broken.rawlog").string() + " --out " +
                          (d / "out").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find((d / "broken.rawlog").string()), std::string::npos) << r.output;
  const nlohmann::json s = summaryOf(d / "out");
  EXPECT_EQ(s["frames"].get<int>(), 0);
  EXPECT_NE(s["abort_reason"].get<std::string>().find("broken.rawlog"), std::string::npos) << s;
  EXPECT_FALSE(fs::exists(d / "out" / "autopilot.csv"));
  EXPECT_FALSE(fs::exists(d / "out" / "steps.csv"));
  EXPECT_EQ(snapshot(d / "broken.rawlog"), before);
}

TEST(RunFolderCli, ALiveRunThatNeverHearsAHeartbeatExits4AndItsSummarySaysWhy) {
  const fs::path d = outDir("no_heartbeat");
  leaveAnEarlierRun(d);
  // The simulated autopilot is silent from the start.
  const CliResult r = run("live --device 'sim://?silent_after=0' --px4 udp://127.0.0.1:" +
                          std::to_string(freePort()) +
                          " --set px4.connect_timeout_s=1 -q --out " + d.string());
  EXPECT_EQ(r.exit_code, 4) << r.output;
  const nlohmann::json s = summaryOf(d);
  EXPECT_EQ(s["frames"].get<int>(), 0);
  EXPECT_NE(s["abort_reason"].get<std::string>().find("HEARTBEAT"), std::string::npos) << s;
  EXPECT_FALSE(fs::exists(d / "autopilot.csv"));
}

TEST(RunFolderCli, AUsageErrorLeavesTheFolderAsItWas) {
  const fs::path d = outDir("usage");
  leaveAnEarlierRun(d);
  const auto before = snapshot(d);
  const CliResult r = run("simulate --set sim.duration=-1 --out " + d.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(snapshot(d), before);
}

// Zero frames is a failure, not a silent 0.
TEST(RunFolderCli, AFolderOfOnlyUndecodableImagesExits3) {
  const fs::path d = outDir("undecodable");
  for (const char* f : {"a.png", "b.png", "c.png"}) write(d / "in" / f, "not a png");
  const auto before = snapshot(d / "in");
  const CliResult r = run("replay --input " + (d / "in").string() + " --fps 30 --camera " +
                          kDataset + "/config.yaml -q --out " + (d / "out").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("none of its 3 frames could be decoded"), std::string::npos) << r.output;
  EXPECT_NE(summaryOf(d / "out")["abort_reason"].get<std::string>().find("none of its 3"),
            std::string::npos);
  EXPECT_EQ(snapshot(d / "in"), before);
}

TEST(RunFolderCli, ABagOfOnlyMalformedFramesExits3) {
  const fs::path d = outDir("malformed_bag");
  fs::create_directories(d);
  const std::string cmd = "\"" + std::string(TCMPC_PYTHON3) + "\" \"" + TCMPC_SOURCE_DIR +
                          "/modules/replay/test/write_bags.py\" \"" + (d / "bags").string() +
                          "\" >\"" + (d / "write.log").string() + "\" 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(d / "write.log");
  const fs::path bag = d / "bags" / "all_malformed.bag";
  const auto before = snapshot(bag);
  // IBVS: an MPC with visibility rows refuses this tiny camera's desired view up front.
  const CliResult r = run("replay --input " + bag.string() + " --controller ibvs -q --out " +
                          (d / "out").string());
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("none of its 3 frames could be decoded"), std::string::npos) << r.output;
  EXPECT_EQ(snapshot(bag), before);
}

// A rawlog cut in the middle of a record: the frames before the cut replay, stderr says
// the file is cut short and summary.json says truncated.
TEST(RunFolderCli, ARawlogCutInHalfReplaysItsFirstHalfAndSaysItIsTruncated) {
  const fs::path d = outDir("cut_rawlog");
  fs::create_directories(d / "in");
  const std::string bytes = slurp(kDataset + "/run.rawlog");
  write(d / "in" / "run.rawlog", bytes.substr(0, bytes.size() / 2 + 7));
  fs::copy(kDataset + "/run_Images", d / "in" / "run_Images", fs::copy_options::recursive);
  const CliResult r =
      run("replay --input " + (d / "in" / "run.rawlog").string() + " -q --out " +
          (d / "out").string());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("is cut short"), std::string::npos) << r.output;
  const nlohmann::json s = summaryOf(d / "out");
  EXPECT_TRUE(s["truncated"].get<bool>());
  EXPECT_GT(s["frames"].get<int>(), 10);
  EXPECT_LT(s["frames"].get<int>(), 61);
  // Complete, the same dataset is not truncated.
  const CliResult whole = run("replay --input " + kDataset + "/run.rawlog -q --out " +
                              (d / "whole").string());
  ASSERT_EQ(whole.exit_code, 0) << whole.output;
  EXPECT_FALSE(summaryOf(d / "whole")["truncated"].get<bool>());
}

}  // namespace
