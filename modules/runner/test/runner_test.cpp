// The runner with runs: a clean stop in every front end, run folders that a run must not
// destroy, a diverging vehicle, resources handed out per run. The records without a run
// (statistics, steps.csv, summary.json, the run folder's lock) are records_test's.
#include "tcmpc/runner/runner.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tcmpc/replay/source.h"
#include "tcmpc/runner/frame_loop.h"
#include "tcmpc/runner/image_frontend.h"
#include "tcmpc/runner/live.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/resources.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::runner {
namespace {

namespace fs = std::filesystem;
using tcmpc::testing::csvFields;
using tcmpc::testing::slurp;
using tcmpc::testing::touch;

// The test's own scratch folder: TempDir/tcmpc_runner_test_<test>_<name>, removed first.
fs::path freshDir(const std::string& name) {
  return tcmpc::testing::freshDir("tcmpc_runner_test", name);
}

config::AppConfig shortFlight() { return config::loadConfig("", {"sim.duration=1"}); }

TEST(RunSimulation, AStopRequestEndsTheRunWithAHoverRowAndAnInterruptedSummary) {
  const fs::path d = freshDir("stop");
  const config::AppConfig cfg = shortFlight();
  std::atomic<bool> stop{false};
  RunOptions opt;
  opt.out_dir = d.string();
  opt.stop = &stop;
  int seen = 0;
  pipeline::StepRecord last;
  opt.on_step = [&](const pipeline::StepRecord& r) {
    last = r;
    if (++seen == 5) stop = true;  // raised while frame 5 is recorded: frame 6 is the last
  };
  const RunSummary s = runSimulation(cfg, opt);
  EXPECT_TRUE(s.interrupted);
  EXPECT_EQ(s.frames, 6);
  EXPECT_TRUE(last.hover);
  EXPECT_EQ(last.u, Eigen::Vector4d::Zero());
  EXPECT_EQ(last.fault, pipeline::Fault::kInterrupted);
  const nlohmann::json j = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_TRUE(j["interrupted"].get<bool>());
  EXPECT_EQ(j["frames"].get<int>(), 6);
  // steps.csv: header + 6 whole lines, the last one the interrupting hover.
  std::ifstream in(d / "steps.csv");
  std::string line, last_line;
  int lines = 0;
  while (std::getline(in, line)) {
    ++lines;
    last_line = line;
  }
  EXPECT_EQ(lines, 7);
  EXPECT_NE(last_line.find("\"interrupted: hover\""), std::string::npos) << last_line;
}

TEST(RunSimulation, AQpDumpInsideAFreshOutputFolderIsCreated) {
  const fs::path d = freshDir("dump");
  RunOptions opt;
  opt.out_dir = d.string();
  opt.dump_qp = (d / "qp.jsonl").string();
  const RunSummary s = runSimulation(shortFlight(), opt);
  EXPECT_GT(s.qp_solves, 0u);
  std::ifstream in(d / "qp.jsonl");
  std::string line;
  size_t lines = 0;
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, s.qp_solves);
}

TEST(RunSimulation, ADivergingVehicleStopsTheRunWithAReasonAndAFullSummary) {
  // 200 m/s^2 of horizontal acceleration with no tilt limit to speak of and a huge gain:
  // the explicit physics step overshoots and the state grows without bound.
  const fs::path d = freshDir("diverge");
  config::AppConfig cfg = config::loadConfig("", {"sim.duration=20"});
  cfg.sim.quad.drag = 1000.0;  // bypasses the loader's cross-key checks on purpose
  RunOptions opt;
  opt.out_dir = d.string();
  const RunSummary s = runSimulation(cfg, opt);
  EXPECT_NE(s.abort_reason.find("diverged"), std::string::npos) << s.abort_reason;
  EXPECT_LT(s.frames, 600);
  const nlohmann::json j = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_EQ(j["abort_reason"].get<std::string>(), s.abort_reason);
  EXPECT_EQ(slurp(d / "summary.json").find("nan"), std::string::npos);
}

/// steps.csv's rows (without the header).
std::vector<std::string> stepRows(const fs::path& dir) {
  std::vector<std::string> rows = tcmpc::testing::lines(slurp(dir / "steps.csv"));
  if (!rows.empty()) rows.erase(rows.begin());
  return rows;
}

