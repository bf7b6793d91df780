// End-to-end: SIGINT / SIGTERM during a long simulated run (docs/outputs.md, exit code
// 130). The run must finish its frame, command hover, flush whole lines and write a valid
// summary.json marked interrupted.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

struct Interrupted {
  int exit_code{-1};
  std::string output;
  fs::path dir;
};

/// Starts a one-hour simulation, waits until it has written `rows` rows of steps.csv,
/// sends `sig`, and waits for the process to end.
Interrupted interruptRun(int sig, const std::string& name, size_t rows = 30) {
  Interrupted r;
  r.dir = fs::path(::testing::TempDir()) / ("tcmpc_interrupt_" + name);
  fs::remove_all(r.dir);
  const fs::path log = r.dir.string() + ".log";
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string out = r.dir.string();
    std::FILE* f = std::freopen(log.c_str(), "w", stdout);
    if (!f || dup2(fileno(stdout), STDERR_FILENO) < 0) _exit(127);
    // A long run: 108000 frames at 30 Hz, far more than the test waits for.
    execl(TCMPC_CLI, TCMPC_CLI, "simulate", "--duration", "3600", "--no-timing", "--out",
          out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  EXPECT_GT(pid, 0);
  // steps.csv is buffered: wait until enough of it has reached the disk (the header line
  // alone is ~500 bytes; a row ~300). Bounded, so a broken binary cannot hang the suite.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < give_up) {
    std::error_code ec;
    const auto size = fs::file_size(r.dir / "steps.csv", ec);
    if (!ec && size > 600 + 300 * rows) break;
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      ADD_FAILURE() << "the run ended before it was interrupted: " << slurp(log);
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, sig);
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1000 - WTERMSIG(status);
  r.output = slurp(log);
  return r;
}

void expectCleanInterruption(const Interrupted& r) {
  EXPECT_EQ(r.exit_code, 130) << r.output;
  EXPECT_NE(r.output.find("interrupted: commanded hover"), std::string::npos) << r.output;

  // steps.csv: whole lines only, each with the header's number of fields.
  const std::string csv = slurp(r.dir / "steps.csv");
  ASSERT_FALSE(csv.empty());
  EXPECT_EQ(csv.back(), '\n') << "steps.csv ends in a partial line";
  const std::vector<std::string> rows = tcmpc::testing::lines(csv);
  ASSERT_GE(rows.size(), 3u);
  const std::vector<std::string> header = tcmpc::testing::csvFields(rows.front());
  for (size_t i = 1; i < rows.size(); ++i)
    ASSERT_EQ(tcmpc::testing::csvFields(rows[i]).size(), header.size())
        << "row " << i << ": " << rows[i];

  // The last row is the interrupting frame: hover, zero command, the reason in fault.
  const std::vector<std::string> last = tcmpc::testing::csvFields(rows.back());
  auto col = [&](const char* name) {
    for (size_t j = 0; j < header.size(); ++j)
      if (header[j] == name) return last[j];
    ADD_FAILURE() << "no column " << name;
    return std::string();
  };
  EXPECT_EQ(col("hover"), "1");
  for (const char* u : {"u_vx", "u_vy", "u_vz", "u_wz"}) EXPECT_EQ(std::stod(col(u)), 0.0) << u;
  EXPECT_EQ(col("fault"), "\"interrupted: hover\"");

  // summary.json: valid, marked interrupted, counting exactly the rows written.
  const nlohmann::json s = nlohmann::json::parse(slurp(r.dir / "summary.json"));
  EXPECT_TRUE(s["interrupted"].get<bool>());
  EXPECT_EQ(s["frames"].get<size_t>(), rows.size() - 1);
  EXPECT_LT(s["frames"].get<int>(), 108000);
  EXPECT_FALSE(fs::exists(r.dir / "summary.json.tmp"));
  EXPECT_TRUE(fs::exists(r.dir / "config.yaml"));
}

TEST(Interrupt, SigintEndsTheRunWithExit130HoverWholeLinesAndAnInterruptedSummary) {
  expectCleanInterruption(interruptRun(SIGINT, "sigint"));
}

TEST(Interrupt, SigtermIsHandledLikeSigint) {
  expectCleanInterruption(interruptRun(SIGTERM, "sigterm"));
}

}  // namespace
