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

#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

struct Interrupted {
  int exit_code{-1};
  std::string output;
  fs::path dir;
};

/// The run `args` (writing into --out DIR) interrupted by `sig` at each of `at_ms` once
/// it has written `rows` rows of steps.csv (buffered: the header line alone is ~500
/// bytes; a row ~300).
Interrupted interrupt(std::vector<std::string> args, const std::string& name, int sig,
                      std::vector<int> at_ms = {0}, size_t rows = 30) {
  Interrupted r;
  r.dir = fs::path(::testing::TempDir()) / ("tcmpc_interrupt_" + name);
  fs::remove_all(r.dir);
  args.insert(args.end(), {"--no-timing", "--out", r.dir.string()});
  tcmpc::testing::Interruption how;
  how.wait_for = r.dir / "steps.csv";
  how.min_bytes = 600 + 300 * rows;
  how.sig = sig;
  how.at_ms = std::move(at_ms);
  const tcmpc::testing::CliResult c = tcmpc::testing::interruptCli(TCMPC_CLI, args, how);
  r.exit_code = c.exit_code;
  r.output = c.output;
  return r;
}

/// A long run: 108000 frames at 30 Hz, far more than the test waits for (no mission, which
/// would end the flight at its done, a few seconds in).
const std::vector<std::string> kLongSimulation{"simulate", "--duration", "3600", "--set",
                                               "mission.enabled=false"};

Interrupted interruptRun(int sig, const std::string& name) {
  return interrupt(kLongSimulation, name, sig);
}

void expectCleanInterruption(const Interrupted& r) {
  EXPECT_EQ(r.exit_code, 130) << r.output;
  EXPECT_NE(r.output.find("interrupted: commanded"), std::string::npos) << r.output;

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
  EXPECT_FALSE(fs::exists(r.dir / "summary.json.tmp"));
  EXPECT_TRUE(fs::exists(r.dir / "config.yaml"));
}

TEST(Interrupt, SigintEndsTheRunWithExit130HoverWholeLinesAndAnInterruptedSummary) {
  expectCleanInterruption(interruptRun(SIGINT, "sigint"));
}

TEST(Interrupt, SigtermIsHandledLikeSigint) {
  expectCleanInterruption(interruptRun(SIGTERM, "sigterm"));
}

// A second and a third Ctrl-C while the run stops (an impatient user) are ignored: the
// stop still ends with exit 130, whole lines and a complete summary.
struct Repeat {
  const char* front_end;  // simulate | replay
  int signals;            // 2 or 3 in all
  int delay_ms;           // the later ones, this long into the stop
};

// What gtest prints for the parameter (and ctest's test names carry): the case, not the
// struct's bytes, of which the front end's pointer changes from build to build.
void PrintTo(const Repeat& r, std::ostream* os) {
  *os << r.front_end << ", " << r.signals << " signals, the later ones " << r.delay_ms
      << " ms into the stop";
}

std::string repeatName(const ::testing::TestParamInfo<Repeat>& p) {
  return std::string(p.param.front_end) + "_" + std::to_string(p.param.signals) + "x_" +
         std::to_string(p.param.delay_ms) + "ms";
}

class RepeatedInterrupt : public ::testing::TestWithParam<Repeat> {};

TEST_P(RepeatedInterrupt, LaterSignalsDuringTheStopAreIgnoredAndTheRunEndsCleanly) {
  const Repeat p = GetParam();
  std::vector<int> at{0, p.delay_ms};
  if (p.signals == 3) at.push_back(p.delay_ms + (p.delay_ms < 20 ? 1 : 20));
  std::vector<std::string> args = kLongSimulation;
  // The later signals of 50 ms and more find a simulation that has stopped, whatever its
  // camera: those runs project the corners (no renderer and detector to start, 0.4 s of
  // CPU each). 1 ms lands inside the stop, where a rendered frame is the longest.
  if (std::string(p.front_end) == "simulate" && p.delay_ms >= 50)
    args.insert(args.end(), {"--camera-mode", "geometric"});
  if (std::string(p.front_end) == "replay")  // ~6 s at the recorded rate
    args = {"replay", "--input", std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach/run.rawlog",
            "--pace", "realtime", "-q"};
  expectCleanInterruption(interrupt(args, repeatName(::testing::TestParamInfo<Repeat>(p, 0)), SIGINT, at, 20));
}

INSTANTIATE_TEST_SUITE_P(
    Stop, RepeatedInterrupt,
    // simulate and replay usually finish their stop (a frame, then the files) within a
    // few ms, so the later signals of 50-800 ms find them gone: 1 ms lands inside it.
    ::testing::Values(Repeat{"simulate", 3, 1}, Repeat{"replay", 3, 1}, Repeat{"simulate", 2, 50}, Repeat{"simulate", 2, 300},
                      Repeat{"simulate", 2, 800}, Repeat{"simulate", 3, 50},
                      Repeat{"simulate", 3, 300}, Repeat{"simulate", 3, 800},
                      Repeat{"replay", 2, 50}, Repeat{"replay", 2, 300}, Repeat{"replay", 2, 800},
                      Repeat{"replay", 3, 50}, Repeat{"replay", 3, 300}, Repeat{"replay", 3, 800}),
    repeatName);

}  // namespace

