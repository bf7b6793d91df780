// End-to-end: `tcmpc-ibvs live` flies the simulated vehicle through the same socket,
// session and client as a real flight (--device sim:// puts a simulated PX4 on the --px4
// address and a rendered camera on its vehicle), at real time. What the autopilot received
// (its autopilot.csv) is checked against the run's steps.csv; every failsafe is triggered
// from the far end of the wire. Bounds are protocol limits with margins for a loaded
// machine, not speed targets.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_jobs.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

using Result = tcmpc::testing::CliResult;

Result run(const std::string& args) { return tcmpc::testing::runCli(TCMPC_CLI, args); }

fs::path outDir(const std::string& name) { return tcmpc::testing::freshDir("tcmpc_live", name); }

int freePort() { return tcmpc::testing::freeUdpPort(); }

std::string px4() { return "--px4 udp://127.0.0.1:" + std::to_string(freePort()); }

/// A CSV file as rows of name -> text.
std::vector<std::map<std::string, std::string>> readCsv(const fs::path& p) {
  const std::vector<std::string> rows = tcmpc::testing::lines(slurp(p));
  std::vector<std::map<std::string, std::string>> out;
  if (rows.empty()) return out;
  const auto header = tcmpc::testing::csvFields(rows[0]);
  for (size_t i = 1; i < rows.size(); ++i) {
    const auto f = tcmpc::testing::csvFields(rows[i]);
    std::map<std::string, std::string> m;
    for (size_t j = 0; j < header.size() && j < f.size(); ++j) m[header[j]] = f[j];
    out.push_back(m);
  }
  return out;
}

struct Setpoint {
  double t;
  float v[4];
  double yaw{0.0};  // the vehicle's when the autopilot received it, rad
  bool zero() const { return v[0] == 0 && v[1] == 0 && v[2] == 0 && v[3] == 0; }
};

std::vector<Setpoint> autopilotLog(const fs::path& dir, const std::string& frame = "1") {
  std::vector<Setpoint> out;
  for (const auto& r : readCsv(dir / "autopilot.csv")) {
    Setpoint s{std::stod(r.at("t")),
               {std::stof(r.at("vx")), std::stof(r.at("vy")), std::stof(r.at("vz")),
                std::stof(r.at("yaw_rate"))},
               std::stod(r.at("yaw"))};
    EXPECT_EQ(r.at("coordinate_frame"), frame);
    EXPECT_EQ(r.at("type_mask"), "1479");  // 0x05C7
    out.push_back(s);
  }
  return out;
}

/// Each frame's command, as the float32 a setpoint carries.
std::vector<std::array<float, 4>> commands(const fs::path& dir) {
  std::vector<std::array<float, 4>> out;
  for (const auto& r : readCsv(dir / "steps.csv"))
    out.push_back(
        {static_cast<float>(std::stod(r.at("u_vx"))), static_cast<float>(std::stod(r.at("u_vy"))),
         static_cast<float>(std::stod(r.at("u_vz"))), static_cast<float>(std::stod(r.at("u_wz")))});
  return out;
}

/// True when the setpoint is the command u rotated into NED (px4.setpoint_frame local_ned)
/// by the vehicle's yaw: vz and the yaw rate exactly u's float32, the horizontal speed
/// kept, the horizontal direction turned by the yaw the autopilot had (to 0.05 rad: the
/// link's yaw comes from 50 Hz ATTITUDE).
bool same(const Setpoint& s, const std::array<float, 4>& u) {
  if (s.v[2] != u[2] || s.v[3] != u[3]) return false;
  const double hs = std::hypot(s.v[0], s.v[1]), hu = std::hypot(u[0], u[1]);
  if (std::abs(hs - hu) > 1e-6) return false;
  if (hu < 1e-3) return true;
  const double turn = std::atan2(s.v[1], s.v[0]) - std::atan2(u[1], u[0]);
  return std::abs(std::remainder(turn - s.yaw, 2.0 * M_PI)) < 0.05;
}

/// How long the stream ends with zero velocity, s (0 when the last setpoint is not zero).
double zeroTail(const std::vector<Setpoint>& sp) {
  size_t i = sp.size();
  while (i > 0 && sp[i - 1].zero()) --i;
  if (i == sp.size() || i == 0) return 0.0;
  return sp.back().t - sp[i - 1].t;
}

