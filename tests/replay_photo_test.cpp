// Replay on a real photograph (issue 10): ViSP's AprilTag.pgm (Debian visp-images-data, a
// 640x480 camera photo of 12 tag36h11 tags with real sensor noise, blur and lighting)
// warped along a camera path (pan, tilt, roll and zoom about the principal point), so the
// expected corners of every frame are known: the first frame's detection mapped through
// that frame's homography.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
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

// Issue 10 acceptance: a bag written by an independent tool (Debian's python3-rosbag,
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