/// A stop request raised while the 5th frame is recorded.
struct StopAfterFive {
  std::atomic<bool> stop{false};
  int seen{0};
  RunOptions options(const fs::path& dir) {
    RunOptions o;
    o.out_dir = dir.string();
    o.stop = &stop;
    o.on_step = [this](const pipeline::StepRecord&) {
      if (++seen == 5) stop = true;
    };
    return o;
  }
};

/// The last row is the interrupted hover: zero command, hover, the interrupted fault.
void expectInterruptedHoverLast(const fs::path& dir, const RunSummary& s) {
  EXPECT_TRUE(s.interrupted);
  const std::vector<std::string> rows = stepRows(dir);
  ASSERT_EQ(rows.size(), 6u) << "frame 6 answers the stop raised at frame 5";
  const std::vector<std::string> header = csvFields(StepsCsvWriter::header().substr(
      0, StepsCsvWriter::header().size() - 1));
  const std::vector<std::string> last = csvFields(rows.back());
  ASSERT_EQ(last.size(), header.size()) << rows.back();
  std::map<std::string, std::string> cell;
  for (size_t i = 0; i < header.size(); ++i) cell[header[i]] = last[i];
  for (const char* u : {"u_vx", "u_vy", "u_vz", "u_wz"}) EXPECT_EQ(std::stod(cell[u]), 0.0) << u;
  EXPECT_EQ(cell["hover"], "1");
  EXPECT_EQ(cell["fault"], "\"interrupted: hover\"");
  const nlohmann::json j = nlohmann::json::parse(slurp(dir / "summary.json"));
  EXPECT_TRUE(j["interrupted"].get<bool>());
}

// Ctrl-C ends every front end the same way: the frame in hand becomes the interrupted
// hover, is recorded as the last row, and the summary says interrupted.
TEST(FrameLoop, AStopGivesTheInterruptedHoverAsTheLastRowInSimulateReplayAndLive) {
  {
    const fs::path d = freshDir("stop_sim");
    StopAfterFive s;
    expectInterruptedHoverLast(d, runSimulation(shortFlight(), s.options(d)));
  }
  {
    const fs::path d = freshDir("stop_replay");
    StopAfterFive s;
    ReplayOptions r;
    r.input = std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach/run.rawlog";
    expectInterruptedHoverLast(d, runReplay(config::loadConfig("", {}), r, s.options(d)));
  }
  {
    const fs::path d = freshDir("stop_live");
    StopAfterFive s;
    LiveOptions live;
    live.device = "sim://";
    live.dry_run = true;
    live.duration_s = 10.0;
    live.quiet = true;
    const LiveResult res = runLive(config::loadConfig("", {}), live, s.options(d));
    EXPECT_EQ(res.end, LiveEnd::kInterrupted);
    expectInterruptedHoverLast(d, res.summary);
  }
}

// A stop while no frame comes (a live camera that delivers nothing): the loop ends
// without a frame, and the summary still says the run was interrupted. The feed ends
// after 100 timeouts, so that a loop ignoring the stop ends as done instead of hanging.
class NoFrameFeed final : public Feed {
 public:
  FeedFrame next() override {
    FeedFrame f;
    f.status = ++timeouts_ > 100 ? ReadStatus::kEnd : ReadStatus::kTimeout;
    return f;
  }

 private:
  int timeouts_{0};
};

TEST(FrameLoop, AStopWhileNoFrameComesEndsTheLoopAndTheSummarySaysInterrupted) {
  const config::AppConfig cfg = config::loadConfig("", {});
  std::atomic<bool> stop{true};
  RunOptions o;
  o.stop = &stop;
  Runner runner(cfg, o, RunSummary{}, 0);
  pipeline::Pipeline pipeline(pipelineSettingsFor(cfg));
  NoFrameFeed feed;
  NoPlant plant;
  MeasuredScorer scorer;
  RoiHint hint(cfg.camera.intrinsics);
  const LoopResult r = runFrames({feed, plant, scorer, pipeline, nullptr, nullptr}, hint, runner);
  EXPECT_EQ(r.end, LoopEnd::kInterrupted);
  EXPECT_EQ(r.frames, 0);
  EXPECT_TRUE(runner.finish().interrupted);
}

