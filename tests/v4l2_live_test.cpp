// `live --device` on a V4L2 node without a camera: tests/fake_v4l2 (LD_PRELOAD) stands in
// for the kernel at the libc boundary with the streaming semantics (mmap buffers, QBUF and
// DQBUF, sequence numbers, monotonic timestamps) and delivers ViSP's AprilTag photograph
// with scripted faults: a spurious wake-up (EAGAIN), two frames the driver dropped (a
// sequence gap), an I/O error (EIO) and a 1.5 s stall. A dry run (nothing is sent) checks
// what the camera path does with each.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;

const char* kPhoto = "/usr/share/visp-images-data/ViSP-images/AprilTag/AprilTag.pgm";

std::vector<std::map<std::string, std::string>> readCsv(const fs::path& p, bool header = true,
                                                        std::vector<std::string> names = {}) {
  const std::vector<std::string> rows = tcmpc::testing::lines(slurp(p));
  std::vector<std::map<std::string, std::string>> out;
  if (rows.empty()) return out;
  if (header) names = tcmpc::testing::csvFields(rows[0]);
  for (size_t i = header ? 1 : 0; i < rows.size(); ++i) {
    const auto f = tcmpc::testing::csvFields(rows[i]);
    std::map<std::string, std::string> m;
    for (size_t j = 0; j < names.size() && j < f.size(); ++j) m[names[j]] = f[j];
    out.push_back(m);
  }
  return out;
}

struct Driven {
  tcmpc::testing::CliResult r;
  fs::path dir;
  nlohmann::json summary;
  std::vector<std::map<std::string, std::string>> steps, driver;  // driver: what was dequeued
};

Driven runOnFakeNode(const std::string& script, double duration_s) {
  Driven d;
  d.dir = tcmpc::testing::freshDir("tcmpc_v4l2_live", "run");
  fs::create_directories(d.dir);
  const fs::path node = d.dir / "video7", log = d.dir / "driver.csv";
  const std::string env = "LD_PRELOAD=" + std::string(TCMPC_FAKE_V4L2) +
                          " TCMPC_FAKE_V4L2_NODE=" + node.string() +
                          " TCMPC_FAKE_V4L2_IMAGE=" + kPhoto + " TCMPC_FAKE_V4L2_LOG=" +
                          log.string() + " TCMPC_FAKE_V4L2_SCRIPT='" + script + "' ";
  d.r = tcmpc::testing::runCli(env + TCMPC_CLI, "live --device " + node.string() +
                                                    " --camera " + std::string(TCMPC_SOURCE_DIR) +
                                                    "/config/default.yaml --dry-run --duration " +
                                                    std::to_string(duration_s) + " --out " +
                                                    (d.dir / "out").string());
  if (fs::exists(d.dir / "out" / "summary.json"))
    d.summary = nlohmann::json::parse(slurp(d.dir / "out" / "summary.json"));
  if (fs::exists(d.dir / "out" / "steps.csv")) d.steps = readCsv(d.dir / "out" / "steps.csv");
  if (fs::exists(log)) d.driver = readCsv(log, false, {"sequence", "stamp", "index"});
  return d;
}

TEST(LiveV4l2, StreamsMmapBuffersCountsTheDriversGapsUsesItsStampsRecoversFromEioAndAStall) {
  ASSERT_TRUE(fs::exists(kPhoto)) << kPhoto << ": scripts/setup.sh installs visp-images-data";
  const Driven d = runOnFakeNode("eagain@10,skip@20:2,eio@40,stall@70:1.5", 6.0);
  ASSERT_EQ(d.r.exit_code, 0) << d.r.output;
  ASSERT_FALSE(d.summary.is_null()) << d.r.output;
  // Counts, not rates: a loaded machine processes fewer of the 30 frames/s.
  ASSERT_GT(d.driver.size(), 60u) << d.r.output;
  ASSERT_GT(d.steps.size(), 20u);

  // Every frame processed was decoded from the buffer the driver filled: the photograph's
  // tag is found in each (a buffer the driver still owns is black).
  EXPECT_EQ(d.summary["frames_read"].get<int>(), static_cast<int>(d.steps.size()));
  EXPECT_GE(d.summary["detected_frames"].get<int>(), static_cast<int>(d.steps.size()) - 1);
  EXPECT_EQ(d.summary["kf_input"], "none");  // a dry run flies nothing

  // The driver's sequence numbers skip (two by the script): counted as dropped, by the driver.
  int gaps = 0;
  for (size_t i = 1; i < d.driver.size(); ++i)
    gaps += std::stoi(d.driver[i].at("sequence")) - std::stoi(d.driver[i - 1].at("sequence")) - 1;
  EXPECT_GE(gaps, 2);  // and more when the loaded machine left the driver no buffer
  EXPECT_EQ(d.summary["link"]["frames_dropped_driver"].get<int>(), gaps);
  EXPECT_GE(d.summary["link"]["frames_dropped"].get<int>(), gaps);

  // The capture times are the driver's timestamps: each frame's t (from the first) is a
  // driver stamp minus the first frame's, to the microsecond they are given in.
  std::vector<double> stamps;
  for (const auto& row : d.driver) stamps.push_back(std::stod(row.at("stamp")));
  const double t0 = std::stod(d.steps.front().at("t"));
  int matched = 0;
  for (size_t j0 = 0; j0 < std::min<size_t>(10, stamps.size()); ++j0) {  // the first processed
    int m = 0;
    for (const auto& row : d.steps) {
      const double t = std::stod(row.at("t")) - t0;
      bool found = false;
      for (size_t j = j0; j < stamps.size() && !found; ++j)
        found = std::abs((stamps[j] - stamps[j0]) - t) < 3e-6;
      m += found;
    }
    matched = std::max(matched, m);
  }
  EXPECT_EQ(matched, static_cast<int>(d.steps.size()));

  // EIO: said, streaming restarted, frames after it.
  EXPECT_NE(d.r.output.find("VIDIOC_DQBUF: EIO"), std::string::npos) << d.r.output;
  // The stall: zero velocity within the stale limit, then the commands resume.
  EXPECT_NE(d.r.output.find("zero velocity until they resume"), std::string::npos) << d.r.output;
  EXPECT_NE(d.r.output.find("commands resumed"), std::string::npos) << d.r.output;
  EXPECT_GT(d.summary["link"]["zero_setpoints_stale"].get<int>(), 10);
  double longest = 0.0;
  for (size_t i = 1; i < d.steps.size(); ++i)
    longest = std::max(longest, std::stod(d.steps[i].at("t")) - std::stod(d.steps[i - 1].at("t")));
  EXPECT_GT(longest, 1.4);
  EXPECT_LT(longest, 3.0);  // not lost: the camera came back
}

}  // namespace
