// The gate detector on rendered images: its corners against the projection of the gate's
// inner corners over seeded poses in a cluttered room (walls, floor texture, windows,
// doors and posters), with sensor noise and motion blur; and no gate reported in a room
// without one.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "flight_harness.h"
#include "tcmpc/common/angles.h"
#include "tcmpc/config/config.h"
#include "tcmpc/detection/gate_detector.h"
#include "tcmpc/features/features.h"
#include "tcmpc/render/renderer.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc {
namespace {

using common::kDegToRad;

/// A room with a flat gate of opening `side` (bars 8 % of it), no tag, walls, a textured
/// floor and 40 distractors.
sim::SimSettings roomWithGate(double side) {
  sim::SimSettings s = config::loadConfig("", {}).sim;
  s.gate.opening_width = side;
  s.gate.opening_height = side;
  s.gate.frame = 0.08 * side;
  s.gate.depth = 0.0;
  s.gate.tag = false;
  s.scene.walls = true;
  s.scene.textured_ground = true;
  s.scene.distractors = 40;
  return s;
}

/// Sensor noise (grey levels, seeded) on an image.
void addNoise(vpImage<unsigned char>* image, std::mt19937_64& rng, double sd) {
  std::normal_distribution<double> n(0.0, sd);
  for (unsigned i = 0; i < image->getSize(); ++i)
    image->bitmap[i] =
        static_cast<unsigned char>(std::clamp(image->bitmap[i] + n(rng) + 0.5, 0.0, 255.0));
}

/// The mean of `renders` images along a short sideways move of the camera (motion blur),
/// centred on the pose given.
void renderBlurred(render::Renderer& r, const Eigen::Matrix3d& w_R_c, const Eigen::Vector3d& w_p_c,
                   const Eigen::Vector3d& sweep, int renders, vpImage<unsigned char>* out) {
  if (renders <= 1) {
    r.render(w_R_c, w_p_c, out);
    return;
  }
  std::vector<float> sum;
  vpImage<unsigned char> one;
  for (int j = 0; j < renders; ++j) {
    const double a = static_cast<double>(j) / (renders - 1) - 0.5;
    r.render(w_R_c, w_p_c + a * sweep, &one);
    if (sum.empty()) sum.assign(one.getSize(), 0.0f);
    for (unsigned i = 0; i < one.getSize(); ++i) sum[i] += one.bitmap[i];
  }
  out->resize(one.getHeight(), one.getWidth());
  for (unsigned i = 0; i < one.getSize(); ++i)
    out->bitmap[i] = static_cast<unsigned char>(sum[i] / renders + 0.5f);
}

void dumpPgm(const vpImage<unsigned char>& image, const std::string& name) {
  const char* dir = std::getenv("TCMPC_GATE_DUMP");
  if (dir == nullptr) return;
  const cv::Mat m(static_cast<int>(image.getHeight()), static_cast<int>(image.getWidth()), CV_8U,
                  image.bitmap);
  cv::imwrite(std::string(dir) + "/" + name + ".png", m);
}

struct Pose {
  double distance, yaw, roll, pitch, x, y;  // m, rad, rad, rad, m, m (the opening in the camera)
};

// 60 seeded poses (at least 50 of them found): 0.8-6 m, yaw +-40 deg, roll and pitch +-15 deg, the opening off centre
// by up to a fifth of the distance; the opening's side grows with the distance band so
// that it fits in the image (0.35 m below 1.6 m, 0.6 m below 3 m, 1 m beyond).
TEST(GateDetector, CornersWithinOnePixelMedianAndTwoWorstOverAtLeast50ClutteredPoses) {
  const config::AppConfig cfg = config::loadConfig("", {});
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0), d01(0.0, 1.0);
  std::vector<double> errors;
  int found = 0, poses = 0;
  for (const double side : {0.35, 0.6, 1.0}) {
    const double near = side == 0.35 ? 0.8 : side == 0.6 ? 1.6 : 3.0;
    const double far = side == 0.35 ? 1.6 : side == 0.6 ? 3.0 : 6.0;
    const sim::SimSettings s = roomWithGate(side);
    render::Scene scene;
    scene.draw_tag = false;
    scene.boxes = sim::Simulator::gateBoxes(s);
    sim::Simulator::addRoom(s, &scene);
    render::Renderer renderer(scene, k);
    detection::DetectorSettings ds = cfg.detection;
    ds.roi = false;
    detection::GateDetector detector(ds, {side, side, s.gate.frame}, k);
    const std::array<Eigen::Vector3d, 4> corners = sim::Simulator::openingCorners(s);
    const Eigen::Vector3d centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
    Eigen::Matrix3d w_R_gate;
    w_R_gate << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // x east, y down, z north (as the tag)
    const int count = side == 1.0 ? 24 : 18;
    for (int n = 0; n < count; ++n, ++poses) {
      const Pose p{near + (far - near) * d01(rng), 40 * kDegToRad * u(rng),
                   15 * kDegToRad * u(rng), 15 * kDegToRad * u(rng), 0, 0};
      const double off = 0.2 * p.distance;
      const Eigen::Vector3d c_t(off * u(rng), 0.6 * off * u(rng), p.distance);
      const Eigen::Matrix3d c_R = (Eigen::AngleAxisd(p.roll, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(p.yaw, Eigen::Vector3d::UnitY()) *
                                   Eigen::AngleAxisd(p.pitch, Eigen::Vector3d::UnitX()))
                                      .toRotationMatrix();
      const Eigen::Matrix3d w_R_c = w_R_gate * c_R.transpose();
      const Eigen::Vector3d w_p_c = centre - w_R_c * c_t;
      features::Corners want;
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d c = w_R_c.transpose() * (corners[i] - w_p_c);
        want[i] = Eigen::Vector2d(k.px * c.x() / c.z() + k.u0, k.py * c.y() / c.z() + k.v0);
      }
      // A third of the frames blurred by a sideways move of 3 px during the exposure.
      const int renders = n % 3 == 0 ? 5 : 1;
      vpImage<unsigned char> image;
      renderBlurred(renderer, w_R_c, w_p_c, w_R_c.col(0) * (3.0 * p.distance / k.px), renders,
                    &image);
      addNoise(&image, rng, 2.0);
      dumpPgm(image, "pose" + std::to_string(poses));
      const detection::Detection d = detector.detect(image);
      if (!d.found) {
        std::cout << "no gate at pose " << poses << ": distance " << p.distance << " side "
                  << side << (d.unsure ? " (unsure)" : "") << "\n";
        continue;
      }
      ++found;
      double worst_here = 0.0;
      for (int i = 0; i < 4; ++i) {
        errors.push_back((d.pixels[i] - want[i]).norm());
        worst_here = std::max(worst_here, errors.back());
      }
      if (worst_here > 2.0) {
        std::cout << "pose " << poses << " distance " << p.distance << " side " << side
                  << " worst " << worst_here << " px:";
        for (int i = 0; i < 4; ++i)
          std::cout << " (" << d.pixels[i].transpose() << " | " << want[i].transpose() << ")";
        std::cout << "\n";
      }
    }
  }
  // A bar seen against something of nearly its own grey, or running out of the image, has
  // no edge to fit: the detector then reports nothing; at least 50 poses must be measured.
  std::cout << "gate found at " << found << " of " << poses << " poses\n";
  ASSERT_GE(found, 50);
  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2], worst = sorted.back();
  std::cout << "gate corners over the " << found << " poses found: median " << median << " px, worst "
            << worst << " px\n";
  EXPECT_LE(median, 1.0);
  EXPECT_LE(worst, 2.0);
}