// The frame-size check compares both dimensions: a frame of the calibration's width but
// another height is refused, naming it.
TEST(FrameSize, AFrameOfTheRightWidthButAnotherHeightIsRefused) {
  features::CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  vpImage<unsigned char> same_width(360, 640);  // rows, columns
  try {
    checkFrameSize("frame 7", same_width, k, "give the camera that took it");
    FAIL() << "640x360 passed as 640x480";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("frame 7 is 640x360"), std::string::npos) << e.what();
  }
  vpImage<unsigned char> same_height(480, 480);
  EXPECT_ANY_THROW(checkFrameSize("frame 8", same_height, k, ""));
  vpImage<unsigned char> right(480, 640);
  EXPECT_NO_THROW(checkFrameSize("frame 9", right, k, ""));
}

// A run's output never destroys its input: replaying DIR/run.rawlog into DIR (whose
// clean-up would delete the rawlog and run_Images/) is refused before anything is
// touched, naming both paths.
TEST(RunFolder, AReplayIntoTheFolderOfItsOwnInputIsRefusedAndTheInputKept) {
  const fs::path d = freshDir("own_input");
  fs::copy(fs::path(TCMPC_SOURCE_DIR) / "datasets/sim_gate_approach", d,
           fs::copy_options::recursive);
  const std::string rawlog = slurp(d / "run.rawlog");
  const size_t images = static_cast<size_t>(std::distance(fs::directory_iterator(d / "run_Images"),
                                                           fs::directory_iterator()));
  ReplayOptions r;
  r.input = (d / "run.rawlog").string();
  RunOptions o;
  o.out_dir = d.string();
  try {
    (void)runReplay(config::loadConfig("", {}), r, o);
    FAIL() << "a replay into its own input's folder ran";
  } catch (const OutputOverlapsInput& e) {
    EXPECT_NE(std::string(e.what()).find(d.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("run.rawlog"), std::string::npos) << e.what();
  }
  EXPECT_EQ(slurp(d / "run.rawlog"), rawlog);
  EXPECT_EQ(static_cast<size_t>(std::distance(fs::directory_iterator(d / "run_Images"),
                                              fs::directory_iterator())),
            images);
}

TEST(RunFolder, AQpDumpOntoAnInputIsRefused) {
  const fs::path d = freshDir("dump_input");
  fs::create_directories(d);
  const fs::path cfg = d / "mine.yaml";
  touch(cfg, "sim: {duration: 1}\n");
  RunOptions o;
  o.out_dir = (d / "out").string();
  o.dump_qp = cfg.string();
  o.inputs = {cfg.string()};
  EXPECT_THROW((void)runSimulation(shortFlight(), o), OutputOverlapsInput);
  EXPECT_EQ(slurp(cfg), "sim: {duration: 1}\n");
}

// Zero frames is a failure: a folder of images none of which decodes ends in an input
// error, and summary.json (written first) says why.
TEST(RunReplay, AFolderOfOnlyUndecodableImagesIsAnInputErrorWithASummary) {
  const fs::path d = freshDir("undecodable");
  fs::create_directories(d / "in");
  for (const char* f : {"a.png", "b.png", "c.png"}) touch(d / "in" / f, "not a png");
  ReplayOptions r;
  r.input = (d / "in").string();
  r.source.fps = 30.0;
  r.camera_given = true;
  RunOptions o;
  o.out_dir = (d / "out").string();
  EXPECT_THROW((void)runReplay(config::loadConfig("", {}), r, o), replay::InputError);
  const nlohmann::json j = nlohmann::json::parse(slurp(d / "out" / "summary.json"));
  EXPECT_NE(j["abort_reason"].get<std::string>().find("none of its 3 frames"), std::string::npos)
      << j["abort_reason"];
}

// A compare worker hands one detector to run after run: a course run switches the tag it
// follows gate by gate, and the next run must start on its own configuration's tag.
TEST(RunResources, ADetectorIsHandedOutOnItsConfigurationsTagWhateverTheLastRunSwitchedItTo) {
  RunResources resources;
  config::AppConfig cfg = config::loadConfig("", {"target.tag_id=3"});
  detection::TargetDetector& first = resources.detector(cfg);
  EXPECT_EQ(first.tagId(), 3);
  first.setTagId(5);  // the course's third gate
  detection::TargetDetector& again = resources.detector(cfg);
  EXPECT_EQ(&again, &first);  // the same settings: the same detector, not a new one
  EXPECT_EQ(again.tagId(), 3);
  cfg.detection.quad_decimate = 1.0;
  EXPECT_NE(&resources.detector(cfg), &first);  // another setting: another detector
}

}  // namespace
}  // namespace tcmpc::runner
