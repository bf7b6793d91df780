// Replay on a real photograph: ViSP's AprilTag.pgm (Debian visp-images-data, a
// 640x480 camera photo of 12 tag36h11 tags with real sensor noise, blur and lighting)
// warped along a camera path (pan, tilt, roll and zoom about the principal point), so the
// expected corners of every frame are known: the first frame's detection mapped through
// that frame's homography.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <random>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "tcmpc/config/config.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/io/rawlog.h"
#include "tcmpc/replay/source.h"
#include "tcmpc/runner/replay.h"
#include "tcmpc/runner/simulate.h"

namespace tcmpc {
namespace {
namespace fs = std::filesystem;

const char* kPhoto = "/usr/share/visp-images-data/ViSP-images/AprilTag/AprilTag.pgm";
constexpr int kFrames = 40;

// The homography of frame k: a camera rotating about its centre (K R K^-1) and zooming.
Eigen::Matrix3d homography(int k, const features::CameraIntrinsics& c) {
  const double s = static_cast<double>(k) / (kFrames - 1);
  Eigen::Matrix3d K;
  K << c.px, 0, c.u0, 0, c.py, c.v0, 0, 0, 1;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.06 * std::sin(6.0 * s), Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(0.04 * s, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(0.10 * s, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  Eigen::Matrix3d Z = Eigen::Matrix3d::Identity();
  Z(0, 0) = Z(1, 1) = 1.0 + 0.3 * s;  // zoom in by 30 %
  return K * Z * R * K.inverse();
}

Eigen::Vector2d apply(const Eigen::Matrix3d& H, const Eigen::Vector2d& p) {
  const Eigen::Vector3d q = H * p.homogeneous();
  return q.hnormalized();
}

TEST(ReplayPhoto, AWarpedRealPhotoReplaysWithFeaturesThatFollowTheWarp) {
  const cv::Mat photo = cv::imread(kPhoto, cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(photo.empty()) << kPhoto << " missing: scripts/setup.sh installs visp-images-data";
  config::AppConfig cfg = config::loadConfig("", {"kf.enabled=false"});
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  ASSERT_EQ(photo.cols, k.width);
  ASSERT_EQ(photo.rows, k.height);

  // The largest tag of the photo is the target; its id is held for the whole sequence.
  vpImage<unsigned char> first(static_cast<unsigned>(photo.rows),
                               static_cast<unsigned>(photo.cols));
  for (int y = 0; y < photo.rows; ++y)
    for (int x = 0; x < photo.cols; ++x) first[y][x] = photo.at<unsigned char>(y, x);
  detection::TagDetector largest(cfg.detection, -1);
  const detection::Detection d0 = largest.detect(first);
  ASSERT_TRUE(d0.found);
  EXPECT_GE(d0.tags_seen, 10);  // a multi-tag photograph
  cfg.target.tag_id = d0.id;

  const fs::path dir = fs::path(::testing::TempDir()) / "tcmpc_replay_photo";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream stamps(dir / "timestamps.txt");
  stamps.precision(17);
  for (int i = 0; i < kFrames; ++i) {
    const Eigen::Matrix3d H = homography(i, k);
    cv::Mat Hcv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Hcv.at<double>(r, c) = H(r, c);
    cv::Mat out;
    cv::warpPerspective(photo, out, Hcv, photo.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    char name[32];
    std::snprintf(name, sizeof name, "photo_%03d.png", i);
    cv::imwrite((dir / name).string(), out);
    stamps << 12.0 + i / 30.0 << "\n";
  }
  stamps.close();

  runner::ReplayOptions r;
  r.input = dir.string();
  r.camera_given = true;
  runner::RunOptions opt;
  opt.record_timing = false;
  std::vector<pipeline::StepRecord> steps;
  opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
  const runner::RunSummary s = runner::runReplay(cfg, r, opt);
  EXPECT_EQ(s.frames_read, kFrames);
  EXPECT_EQ(s.frames_skipped, 0);
  ASSERT_EQ(static_cast<int>(steps.size()), kFrames);

  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  const features::FeatureModel model(ps.features, ps.mount, ps.desired);
  int detected = 0;
  double worst_xy = 0.0, worst_an = 0.0;
  for (int i = 0; i < kFrames; ++i) {
    if (!steps[i].detected) continue;
    ++detected;
    features::Corners c;
    for (int j = 0; j < 4; ++j) c[j] = apply(homography(i, k), d0.pixels[j]);
    const auto m = model.measure(features::toNormalized(c, k));
    ASSERT_TRUE(m.has_value());
    worst_xy = std::max(worst_xy, (steps[i].z.head<2>() - m->q.head<2>()).cwiseAbs().maxCoeff());
    worst_an = std::max(worst_an, std::abs(steps[i].z(2) / m->q(2) - 1.0));
    EXPECT_NEAR(steps[i].t, i / 30.0, 1e-9);  // from timestamps.txt, from the first
  }
  EXPECT_EQ(detected, kFrames);
  // Measured: 0.9 mm in x_n, y_n and 0.12 % in a_n (the detector on interpolated real pixels).
  EXPECT_LT(worst_xy, 2e-3) << "x_n, y_n, m";
  EXPECT_LT(worst_an, 0.005) << "a_n, relative";
  std::cout << "real photo, " << s.detected_frames << "/" << kFrames << " detected, worst |dx_n|,"
            << "|dy_n| " << worst_xy << " m, worst a_n " << 100 * worst_an << " %\n";
}

// A camera that moves on its own (not by the replayed commands): ViSP's photograph seen
// along a smooth pan, tilt, roll and zoom of `frames` frames, optionally hand-held (a
// 1.3 Hz wobble and seeded frame-to-frame jitter of the rotation). Written as PNGs with
// 30 Hz timestamps into `dir`; returns the target tag's id.
int writeCameraPath(const fs::path& dir, int frames, bool shake, const features::CameraIntrinsics& c,
                    const config::AppConfig& cfg) {
  const cv::Mat photo = cv::imread(kPhoto, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(photo.empty()) << kPhoto << " missing: scripts/setup.sh installs visp-images-data";
  vpImage<unsigned char> first(static_cast<unsigned>(photo.rows),
                               static_cast<unsigned>(photo.cols));
  for (int y = 0; y < photo.rows; ++y)
    for (int x = 0; x < photo.cols; ++x) first[y][x] = photo.at<unsigned char>(y, x);
  detection::TagDetector largest(cfg.detection, -1);
  const detection::Detection d0 = largest.detect(first);
  EXPECT_TRUE(d0.found);
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream stamps(dir / "timestamps.txt");
  stamps.precision(17);
  std::mt19937 gen(5);
  std::normal_distribution<double> jitter(0.0, 0.0015);  // rad per frame
  Eigen::Matrix3d K;
  K << c.px, 0, c.u0, 0, c.py, c.v0, 0, 0, 1;
  for (int i = 0; i < frames; ++i) {
    const double s = static_cast<double>(i) / (frames - 1), t = i / 30.0;
    double pan = 0.06 * std::sin(2.0 * M_PI * s), tilt = 0.04 * std::sin(M_PI * s);
    if (shake) {
      pan += 0.008 * std::sin(2.0 * M_PI * 1.3 * t) + jitter(gen);
      tilt += 0.006 * std::cos(2.0 * M_PI * 1.3 * t) + jitter(gen);
    }
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(pan, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(0.10 * s, Eigen::Vector3d::UnitZ()))
                                  .toRotationMatrix();
    Eigen::Matrix3d Z = Eigen::Matrix3d::Identity();
    Z(0, 0) = Z(1, 1) = 1.0 + 0.2 * s;
    const Eigen::Matrix3d H = K * Z * R * K.inverse();
    cv::Mat Hcv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int cc = 0; cc < 3; ++cc) Hcv.at<double>(r, cc) = H(r, cc);
    cv::Mat out;
    cv::warpPerspective(photo, out, Hcv, photo.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    char name[32];
    std::snprintf(name, sizeof name, "path_%03d.png", i);
    cv::imwrite((dir / name).string(), out);
    stamps << 3.0 + t << "\n";
  }
  return d0.id;
}

struct FilterOnPath {
  int detected{0}, rejected{0}, restarts{0};
  double rms_raw{0.0}, rms_filtered{0.0};  // frame-to-frame change of z and of q
  std::string kf_input;
};

/// Replays the sequence with the filter on (the defaults) and counts what it did.
FilterOnPath replayWithFilter(const fs::path& dir, int tag_id) {
  config::AppConfig cfg = config::loadConfig("", {});
  cfg.target.tag_id = tag_id;
  runner::ReplayOptions r;
  r.input = dir.string();
  r.camera_given = true;
  runner::RunOptions opt;
  opt.record_timing = false;
  std::vector<pipeline::StepRecord> steps;
  opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
  const runner::RunSummary summary = runner::runReplay(cfg, r, opt);
  FilterOnPath out;
  out.kf_input = summary.kf_input;
  int pairs = 0;
  for (size_t i = 0; i < steps.size(); ++i) {
    const pipeline::StepRecord& s = steps[i];
    out.detected += s.detected;
    out.rejected += s.kf_status == estimation::KfStatus::kRejected;
    out.restarts += s.kf_status == estimation::KfStatus::kReinitialized;
    if (i == 0 || !s.detected || !steps[i - 1].detected || !s.servoing || !steps[i - 1].servoing)
      continue;
    ++pairs;
    out.rms_raw += (s.z - steps[i - 1].z).squaredNorm();
    out.rms_filtered += (s.q - steps[i - 1].q).squaredNorm();
  }
  out.rms_raw = std::sqrt(out.rms_raw / std::max(1, pairs));
  out.rms_filtered = std::sqrt(out.rms_filtered / std::max(1, pairs));
  EXPECT_GT(pairs, static_cast<int>(steps.size()) - 10);
  return out;
}

// A recording this controller did not fly: the filter must not predict with the replayed
// controller's commands (they did not move this camera); it predicts with the features'
// own rate and keeps nearly every clean detection.
TEST(ReplayPhoto, WithTheFilterOnACameraOnItsOwnPathIsTrackedNotRejectedAndSmoothed) {
  const config::AppConfig cfg = config::loadConfig("", {});
  for (const bool shake : {false, true}) {
    SCOPED_TRACE(shake ? "hand-held, with shake" : "smooth path");
    const fs::path dir = fs::path(::testing::TempDir()) /
                         (shake ? "tcmpc_replay_photo_shake" : "tcmpc_replay_photo_path");
    const int id = writeCameraPath(dir, 120, shake, cfg.camera.intrinsics, cfg);
    const FilterOnPath f = replayWithFilter(dir, id);
    EXPECT_EQ(f.kf_input, "none");
    EXPECT_GE(f.detected, 118);
    EXPECT_LE(f.rejected, 0.05 * f.detected) << f.rejected << " of " << f.detected << " rejected";
    EXPECT_LE(f.restarts, 1);
    EXPECT_LT(f.rms_filtered, f.rms_raw);
    std::cout << (shake ? "hand-held" : "smooth") << ": " << f.detected << " detected, "
              << f.rejected << " rejected, " << f.restarts << " restarts, RMS frame-to-frame "
              << "change raw " << f.rms_raw << ", filtered " << f.rms_filtered << "\n";
  }
}

// Our own rawlog carries the commands that were flown: the replay predicts with those
// (kf_input flown), which for a simulated flight are the replayed controller's own, so
// the features are those of predicting with the commands.
TEST(ReplayPhoto, OurOwnRawlogPredictsWithItsFlownCommandsAndGivesTheSameFeatures) {
  const fs::path out = fs::path(::testing::TempDir()) / "tcmpc_replay_flown";
  fs::remove_all(out);
  const config::AppConfig cfg = config::loadConfig("", {"sim.duration=3"});
  runner::RunOptions sim;
  sim.out_dir = out.string();
  sim.save_images = true;
  sim.record_timing = false;
  runner::runSimulation(cfg, sim);
  const auto fly = [&](std::optional<pipeline::KfInput> input, std::string* kf_input) {
    runner::ReplayOptions r;
    r.input = (out / "run.rawlog").string();
    r.kf_input = input;
    runner::RunOptions opt;
    opt.record_timing = false;
    std::vector<pipeline::StepRecord> steps;
    opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
    *kf_input = runner::runReplay(cfg, r, opt).kf_input;
    return steps;
  };
  std::string chosen, forced;
  const auto flown = fly(std::nullopt, &chosen);
  const auto commands = fly(pipeline::KfInput::kCommands, &forced);
  EXPECT_EQ(chosen, "flown");
  EXPECT_EQ(forced, "commands");
  ASSERT_GT(flown.size(), 60u);
  ASSERT_EQ(flown.size(), commands.size());
  double worst = 0.0;
  for (size_t i = 0; i < flown.size(); ++i) {
    ASSERT_EQ(flown[i].servoing, commands[i].servoing) << "frame " << i;
    worst = std::max(worst, (flown[i].q - commands[i].q).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-9);
  std::cout << "own rawlog: flown vs commands, worst |dq| " << worst << "\n";
}

// The sequence in datasets/ (rendered by simulate --save-images --no-kf, so the features it
// logged are the raw measurements) replays to those features on every frame: detection,
// the region of interest and the features are unchanged since it was recorded.
TEST(ReplayDataset, TheShippedSequenceReplaysToTheFeaturesItLogged) {
  const std::string dir = std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach";
  const config::AppConfig cfg = config::loadConfig(dir + "/config.yaml", {});
  ASSERT_FALSE(cfg.kf.enabled);
  runner::ReplayOptions r;
  r.input = dir + "/run.rawlog";  // its camera parameters are the calibration
  runner::RunOptions opt;
  opt.record_timing = false;
  std::vector<pipeline::StepRecord> steps;
  opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
  const runner::RunSummary s = runner::runReplay(cfg, r, opt);
  EXPECT_EQ(s.frames_read, 60);
  EXPECT_EQ(s.detected_frames, 60);
  io::RawlogReader log(r.input);
  io::RawlogRecord rec;
  size_t i = 0;
  while (log.next(&rec)) {
    ASSERT_LT(i, steps.size());
    ASSERT_TRUE(rec.q_valid) << "frame " << i;
    ASSERT_TRUE(steps[i].detected) << "frame " << i;
    EXPECT_LT((steps[i].z - rec.q).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
    ++i;
  }
  EXPECT_EQ(i, steps.size());
}

// acceptance: a bag written by an independent tool (Debian's python3-rosbag,
// modules/replay/test/write_bags.py --from-raw) with the shipped sequence's frames and its
// calibration as CameraInfo replays to the same features and commands as the same images
// from the folder.
TEST(ReplayDataset, ABagWrittenByPythonRosbagReplaysLikeTheFolder) {
  const std::string dir = std::string(TCMPC_SOURCE_DIR) + "/datasets/sim_gate_approach";
  config::AppConfig cfg = config::loadConfig(dir + "/config.yaml", {});
  cfg.features.virtual_camera = false;  // neither a folder nor a bag carries the attitude
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  const fs::path tmp = fs::path(::testing::TempDir()) / "tcmpc_replay_bag_vs_folder";
  fs::remove_all(tmp);
  fs::create_directories(tmp / "raw");
  {
    auto src = replay::openSource(dir + "/run_Images", {});
    std::ofstream times(tmp / "raw" / "times.txt");
    times.precision(17);
    while (auto f = src->next()) {
      ASSERT_TRUE(f->ok) << f->error;
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d.raw", f->index);
      std::ofstream(tmp / "raw" / name, std::ios::binary)
          .write(reinterpret_cast<const char*>(f->image.bitmap),
                 static_cast<std::streamsize>(f->image.getSize()));
      times << f->t << "\n";
    }
  }
  const fs::path bag = tmp / "seq.bag";
  std::ostringstream cmd;
  cmd.precision(17);
  cmd << "\"" << TCMPC_PYTHON3 << "\" \"" << TCMPC_SOURCE_DIR
      << "/modules/replay/test/write_bags.py\" --from-raw \"" << (tmp / "raw").string() << "\" \""
      << bag.string() << "\" " << k.width << " " << k.height << " " << k.px << " " << k.py << " "
      << k.u0 << " " << k.v0 << " >\"" << (tmp / "write.log").string() << "\" 2>&1";
  ASSERT_EQ(std::system(cmd.str().c_str()), 0)
      << cmd.str() << "\n"
      << std::ifstream(tmp / "write.log").rdbuf() << "\n(python3-rosbag: run scripts/setup.sh)";

  const auto fly = [&](const std::string& input, bool camera_given) {
    runner::ReplayOptions r;
    r.input = input;
    r.camera_given = camera_given;  // the bag: its CameraInfo
    runner::RunOptions opt;
    opt.record_timing = false;
    std::vector<pipeline::StepRecord> steps;
    opt.on_step = [&](const pipeline::StepRecord& s) { steps.push_back(s); };
    runner::runReplay(cfg, r, opt);
    return steps;
  };
  const auto from_folder = fly(dir + "/run_Images", true);
  const auto from_bag = fly(bag.string(), false);
  ASSERT_EQ(from_folder.size(), 60u);
  ASSERT_EQ(from_bag.size(), from_folder.size());
  for (size_t i = 0; i < from_bag.size(); ++i) {
    ASSERT_EQ(from_bag[i].detected, from_folder[i].detected) << "frame " << i;
    EXPECT_LT((from_bag[i].z - from_folder[i].z).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
    EXPECT_LT((from_bag[i].u - from_folder[i].u).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
    EXPECT_NEAR(from_bag[i].t, from_folder[i].t, 1e-6) << "frame " << i;
  }
}

}  // namespace
}  // namespace tcmpc