// config/sim_course.yaml's third gate (1.3 m up, turned 120 deg, its front face the darkest
// of the three, its bars' inner faces 8-34 grey levels off it), rendered as the flight sees
// it: from where the search for it starts (0.2 m past the second gate, 1.9 m up, 4.7 m
// away, looking down on it) and from its servo distance (2.6 m on its axis, level), the
// camera turned -8 to +8 deg about its bearing, sensor noise 2 levels. The detector finds
// it in at least 8 of the 9 views from each, corners within 1.5 px of the projection (the
// detector that took the inner faces for the bars found it in none of the far views).
TEST(GateDetector, TheCoursesThirdGateIsFoundFromWhereItIsSearchedForAndFromItsServoDistance) {
  const config::AppConfig cfg = config::loadConfig(
      std::string(TCMPC_SOURCE_DIR) + "/config/sim_course.yaml", {"sim.gate.tag=false"});
  const features::CameraIntrinsics& k = cfg.camera.intrinsics;
  const std::vector<sim::GatePose> gates = sim::Simulator::gatePoses(cfg.sim);
  ASSERT_EQ(gates.size(), 3u);
  render::Scene scene;
  scene.draw_tag = false;
  scene.boxes = sim::Simulator::gateBoxes(cfg.sim);
  render::Renderer renderer(scene, k);
  detection::DetectorSettings ds = cfg.detection;
  ds.roi = false;
  detection::GateDetector detector(ds, {1.0, 1.0, cfg.sim.gate.frame}, k);
  const std::array<Eigen::Vector3d, 4> corners =
      sim::Simulator::openingCorners(gates[2], cfg.sim.gate.depth);
  Eigen::Matrix3d b_R_c;
  b_R_c << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // camera x right, y down, z forward in the body
  std::mt19937_64 rng(3);
  const auto foundFrom = [&](const Eigen::Vector3d& w_p_c) {
    const Eigen::Vector3d to = gates[2].centre - w_p_c;
    const double bearing = std::atan2(to.y(), to.x());
    int found = 0;
    for (int j = -4; j <= 4; ++j) {
      const Eigen::Matrix3d w_R_c =
          Eigen::AngleAxisd(bearing + 2.0 * j * kDegToRad, Eigen::Vector3d::UnitZ())
              .toRotationMatrix() *
          b_R_c;
      vpImage<unsigned char> image;
      renderer.render(w_R_c, w_p_c, &image);
      addNoise(&image, rng, 2.0);
      const detection::Detection d = detector.detect(image);
      if (!d.found) continue;
      double worst = 0.0;
      for (int i = 0; i < 4; ++i) {
        const Eigen::Vector3d c = w_R_c.transpose() * (corners[i] - w_p_c);
        const Eigen::Vector2d want(k.px * c.x() / c.z() + k.u0, k.py * c.y() / c.z() + k.v0);
        worst = std::max(worst, (d.pixels[i] - want).norm());
      }
      found += worst <= 1.5;
    }
    return found;
  };
  const Eigen::Vector3d past_second = gates[1].centre + 0.2 * gates[1].forward();
  EXPECT_GE(foundFrom(past_second), 8) << "from where the search starts";
  EXPECT_GE(foundFrom(gates[2].centre - 2.6 * gates[2].forward()), 8) << "from the servo distance";
}

