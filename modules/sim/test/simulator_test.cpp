#include "tcmpc/sim/simulator.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace tcmpc::sim {
namespace {

SimSettings geometric() {
  SimSettings s;
  s.camera_mode = CameraMode::kGeometric;
  return s;
}

struct Scene {
  SimSettings sim = geometric();
  features::TargetSettings target{};
  features::CameraIntrinsics k{};
  features::CameraMount mount =
      features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.1, 0, 0));
};

// Independent pinhole projection of the gate tag for a body pose (p, roll, pitch, yaw):
// world NED, body FRD, Z-Y-X Euler angles; the camera sits at p + w_R_b b_t_c with axes
// w_R_b b_R_c. Gate tag: centre (0, 0, -tag_height), corners i at east/down offsets
// (+-h, +-h) in tag order (0 top-left, 1 top-right, 2 bottom-right, 3 bottom-left, seen
// from the approaching drone, i.e. looking north).
features::Corners projectGateTag(const Truth& t, const Scene& sc) {
  const Eigen::Matrix3d w_R_b = (Eigen::AngleAxisd(t.yaw, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(t.pitch, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(t.roll, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  const Eigen::Vector3d w_p_c = t.p + w_R_b * sc.mount.b_t_c;
  const Eigen::Matrix3d w_R_c = w_R_b * sc.mount.b_R_c;
  const double h = 0.5 * sc.target.tag_size;
  const double east_down[4][2] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};
  features::Corners out = features::zeroCorners();
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d w_P(0.0, east_down[i][0], -sc.sim.tag_height + east_down[i][1]);
    const Eigen::Vector3d c_P = w_R_c.transpose() * (w_P - w_p_c);
    out[i] = c_P.head<2>() / c_P.z();
  }
  return out;
}

double largestCornerDifference(const features::Corners& a, const features::Corners& b) {
  double d = 0.0;
  for (int i = 0; i < 4; ++i) d = std::max(d, (a[i] - b[i]).cwiseAbs().maxCoeff());
  return d;
}

TEST(Simulator, DefaultStartSeesTheTag) {
  Scene sc;
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  const SimFrame f = s.capture();
  EXPECT_TRUE(f.detected);
  EXPECT_TRUE(f.truth.tag_in_fov);
}

TEST(Simulator, AtTheDesiredPoseTheFeaturesEqualQStar) {
  Scene sc;
  sc.sim.pixel_noise = 0.0;
  // Body placed so that the camera (0.1 m ahead of the body) is 1 m in front of the tag.
  sc.sim.start_offset = {sc.target.desired_distance + 0.1, 0.0, 0.0};
  sc.sim.start_yaw_deg = 0.0;
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  const SimFrame f = s.capture();
  ASSERT_TRUE(f.detected);
  features::FeatureModel model(features::FeatureSettings{}, sc.mount, s.desired());
  const auto m = model.measure(features::toNormalized(f.pixels, sc.k));
  ASSERT_TRUE(m.has_value());
  EXPECT_LT(model.error(m->q).norm(), 1e-9);
}

TEST(Simulator, SameSeedSameFramesDifferentSeedDifferentNoise) {
  Scene sc;
  Simulator a(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30),
      b(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  sc.sim.seed = 2;
  Simulator c(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  for (int i = 0; i < 5; ++i) {
    const SimFrame fa = a.capture(), fb = b.capture(), fc = c.capture();
    for (int j = 0; j < 4; ++j) {
      EXPECT_EQ(fa.pixels[j], fb.pixels[j]);
      EXPECT_NE(fa.pixels[j], fc.pixels[j]);
    }
    const Eigen::Vector4d u(0.2, 0.1, 0.0, 0.05);
    a.apply(u, 1.0 / 30);
    b.apply(u, 1.0 / 30);
    c.apply(u, 1.0 / 30);
  }
}

TEST(Simulator, ATagTooSmallInTheImageIsNotDetected) {
  Scene sc;
  sc.target.tag_size = 0.02;  // 0.02 m at 2.5 m: about 5 px
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  const SimFrame f = s.capture();
  EXPECT_TRUE(f.truth.tag_in_fov);
  EXPECT_FALSE(f.detected);
}

// min_tag_px bounds every edge of the tag image (0-1, 1-2, 2-3 and 3-0). GIVEN poses in
// which each vertical edge in turn is the shortest (yawed left or right, the far edge
// shrinks), WHEN min_tag_px sits just above that edge's length (but below every other
// edge), THEN the tag is not detected; just below it, it is.
TEST(Simulator, EveryTagEdgeCountsTowardsMinTagPx) {
  bool shortest_seen[4] = {false, false, false, false};
  for (const double yaw_deg : {-6.0, 6.0}) {
    Scene sc;
    sc.sim.pixel_noise = 0.0;
    sc.sim.start_offset = {1.5, 0.0, 0.0};
    sc.sim.start_yaw_deg = yaw_deg;
    sc.sim.min_tag_px = 0.0;
    const SimFrame probe = Simulator(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30).capture();
    ASSERT_TRUE(probe.detected) << "yaw " << yaw_deg;
    const features::Corners px = features::toPixels(probe.truth.corners, sc.k);
    double edge[4];
    for (int i = 0; i < 4; ++i) edge[i] = (px[(i + 1) % 4] - px[i]).norm();
    const int shortest = static_cast<int>(std::min_element(edge, edge + 4) - edge);
    double second = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 4; ++i)
      if (i != shortest) second = std::min(second, edge[i]);
    ASSERT_GT(second - edge[shortest], 1.0) << "yaw " << yaw_deg << ": no clear shortest edge";
    shortest_seen[shortest] = true;
    sc.sim.min_tag_px = edge[shortest] + 0.25 * (second - edge[shortest]);
    EXPECT_FALSE(Simulator(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30).capture().detected)
        << "yaw " << yaw_deg << ", edge " << shortest << " of " << edge[shortest] << " px";
    sc.sim.min_tag_px = edge[shortest] - 0.5;
    EXPECT_TRUE(Simulator(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30).capture().detected)
        << "yaw " << yaw_deg;
  }
  EXPECT_TRUE(shortest_seen[1]);  // right edge 1-2
  EXPECT_TRUE(shortest_seen[3]);  // left edge 3-0
}

TEST(Simulator, TagBehindTheCameraIsNotDetected) {
  Scene sc;
  sc.sim.start_yaw_deg = 180.0;
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  const SimFrame f = s.capture();
  EXPECT_FALSE(f.detected);
  EXPECT_FALSE(f.truth.tag_in_fov);
}

TEST(Simulator, LandingScenarioSeesTheGroundTagWithTheDownwardCamera) {
  Scene sc;
  sc.sim.scenario = Scenario::kLanding;
  sc.sim.start_offset = {0.3, -0.2, 2.0};
  sc.sim.start_yaw_deg = 15.0;
  sc.mount = features::makeMount(features::MountKind::kDownward, Eigen::Vector3d::Zero());
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  EXPECT_TRUE(s.capture().detected);
}

// GIVEN a level body yawed away from the tag and a camera mounted well off the body
// origin (forward, right and up), WHEN capturing, THEN the corners are those seen from
// the lever arm rotated with the body (p + w_R_b b_t_c), not from p + b_t_c.
TEST(Simulator, GivenAYawedBodyThenTheCameraSitsOnTheLeverArmRotatedWithTheBody) {
  Scene sc;
  sc.mount = features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.3, 0.2, -0.1));
  sc.sim.start_yaw_deg = -25.0;
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  const SimFrame f = s.capture();
  ASSERT_TRUE(f.truth.corners_valid);
  ASSERT_EQ(f.truth.roll, 0.0);
  ASSERT_EQ(f.truth.pitch, 0.0);
  EXPECT_LT(largestCornerDifference(f.truth.corners, projectGateTag(f.truth, sc)), 1e-12);
  // The lever arm is long enough to matter: a camera at p + b_t_c (the offset that the
  // yaw rotates onto b_t_c) sees the corners elsewhere.
  Scene unrotated = sc;
  unrotated.mount.b_t_c =
      Eigen::AngleAxisd(-f.truth.yaw, Eigen::Vector3d::UnitZ()) * sc.mount.b_t_c;
  EXPECT_GT(largestCornerDifference(projectGateTag(f.truth, unrotated), f.truth.corners), 1e-3);
}

// GIVEN a body accelerating forward and sideways (so it pitches and rolls), WHEN
// capturing, THEN the corners are the projection through the full roll-pitch-yaw
// attitude of the body, i.e. the camera tilts with it.
TEST(Simulator, GivenATiltedBodyThenTheCameraRollsAndPitchesWithIt) {
  Scene sc;
  sc.sim.start_yaw_deg = -10.0;
  Simulator s(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30);
  s.apply(Eigen::Vector4d(1.0, -1.0, 0.0, 0.2), 0.3);
  const SimFrame f = s.capture();
  ASSERT_TRUE(f.truth.corners_valid);
  ASSERT_GT(std::abs(f.truth.roll), 0.05);  // about 3 degrees or more of each
  ASSERT_GT(std::abs(f.truth.pitch), 0.05);
  EXPECT_EQ(f.roll, f.truth.roll);  // the IMU attitude handed to the pipeline
  EXPECT_EQ(f.pitch, f.truth.pitch);
  EXPECT_LT(largestCornerDifference(f.truth.corners, projectGateTag(f.truth, sc)), 1e-12);
  // The tilt is large enough to matter: a yaw-only camera would see other corners.
  Truth level = f.truth;
  level.roll = level.pitch = 0.0;
  EXPECT_GT(largestCornerDifference(projectGateTag(level, sc), f.truth.corners), 1e-2);
}

TEST(Simulator, MountThatDoesNotFitTheScenarioIsRejected) {
  Scene sc;
  sc.mount = features::makeMount(features::MountKind::kDownward, Eigen::Vector3d::Zero());
  EXPECT_THROW(Simulator(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30), std::invalid_argument);
}

}  // namespace
}  // namespace tcmpc::sim
