#include <gtest/gtest.h>

#include "tcmpc/sim/simulator.h"

namespace tcmpc::sim {
namespace {

constexpr double kTs = 1.0 / 30.0;

// Hovering in front of the tag (zero command) so that every frame would be detected.
struct Flight {
  std::vector<SimFrame> frames;
};

Flight hover(const LossSettings& loss, int frames, int seed = 1) {
  SimSettings s;
  s.camera_mode = CameraMode::kGeometric;
  s.loss = loss;
  s.seed = seed;
  s.start_yaw_deg = 0.0;
  s.start_offset = {2.0, 0.0, 0.0};
  Simulator sim(s, features::TargetSettings{}, features::CameraIntrinsics{},
                features::makeMount(features::MountKind::kForward, Eigen::Vector3d::Zero()), kTs);
  Flight r;
  for (int k = 0; k < frames; ++k) {
    r.frames.push_back(sim.capture());
    sim.apply(Eigen::Vector4d::Zero(), kTs);
  }
  return r;
}

TEST(Loss, GilbertElliottLosesTheConfiguredFractionInBoundedBursts) {
  LossSettings l;
  l.dropout_rate = 0.3;
  l.mean_burst = 0.2;
  l.max_burst = 0.5;
  const Flight r = hover(l, 30000);
  int lost = 0, run = 0, longest = 0, bursts = 0;
  for (const auto& f : r.frames) {
    ASSERT_TRUE(f.truth.tag_in_fov);
    if (!f.detected) {
      ++lost;
      if (run == 0) ++bursts;
      longest = std::max(longest, ++run);
    } else {
      run = 0;
    }
  }
  const double fraction = static_cast<double>(lost) / r.frames.size();
  // Capping bursts at max_burst shortens them a little, so the fraction sits below 0.3.
  EXPECT_GT(fraction, 0.2);
  EXPECT_LT(fraction, 0.32);
  EXPECT_LE(longest * kTs, l.max_burst + 1e-9);
  const double mean_burst = static_cast<double>(lost) / bursts * kTs;
  EXPECT_GT(mean_burst, 0.1);
  EXPECT_LT(mean_burst, 0.25);
}

TEST(Loss, OcclusionWindowsHideTheTagExactlyThen) {
  LossSettings l;
  l.occlusions = {1.0, 1.5};
  const Flight r = hover(l, 90);
  for (const auto& f : r.frames) {
    const bool inside = f.t >= 1.0 && f.t < 1.5;
    EXPECT_EQ(f.detected, !inside) << "t = " << f.t;
  }
}

// Occlusions are pairs [t0, t1): with two windows the gap between them (from the end of
// the first to the start of the second) is seen, as is everything outside both.
TEST(Loss, TwoOcclusionWindowsHideOnlyTheirOwnIntervals) {
  LossSettings l;
  l.occlusions = {0.5, 0.8, 1.5, 2.0};
  const Flight r = hover(l, 90);
  int hidden = 0, between = 0;
  for (const auto& f : r.frames) {
    const bool inside = (f.t >= 0.5 && f.t < 0.8) || (f.t >= 1.5 && f.t < 2.0);
    EXPECT_EQ(f.detected, !inside) << "t = " << f.t;
    hidden += inside;
    between += f.t >= 0.8 + 1e-6 && f.t < 1.5 - 1e-6;
  }
  EXPECT_GT(hidden, 20);
  EXPECT_GT(between, 15);  // the gap between the windows was flown through
}

TEST(Loss, OutliersDisplaceOneCornerByTheConfiguredDistance) {
  LossSettings none, some;
  some.outlier_rate = 0.2;
  some.outlier_px = 40.0;
  const Flight clean = hover(none, 300), dirty = hover(some, 300);
  int outliers = 0;
  for (size_t k = 0; k < clean.frames.size(); ++k) {
    int moved = 0;
    for (int c = 0; c < 4; ++c) {
      const double d = (dirty.frames[k].pixels[c] - clean.frames[k].pixels[c]).norm();
      if (d > 1e-9) {
        ++moved;
        EXPECT_NEAR(d, 40.0, 1e-9);
      }
    }
    EXPECT_EQ(moved, dirty.frames[k].outlier ? 1 : 0);
    outliers += dirty.frames[k].outlier;
  }
  EXPECT_GT(outliers, 30);
  EXPECT_LT(outliers, 90);
}

TEST(Loss, LossDoesNotShiftThePixelNoiseStream) {
  LossSettings l;
  l.dropout_rate = 0.5;
  const Flight a = hover(LossSettings{}, 200), b = hover(l, 200);
  for (size_t k = 0; k < a.frames.size(); ++k)
    EXPECT_EQ(a.frames[k].pixels[2], b.frames[k].pixels[2]);
}

}  // namespace
}  // namespace tcmpc::sim