// 300 frames of a room with its windows, doors and posters but no gate, from seeded poses
// all over it, looking anywhere (roll and pitch +-15 deg), with noise: nothing reported.
TEST(GateDetector, ReportsNoGateIn300FramesOfARoomWithoutOne) {
  const config::AppConfig cfg = config::loadConfig("", {});
  sim::SimSettings s = roomWithGate(1.0);
  s.scene.distractors = 60;
  render::Scene scene;
  scene.draw_tag = false;
  sim::Simulator::addRoom(s, &scene);
  render::Renderer renderer(scene, cfg.camera.intrinsics);
  detection::GateDetector detector(cfg.detection, {1.0, 1.0, 0.08}, cfg.camera.intrinsics);
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1.0, 1.0), d01(0.0, 1.0);
  const double back = -s.gate.tag_behind + s.scene.room_depth;
  int reported = 0;
  for (int n = 0; n < 300; ++n) {
    const Eigen::Vector3d w_p_c(back - 0.5 - 9.0 * d01(rng), 0.45 * s.scene.room_width * u(rng),
                                -(0.4 + 2.4 * d01(rng)));
    const double yaw = common::kPi * u(rng), roll = 15 * kDegToRad * u(rng),
                 pitch = 15 * kDegToRad * u(rng);
    // Camera axes: z along the body's x (north at yaw 0), x right, y down.
    Eigen::Matrix3d b_R_c;
    b_R_c << 0, 0, 1, 1, 0, 0, 0, 1, 0;
    const Eigen::Matrix3d w_R_b = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                   Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                      .toRotationMatrix();
    vpImage<unsigned char> image;
    renderer.render(w_R_b * b_R_c, w_p_c, &image);
    addNoise(&image, rng, 2.0);
    const detection::Detection d = detector.detect(image);
    if (d.found) {
      ++reported;
      dumpPgm(image, "false" + std::to_string(n));
      ADD_FAILURE() << "a gate reported in frame " << n;
    }
  }
  EXPECT_EQ(reported, 0);
}

// The default flight with the gate detector and no tag in the scene (`simulate --target
// gate --set sim.gate.tag=false`), rendered: converged and through the gate in >= 9 of 10
// seeds (measured: 10 of 10, the gate found in 26-40 % of the servo frames, the filter
// coasting between). The flights end at the mission's done, without the 1.5 s hover after
// it (a sixth of each flight; the frames up to done are the same): the traverse has passed
// the gate plane by then (seeds 1-10), and a crossing only in the hover would not count.
TEST(GateFlight, TenRenderedFlightsWithoutTheTagConvergeAndCrossTheGate) {
  int crossed = 0;
  for (int seed = 1; seed <= 10; ++seed) {
    const config::AppConfig cfg =
        config::loadConfig("", {"target.kind=gate", "sim.gate.tag=false", "mission.done_hover_s=0",
                                "sim.seed=" + std::to_string(seed)});
    const runner::RunSummary s = runner::runSimulation(cfg, testing_flights::flightOptions());
    EXPECT_EQ(s.camera_mode, "render");
    EXPECT_TRUE(s.convergence_time_s.has_value()) << "seed " << seed;
    ASSERT_TRUE(s.gate_crossed.has_value());
    crossed += *s.gate_crossed && s.convergence_time_s.has_value();
  }
  EXPECT_GE(crossed, 9);
}

}  // namespace
}  // namespace tcmpc
