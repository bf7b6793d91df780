#include "tcmpc/sim/simulator.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tcmpc::sim {
namespace {

struct Scene {
  SimSettings sim{};
  features::TargetSettings target{};
  features::CameraIntrinsics k{};
  features::CameraMount mount = features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.1, 0, 0));
};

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

TEST(Simulator, MountThatDoesNotFitTheScenarioIsRejected) {
  Scene sc;
  sc.mount = features::makeMount(features::MountKind::kDownward, Eigen::Vector3d::Zero());
  EXPECT_THROW(Simulator(sc.sim, sc.target, sc.k, sc.mount, 1.0 / 30), std::invalid_argument);
}

}  // namespace
}  // namespace tcmpc::sim
