// The simulator's camera beyond the geometry: latency in whole frames, the
// rendered images (seeded noise and exposure, motion blur) and the gate crossing.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "tcmpc/sim/simulator.h"

namespace tcmpc::sim {
namespace {

constexpr double kTs = 1.0 / 30.0;

features::CameraMount forward() {
  return features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.1, 0, 0));
}

SimSettings geometric() {
  SimSettings s;
  s.camera_mode = CameraMode::kGeometric;
  s.start_offset = {2.5, 0.0, 0.0};
  s.start_yaw_deg = 0.0;
  return s;
}

// A 10-cell fiducial (white ring, black square, one white data cell).
render::Tag pattern() {
  render::Tag t;
  t.cells = 10;
  t.border_cells = 8;
  t.pixels.assign(100, 0);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x)
      if (x == 0 || y == 0 || x == 9 || y == 9 || (x == 3 && y == 4)) t.pixels[y * 10 + x] = 255;
  return t;
}

std::vector<SimFrame> flyForward(const SimSettings& s, int frames) {
  const render::Tag tag = pattern();
  Simulator sim(s, features::TargetSettings{}, features::CameraIntrinsics{}, forward(), kTs,
                s.camera_mode == CameraMode::kRender ? &tag : nullptr);
  std::vector<SimFrame> out;
  for (int k = 0; k < frames; ++k) {
    out.push_back(sim.capture());
    sim.apply(Eigen::Vector4d(0.4, 0.1, 0.0, 0.2), kTs);
  }
  return out;
}

// With latency_frames = 2 the camera delivers, at frame k, what it saw at frame k - 2
// (corners and attitude), while the truth is the vehicle now; nothing before frame 2.
TEST(SimCamera, LatencyDeliversTheFrameCapturedLatencyFramesAgo) {
  SimSettings s = geometric();
  const std::vector<SimFrame> now = flyForward(s, 20);
  s.latency_frames = 2;
  const std::vector<SimFrame> late = flyForward(s, 20);
  EXPECT_FALSE(late[0].detected);
  EXPECT_FALSE(late[1].detected);
  for (int k = 2; k < 20; ++k) {
    ASSERT_TRUE(late[k].detected) << k;
    EXPECT_DOUBLE_EQ(late[k].t, now[k - 2].t);
    EXPECT_DOUBLE_EQ(late[k].pitch, now[k - 2].pitch);
    for (int i = 0; i < 4; ++i) EXPECT_EQ(late[k].pixels[i], now[k - 2].pixels[i]) << k;
    EXPECT_EQ(late[k].truth.p, now[k].truth.p) << k;  // the vehicle now
  }
}

TEST(SimCamera, RenderModeNeedsTheTagPattern) {
  SimSettings s = geometric();
  s.camera_mode = CameraMode::kRender;
  EXPECT_THROW(
      Simulator(s, features::TargetSettings{}, features::CameraIntrinsics{}, forward(), kTs),
      std::invalid_argument);
}

// Sensor noise and exposure come from the seed: the same seed gives the same image bytes,
// another seed other bytes; with both effects off the seed does not change the image.
TEST(SimCamera, RenderedImagesFollowTheSeed) {
  SimSettings s = geometric();
  s.camera_mode = CameraMode::kRender;
  const auto image = [&](int seed) {
    SimSettings t = s;
    t.seed = seed;
    return *flyForward(t, 3).back().image;
  };
  vpImage<unsigned char> a = image(1), b = image(1), c = image(2);  // operator== is not const
  EXPECT_EQ(a.getWidth(), 640u);
  EXPECT_TRUE(a == b);
  EXPECT_FALSE(a == c);
  s.render.noise_std = 0.0;
  s.render.exposure_jitter = 0.0;
  vpImage<unsigned char> quiet1 = image(1), quiet2 = image(2);
  EXPECT_TRUE(quiet1 == quiet2);
}

// The loss pattern of a seed does not depend on the camera mode: the image draws come
// from their own generator.
TEST(SimCamera, RenderModeLosesTheSameFramesAsGeometric) {
  SimSettings s = geometric();
  s.loss.dropout_rate = 0.4;
  s.loss.outlier_rate = 0.3;
  const std::vector<SimFrame> g = flyForward(s, 40);
  s.camera_mode = CameraMode::kRender;
  const std::vector<SimFrame> r = flyForward(s, 40);
  int lost = 0;
  for (int k = 0; k < 40; ++k) {
    EXPECT_EQ(g[k].lost, r[k].lost) << k;
    EXPECT_EQ(g[k].outlier_corner, r[k].outlier_corner) << k;
    lost += r[k].lost;
  }
  EXPECT_GT(lost, 0);
}