TEST(Live, FliesTheSimulatedVehicleToConvergenceAndTheAutopilotGetsExactlyStepsCsv) {
  const fs::path d = outDir("fly");
  const Result r = run("live --device sim:// " + px4() + " --arm --duration 7 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("px4: autopilot in OFFBOARD"), std::string::npos) << r.output;
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  ASSERT_FALSE(s["convergence_time_s"].is_null()) << s.dump(2);
  EXPECT_LT(s["final_error_norm"].get<double>(), 0.1);
  EXPECT_TRUE(s["link"]["offboard"].get<bool>());
  EXPECT_TRUE(s["link"]["fault"].is_null());
  // 1 Hz heartbeats over the ~7.5 s the link ran.
  const double hb = s["link"]["heartbeats_sent"].get<double>();
  EXPECT_GE(hb, 7.0 * 0.8);
  EXPECT_LE(hb, 8.5 * 1.2);

  // Every frame's command reached the autopilot, in order, rotated by the vehicle's yaw;
  // nothing else did but repeats of them and zero (before the first frame and the hold
  // at the end).
  const auto sp = autopilotLog(d);
  const auto u = commands(d);
  ASSERT_GT(u.size(), 150u);
  size_t k = 0;
  for (const Setpoint& p : sp)
    if (k < u.size() && same(p, u[k])) ++k;
  EXPECT_EQ(k, u.size()) << "frame " << k << "'s command never reached the autopilot";
  for (const Setpoint& p : sp) {
    bool known = p.zero();
    for (const auto& c : u) known = known || same(p, c);
    EXPECT_TRUE(known) << "a setpoint no frame commanded, at t = " << p.t;
    // Within the limiter's bounds (limiter.max_speed 1 m/s, max_yaw_rate 1 rad/s).
    EXPECT_LE(std::sqrt(p.v[0] * p.v[0] + p.v[1] * p.v[1] + p.v[2] * p.v[2]), 1.0 + 1e-6);
    EXPECT_LE(std::abs(p.v[3]), 1.0 + 1e-6);
  }
  ASSERT_GT(sp.size(), 2u);
  EXPECT_GE((sp.size() - 1) / (sp.back().t - sp.front().t), 20.0);  // setpoints >= 20 Hz
  EXPECT_GT(zeroTail(sp), 0.4);                                     // the stop hold

  // Latency is logged per frame; ATTITUDE levelled almost every frame (on a loaded machine
  // a frame can find no fresh ATTITUDE now and then: 2 of 198 with both cores busy).
  int with_attitude = 0;
  const auto rows = readCsv(d / "steps.csv");
  for (const auto& row : rows) {
    EXPECT_EQ(row.at("setpoint_sent"), "1");
    EXPECT_GT(std::stod(row.at("latency_ms")), 0.0);
    EXPECT_GE(std::stod(row.at("latency_ms")), std::stod(row.at("image_age_ms")));
    with_attitude += row.at("attitude") == "1";
  }
  EXPECT_GE(with_attitude, 0.95 * static_cast<double>(rows.size()));
}

// sim://?camera_delay=20,80: each frame reaches the loop 20-80 ms (seeded, uniform) after
// its capture, stamped with the capture. Robust facts only (the settling times against a
// fixed latency are measured by scripts/frame_latency_runs.sh: docs/realtime-tests.md):
// every frame is at least 20 ms old when processed, the ages spread over the jitter, and
// with each frame predicted over its own age (kf.latency per_frame, the default) the
// flight converges.
TEST(Live, WithAJitteredCameraDelayEveryFrameIsOlderThanItsDelayAndTheFlightConverges) {
  const fs::path d = outDir("delay");
  const Result r = run("live --device \"sim://?camera_delay=20,80\" " + px4() +
                       " --arm --duration 8 -q --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto rows = readCsv(d / "steps.csv");
  ASSERT_GT(rows.size(), 50u);
  double youngest = 1e9, oldest = 0.0;
  for (const auto& row : rows) {
    const double age = std::stod(row.at("image_age_ms"));
    youngest = std::min(youngest, age);
    oldest = std::max(oldest, age);
  }
  EXPECT_GE(youngest, 20.0);
  EXPECT_GE(oldest - youngest, 30.0);  // 60 ms of jitter: not a fixed delay
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_FALSE(s["convergence_time_s"].is_null()) << s.dump(2);
}

TEST(Live, WithBodyNedSetpointsTheSimulatedPx4RotatesByTheFullAttitudeAndTheFlightConverges) {
  const fs::path d = outDir("fly_body_ned");
  const Result r = run("live --device sim:// " + px4() +
                       " --arm --duration 7 --set px4.setpoint_frame=body_ned --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  ASSERT_FALSE(s["convergence_time_s"].is_null()) << s.dump(2);
  EXPECT_LT(s["final_error_norm"].get<double>(), 0.1);
  // Frame 8 on the wire; what the autopilot flew is R(q) of it, not the wire values.
  int tilted = 0;
  for (const auto& row : readCsv(d / "autopilot.csv")) {
    EXPECT_EQ(row.at("coordinate_frame"), "8");
    const double dz = std::stod(row.at("vd")) - std::stod(row.at("vz"));
    tilted += std::abs(std::stod(row.at("pitch"))) > 0.02 && std::abs(dz) > 1e-4;
  }
  EXPECT_GT(tilted, 5);
}

TEST(Live, ACameraStallGivesZeroVelocityWithinHalfASecondAndTheCommandsResume) {
  const fs::path d = outDir("stall");
  const Result r = run("live --device 'sim://?camera_stall=3,4.5' " + px4() +
                       " --arm --duration 6 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("zero velocity until they resume"), std::string::npos) << r.output;
  const auto sp = autopilotLog(d);
  double last_cmd = 0.0, first_zero = -1.0, resumed = -1.0;
  for (const Setpoint& p : sp) {
    if (p.t < 3.0 && !p.zero()) last_cmd = p.t;
    if (p.t >= 3.0 && p.t < 4.5 && p.zero() && first_zero < 0.0) first_zero = p.t;
    if (p.t >= 4.5 && !p.zero() && resumed < 0.0) resumed = p.t;
  }
  ASSERT_GT(first_zero, 0.0);
  // The last frame before the stall is at most one frame period before it.
  EXPECT_LT(first_zero - last_cmd, 0.5 + 0.1);
  for (const Setpoint& p : sp) {
    if (p.t >= first_zero && p.t < 4.5) {
      EXPECT_TRUE(p.zero()) << "t = " << p.t;
    }
  }
  EXPECT_GT(resumed, 0.0);
  EXPECT_LT(resumed, 4.5 + 0.2);
}

// The autopilot stops talking 1.5, 2.5 or 3 s after it started: early in the stream, and
// later.
class SilentAutopilot : public ::testing::TestWithParam<double> {};

TEST_P(SilentAutopilot, StopsTheStreamWithZeroVelocityFirstAndExits4) {
  const double silent = GetParam();
  const fs::path d = outDir("silent");
  const Result r = run("live --device 'sim://?silent_after=" + std::to_string(silent) + "' " +
                       px4() + " --duration 10 --out " + d.string());
  EXPECT_EQ(r.exit_code, 4) << r.output;
  EXPECT_NE(r.output.find("the autopilot went silent"), std::string::npos) << r.output;
  const auto sp = autopilotLog(d);
  ASSERT_FALSE(sp.empty());
  // Silent from `silent` s (of the simulated autopilot's clock); 1-1.5 s later the link is
  // declared lost, zero velocity goes out for px4.stop_hold_s (0.5 s), then nothing. The
  // 0.6 s beyond that is scheduling: with the machine loaded four times over, the program
  // noticed 0.12 s past the 0.3 s this allowed before; a link never declared lost, or one
  // declared on a longer timeout, still fails.
  EXPECT_LT(sp.back().t, silent + 1.5 + 0.5 + 0.6);
  EXPECT_GT(sp.back().t, silent + 1.0 - 0.1);
  // A link we cannot hear may still hear us: the last setpoints it heard are zero, for
  // the hold (0.5 s at 20 Hz: 10 setpoints; 5 with margin for a loaded machine).
  int zero_tail = 0;
  for (auto it = sp.rbegin(); it != sp.rend() && it->zero(); ++it) ++zero_tail;
  EXPECT_GE(zero_tail, 5) << "the stream did not end with zero velocity";
  EXPECT_GT(zeroTail(sp), 0.4);
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_FALSE(s["link"]["fault"].is_null());
}

INSTANTIATE_TEST_SUITE_P(Link, SilentAutopilot, ::testing::Values(1.5, 2.5, 3.0),
                         [](const ::testing::TestParamInfo<double>& p) {
                           return "after_" + std::to_string(static_cast<int>(p.param * 10)) +
                                  "ds";
                         });

TEST(Live, ARefusedOffboardExits4WithTheAutopilotsAnswer) {
  const fs::path d = outDir("reject");
  const Result r = run("live --device 'sim://?reject_offboard=1' " + px4() +
                       " --arm --duration 10 --out " + d.string());
  EXPECT_EQ(r.exit_code, 4) << r.output;
  EXPECT_NE(r.output.find("refused OFFBOARD (COMMAND_ACK denied)"), std::string::npos) << r.output;
}

TEST(Live, WithoutArmOffboardIsNeverRequestedAndThePilotsSwitchHandsOver) {
  const fs::path d = outDir("pilot");
  const Result r = run("live --device 'sim://?pilot_offboard=1.5' " + px4() +
                       " --duration 4 --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_EQ(s["link"]["commands_sent"].get<int>(), 0);
  EXPECT_TRUE(s["link"]["offboard"].get<bool>());
  // Followed only once the "pilot" switched: before 1.5 s of setpoints nothing flew.
  int followed_early = 0, followed_late = 0;
  const auto rows = readCsv(d / "autopilot.csv");
  const double t0 = std::stod(rows.front().at("t"));
  for (const auto& row : rows) {
    const bool f = row.at("followed") == "1";
    (std::stod(row.at("t")) - t0 < 1.4 ? followed_early : followed_late) += f;
  }
  EXPECT_EQ(followed_early, 0);
  EXPECT_GT(followed_late, 30);
}

TEST(Live, SigintStreamsZeroVelocityForHalfASecondFlushesAndExits130) {
  const fs::path d = outDir("sigint");
  const std::string port = std::to_string(freePort());
  const fs::path log = d.string() + ".log";
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* f = std::freopen(log.c_str(), "w", stdout);
    if (!f || dup2(fileno(stdout), STDERR_FILENO) < 0) _exit(127);
    const std::string url = "udp://127.0.0.1:" + port, out = d.string();
    execl(TCMPC_CLI, TCMPC_CLI, "live", "--device", "sim://", "--px4", url.c_str(), "--arm",
          "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_GT(pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(3500));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  const std::string output = slurp(log);
  ASSERT_TRUE(WIFEXITED(status)) << output;
  EXPECT_EQ(WEXITSTATUS(status), 130) << output;
  EXPECT_NE(output.find("interrupted: commanded zero velocity"), std::string::npos) << output;
  const auto sp = autopilotLog(d);
  ASSERT_GT(sp.size(), 20u);
  // The tail: only zero, for at least 0.4 s, and before it the flight's commands.
  EXPECT_GT(zeroTail(sp), 0.4);
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_TRUE(s["interrupted"].get<bool>());
}

// A second and a third Ctrl-C 50, 300 or 800 ms into the stop (an impatient pilot) are
// ignored: the whole zero hold (1 s here) reaches the autopilot, every file is complete.
struct RepeatedSigint {
  int signals;   // 2 or 3 in all
  int delay_ms;  // the later ones, this long after the first
};

// What gtest prints for the parameter (and ctest's test names carry): the case, not bytes.
void PrintTo(const RepeatedSigint& r, std::ostream* os) {
  *os << r.signals << " signals, the later ones " << r.delay_ms << " ms after the first";
}

class LiveRepeatedSigint : public ::testing::TestWithParam<RepeatedSigint> {};

TEST_P(LiveRepeatedSigint, LaterSignalsNeitherCutTheZeroHoldNorTheFiles) {
  const RepeatedSigint p = GetParam();
  const fs::path d = outDir("sigints");
  tcmpc::testing::Interruption how;
  how.wait_for = d / "steps.csv";
  how.min_bytes = 600 + 300 * 20;  // 20 frames flown (steps.csv is buffered)
  how.at_ms = {0, p.delay_ms};
  if (p.signals == 3) how.at_ms.push_back(p.delay_ms + 20);
  const Result r = tcmpc::testing::interruptCli(
      TCMPC_CLI,
      {"live", "--device", "sim://", "--px4", "udp://127.0.0.1:" + std::to_string(freePort()),
       "--arm", "--set", "px4.stop_hold_s=1", "-q", "--out", d.string()},
      how);
  ASSERT_EQ(r.exit_code, 130) << r.output;
  EXPECT_NE(r.output.find("interrupted: commanded zero velocity"), std::string::npos) << r.output;
  // The autopilot heard zero for the whole hold (its log: 1 s, less one setpoint period).
  const auto sp = autopilotLog(d);
  EXPECT_GT(zeroTail(sp), 1.0 - 0.1);
  // steps.csv: whole lines, the last the interrupted hover; the summary counts them all.
  const std::string csv = slurp(d / "steps.csv");
  ASSERT_FALSE(csv.empty());
  EXPECT_EQ(csv.back(), '\n');
  const auto rows = readCsv(d / "steps.csv");
  ASSERT_FALSE(rows.empty());
  EXPECT_EQ(rows.back().at("fault"), "\"interrupted: hover\"");
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_TRUE(s["interrupted"].get<bool>());
  EXPECT_EQ(s["frames"].get<size_t>(), rows.size());
  EXPECT_FALSE(fs::exists(d / "summary.json.tmp"));
}

INSTANTIATE_TEST_SUITE_P(Stop, LiveRepeatedSigint,
                         ::testing::Values(RepeatedSigint{2, 50}, RepeatedSigint{2, 300},
                                           RepeatedSigint{2, 800}, RepeatedSigint{3, 50},
                                           RepeatedSigint{3, 300}, RepeatedSigint{3, 800}),
                         [](const ::testing::TestParamInfo<RepeatedSigint>& p) {
                           return std::to_string(p.param.signals) + "x_" +
                                  std::to_string(p.param.delay_ms) + "ms";
                         });

TEST(Live, SaveImagesRecordsADatasetThatReplaysToTheSameFeaturesAndCommands) {
  const fs::path d = outDir("rec"), rep = outDir("replay");
  // --arm: the vehicle flies, so it tilts and the levelling matters. kf.latency fixed: the
  // recording has the frames' capture stamps but not when their commands left, so replay
  // predicts over kf.latency_s; live with per_frame would add each frame's own age.
  const Result r = run("live --device sim:// " + px4() +
                       " --arm --duration 3.5 --save-images --set kf.latency=fixed -q --out " +
                       d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Result p =
      run("replay --input " + (d / "run.rawlog").string() + " -q --out " + rep.string());
  ASSERT_EQ(p.exit_code, 0) << p.output;
  const auto a = readCsv(d / "steps.csv"), b = readCsv(rep / "steps.csv");
  ASSERT_EQ(a.size(), b.size());
  int levelled = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    levelled += a[i].at("attitude") == "1";
    // Both predict over the frames' own stamps, live from the run start and replay from
    // the first frame: the same intervals up to rounding.
    for (const char* c : {"z_xn", "z_yn", "z_an", "z_theta", "u_vx", "u_vy", "u_vz", "u_wz"}) {
      ASSERT_EQ(a[i].at(c).empty(), b[i].at(c).empty()) << "frame " << i << " " << c;
      if (!a[i].at(c).empty()) {
        EXPECT_NEAR(std::stod(a[i].at(c)), std::stod(b[i].at(c)), 1e-9) << "frame " << i << " " << c;
      }
    }
  }
  EXPECT_GT(levelled, 0);  // the recording carries the ATTITUDE the frames were levelled with
}

// A recording that cannot be written is a fault, not something to fly on with: --out on
// a 200 KB tmpfs fills after a few images. The run is mounted in a private mount namespace
// (unshare: no root needed), so the autopilot's log goes outside it (autopilot_log=).
TEST(Live, AFullDiskDuringSaveImagesCommandsZeroAtOnceAndExits3NamingTheFile) {
  const fs::path d = outDir("fulldisk"), out = d / "tmpfs", log = d / "autopilot.csv";
  fs::create_directories(out);
  if (std::system("unshare -rm true >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "no private mount namespace here (unshare -rm): cannot mount a small tmpfs";
  const std::string live = std::string(TCMPC_CLI) + " live --device 'sim://?autopilot_log=" +
                           log.string() + "' " + px4() + " --arm --duration 20 --save-images --out " +
                           out.string();
  const Result r = tcmpc::testing::runCli(
      "unshare", "-rm sh -c \"mount -t tmpfs -o size=200k tmpfs " + out.string() + " && exec " +
                     live + "\"");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  // The first write that failed, named with the reason, and what was done about it.
  EXPECT_NE(r.output.find(out.string() + "/"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("write failed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("commanded zero velocity"), std::string::npos) << r.output;
  const auto sp = autopilotLog(d);
  ASSERT_FALSE(sp.empty()) << r.output;
  // It did not fly on: the stream ended long before --duration, with the zero hold.
  EXPECT_LT(sp.back().t, 10.0);
  EXPECT_GT(zeroTail(sp), 0.4);
  // Within one frame of the failed write: when an image failed (img_NNNNNN.png, frame N),
  // the autopilot heard at most frames 0..N's commands, each a new value at most once.
  const size_t img = r.output.find("img_");
  if (img != std::string::npos) {
    const int failed_frame = std::stoi(r.output.substr(img + 4, 6));
    int changes = 0;
    for (size_t i = 1; i < sp.size(); ++i)
      changes += !std::equal(sp[i].v, sp[i].v + 4, sp[i - 1].v) && !sp[i].zero();
    EXPECT_LE(changes, failed_frame + 1) << r.output;
  }
}

TEST(Live, UsageErrorsExit2) {
  const std::string cam = " --camera " + std::string(TCMPC_SOURCE_DIR) + "/config/default.yaml";
  // (command line, what the message must say: "" for the exit code alone), all in one
  // process of the program (cli_jobs.h).
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"live --device /dev/video0" + cam, "--px4 udp://HOST:PORT to fly"},
      {"live --device sim:// --dry-run --arm", ""},
      {"live --device sim:// --px4 tcp://127.0.0.1:1", "not a udp:// address"},
      {"live --device sim:// --px4 udp://10.1.2.3:14540 --duration 1", "loopback"},
      {"live --device 'sim://?silence=1' --dry-run", ""},
      {"live --device /dev/video0 --dry-run", "--camera F is required"},  // no calibration
  };
  std::vector<std::string> lines;
  for (const auto& c : cases) lines.push_back(c.first);
  const std::vector<tcmpc::testing::CliResult> results =
      tcmpc::testing::runEachInOneProcess(TCMPC_CLI, lines);
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_EQ(results[i].exit_code, 2) << cases[i].first << ": " << results[i].output;
    EXPECT_NE(results[i].output.find(cases[i].second), std::string::npos)
        << cases[i].first << ": " << results[i].output;
  }
}

TEST(Live, AMissingCameraExits3NamingTheDevice) {
  const std::string cam = " --camera " + std::string(TCMPC_SOURCE_DIR) + "/config/default.yaml";
  const Result r = run("live --device /dev/video99 --dry-run" + cam);
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("/dev/video99"), std::string::npos) << r.output;
}

TEST(Live, ListDevicesPrintsTheCamerasOrSaysThereAreNone) {
  const Result r = run("live --list-devices");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(r.output.find("/dev/video") != std::string::npos) << r.output;
}

TEST(Live, ADryRunFliesNothingAndSendsNothing) {
  const fs::path d = outDir("dry");
  const Result r = run("live --device sim:// --dry-run --duration 1.5 -q --out " + d.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_FALSE(fs::exists(d / "autopilot.csv"));  // no autopilot was started
  const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_TRUE(s["link"]["dry_run"].get<bool>());
  // The camera loop ran and every frame's command was computed and counted, not sent. Not
  // a frame rate: a rendered sim:// camera on a loaded 2-core machine makes 9 fps, not 30.
  EXPECT_GT(s["frames"].get<int>(), 0);
  EXPECT_GE(s["link"]["setpoints_sent"].get<int>(), s["frames"].get<int>());
}

TEST(ReplayPx4, NoAutopilotAtTheAddressExits4AfterTheConnectTimeout) {
  const fs::path d = outDir("nopx4");
  const Result r = run("replay --input " + std::string(TCMPC_SOURCE_DIR) +
                       "/datasets/sim_gate_approach/run.rawlog " + px4() +
                       " --set px4.connect_timeout_s=1 -q --out " + d.string());
  EXPECT_EQ(r.exit_code, 4) << r.output;
  EXPECT_NE(r.output.find("no HEARTBEAT from the autopilot"), std::string::npos) << r.output;
}

}  // namespace