// Yawing fast smears the image over the exposure: the frame is the mean of sub-frame
// renders. Hovering, it is one sharp render.
TEST(SimCamera, MotionBlurWhenTheImageMovesDuringTheExposure) {
  SimSettings s = geometric();
  s.camera_mode = CameraMode::kRender;
  const render::Tag tag = pattern();
  Simulator sim(s, features::TargetSettings{}, features::CameraIntrinsics{}, forward(), kTs, &tag);
  EXPECT_EQ(sim.capture().blur_renders, 0);
  for (int k = 0; k < 15; ++k) sim.apply(Eigen::Vector4d(0.0, 0.0, 0.0, 1.0), kTs);
  // 1 rad/s x 8 ms x 615 px = 4.9 px of motion: ceil(4.9 / 1.5) = 4 renders at most
  const SimFrame f = sim.capture();
  EXPECT_GE(f.blur_renders, 3);
  EXPECT_LE(f.blur_renders, s.render.max_blur_renders);
}

// The crossing is judged where the body centre passes the gate plane.
TEST(SimGate, StraightThroughTheOpeningCrossesInsideBesideItDoesNot) {
  const auto cross = [](double lateral) {
    SimSettings s = geometric();
    s.start_offset = {2.5, lateral, 0.0};
    Simulator sim(s, features::TargetSettings{}, features::CameraIntrinsics{}, forward(), kTs);
    for (int k = 0; k < 200 && !sim.gateCrossing(); ++k)
      sim.apply(Eigen::Vector4d(1.0, 0.0, 0.0, 0.0), kTs);
    return sim.gateCrossing();
  };
  const auto centre = cross(0.0);
  ASSERT_TRUE(centre.has_value());
  EXPECT_TRUE(centre->inside);
  EXPECT_NEAR(centre->lateral, 0.0, 1e-9);
  EXPECT_NEAR(centre->vertical, 0.0, 0.01);  // the tilt couples a little into the height
  // Opening 1.0 m wide, clearance 0.15 m: inside while |lateral| <= 0.35 m.
  EXPECT_TRUE(cross(0.34)->inside);
  const auto edge = cross(0.36);
  ASSERT_TRUE(edge.has_value());
  EXPECT_FALSE(edge->inside);
  EXPECT_NEAR(edge->lateral, 0.36, 1e-9);
}

TEST(SimGate, HoveringNeverCrosses) {
  Simulator sim(geometric(), features::TargetSettings{}, features::CameraIntrinsics{}, forward(),
                kTs);
  for (int k = 0; k < 100; ++k) sim.apply(Eigen::Vector4d::Zero(), kTs);
  EXPECT_FALSE(sim.gateCrossing().has_value());
}

}  // namespace
}  // namespace tcmpc::sim

namespace tcmpc::sim {
namespace {

// target.kind = gate: the geometric camera reports the opening's inner corners (front
// face), from a start taken 2.5 m before the opening, not before the tag: straight
// ahead at 2.4 m (camera 0.1 m ahead of the body), a 1 m square spans 615 / 2.4 px.
TEST(SimCamera, AGateTargetProjectsTheOpeningsInnerCornersFromAStartBeforeTheOpening) {
  SimSettings s = geometric();
  s.pixel_noise = 0.0;
  s.gate.depth = 0.0;
  features::TargetSettings target;
  target.kind = features::TargetKind::kGate;
  const features::CameraIntrinsics k;
  Simulator sim(s, target, k, forward(), kTs);
  const SimFrame f = sim.capture();
  ASSERT_TRUE(f.detected);
  const double half = 0.5 * k.px * 1.0 / 2.4;
  const double want[4][2] = {{-half, -half}, {half, -half}, {half, half}, {-half, half}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(f.pixels[i].x(), k.u0 + want[i][0], 1e-9) << "corner " << i;
    EXPECT_NEAR(f.pixels[i].y(), k.v0 + want[i][1], 1e-9) << "corner " << i;
  }
}

// sim.gate.tag = false leaves the tag and its board out of the rendered scene; the gate's
// colour is sim.gate.rgb.
TEST(SimScene, TagFalseLeavesTheTagAndItsBoardOutAndTheGateTakesItsColour) {
  SimSettings s = geometric();
  s.gate.tag = false;
  s.gate.rgb = {0.2, 0.4, 0.6};
  const render::Scene scene = Simulator::sceneFor(s, features::TargetSettings{}, pattern());
  EXPECT_FALSE(scene.draw_tag);
  ASSERT_EQ(scene.boxes.size(), Simulator::gateBoxes(s).size());
  for (const render::Box& b : scene.boxes) {
    EXPECT_FLOAT_EQ(b.rgb[0], 0.2f);
    EXPECT_FLOAT_EQ(b.rgb[2], 0.6f);
  }
  s.gate.tag = true;
  EXPECT_EQ(Simulator::sceneFor(s, features::TargetSettings{}, pattern()).boxes.size(),
            Simulator::gateBoxes(s).size() + 2);  // board and stand
}


// sim.light: the gate's own level at its centre, linear along the leg to the next gate,
// the first gate's before it and the last one's past it.
TEST(SimLight, TheLevelIsEachGatesAtItsCentreLinearBetweenAndTheEndsBeyond) {
  std::vector<GatePose> gates(3);
  gates[0].centre = {0.0, 0.0, -1.5};
  gates[1].centre = {4.0, 0.0, -1.5};
  gates[2].centre = {4.0, 4.0, -1.5};
  const std::vector<double> light{1.0, 0.5, 1.5};
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, light, gates[1].centre), 0.5);
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, light, {1.0, 0.3, -1.5}), 0.875);
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, light, {4.2, 3.0, -1.0}), 1.25);
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, light, {-3.0, 0.0, -1.5}), 1.0);
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, light, {4.0, 7.0, -1.5}), 1.5);
  EXPECT_DOUBLE_EQ(Simulator::lightLevel(gates, {}, gates[1].centre), 1.0);
}

// The same view of a gate (yaw 0, 2.5 m ahead, the next gate 10 m on) rendered as the first
// gate of a course and as the second: with light [0.5, 1] the first one's top bar is half
// as bright as the second's (within 3 %), without sim.light the two are the same grey.
TEST(SimLight, AGateUnderHalfTheLightOfTheNextIsRenderedHalfAsBright) {
  const auto topBarGrey = [](const std::vector<double>& course, const std::vector<double>& light) {
    SimSettings s = geometric();
    s.camera_mode = CameraMode::kRender;
    s.render.noise_std = 0.0;
    s.render.exposure_jitter = 0.0;
    s.gate.tag = false;
    s.course = course;
    s.light = light;
    features::TargetSettings target;
    target.kind = features::TargetKind::kGate;
    const render::Tag tag = pattern();
    const features::CameraIntrinsics k;
    Simulator sim(s, target, k, forward(), kTs, &tag);
    const SimFrame f = sim.capture();
    EXPECT_TRUE(f.capture_corners_valid);
    const features::Corners px = features::toPixels(f.capture_corners, k);
    // Along the top bar, half a bar (0.08 of the 1 m opening) above the opening's top edge.
    const double bar = 0.08 * (px[1].x() - px[0].x());
    double sum = 0.0;
    int n = 0;
    for (double a = 0.1; a <= 0.9; a += 0.02, ++n) {
      const Eigen::Vector2d p = px[0] + a * (px[1] - px[0]) - Eigen::Vector2d(0.0, 0.5 * bar);
      sum += (*f.image)[static_cast<unsigned>(std::lround(p.y()))][static_cast<unsigned>(std::lround(p.x()))];
    }
    return sum / n;
  };
  const std::vector<double> near_first{0, 0, 1.5, 0, 1, 0, 10, 1.5, 0, 1};
  const std::vector<double> near_second{0, 10, 1.5, 0, 1, 0, 0, 1.5, 0, 1};
  const double dim = topBarGrey(near_first, {0.5, 1.0});
  const double bright = topBarGrey(near_second, {1.0, 0.5});
  EXPECT_GT(bright, 60.0);
  EXPECT_NEAR(dim / bright, 0.5, 0.015);
  EXPECT_NEAR(topBarGrey(near_first, {}), topBarGrey(near_second, {}), 1.0);
}

}  // namespace
}  // namespace tcmpc::sim
