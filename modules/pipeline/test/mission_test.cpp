#include "tcmpc/pipeline/mission.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace tcmpc::pipeline {
namespace {

constexpr double kTs = 0.1;

StepRecord frame(int k, bool servoing, double e_norm) {
  StepRecord r;
  r.frame = k;
  r.t = k * kTs;
  r.servoing = servoing;
  r.hover = !servoing;
  r.e_norm = e_norm;
  r.u = Eigen::Vector4d(0.1, 0.2, 0.3, 0.4);  // the controller's command
  return r;
}

MissionSettings settings() {
  MissionSettings s;
  s.threshold = 0.1;
  s.hold_s = 0.3;
  s.traverse_speed = 0.5;
  s.traverse_distance = 0.2;  // 4 frames at 0.5 m/s and 0.1 s
  return s;
}

TEST(Mission, AcquiresUntilTheControllerRunsThenServosWithItsCommand) {
  Mission m(settings(), features::MountKind::kForward, kTs);
  StepRecord r = frame(0, false, 0.0);
  m.update(r);
  EXPECT_EQ(r.phase, Phase::kAcquire);
  r = frame(1, true, 0.5);
  m.update(r);
  EXPECT_EQ(r.phase, Phase::kServo);
  EXPECT_EQ(r.u, Eigen::Vector4d(0.1, 0.2, 0.3, 0.4));  // untouched
  EXPECT_DOUBLE_EQ(*m.phaseStarts()[0], 0.0);
  EXPECT_DOUBLE_EQ(*m.phaseStarts()[1], 0.1);
  EXPECT_FALSE(m.phaseStarts()[2].has_value());
}

// |e| < threshold must hold for hold_s without a break; a hover frame or a large error
// restarts the count. Then the traverse flies forward for traverse_distance, then done.
TEST(Mission, TraversesAfterTheHoldAndIsDoneAfterTheDistance) {
  Mission m(settings(), features::MountKind::kForward, kTs);
  int k = 0;
  const auto step = [&](bool servoing, double e) {
    StepRecord r = frame(k++, servoing, e);
    m.update(r);
    return r;
  };
  step(true, 0.5);
  step(true, 0.05);
  step(true, 0.05);
  step(false, 0.0);  // a hover: the hold restarts
  step(true, 0.05);
  step(true, 0.2);  // above the threshold: restarts
  step(true, 0.05);
  step(true, 0.05);
  EXPECT_EQ(m.phase(), Phase::kServo);
  StepRecord r = step(true, 0.05);  // third consecutive frame below: 0.3 s held
  EXPECT_EQ(r.phase, Phase::kTraverse);
  EXPECT_EQ(r.u, Eigen::Vector4d(0.5, 0.0, 0.0, 0.0));
  EXPECT_FALSE(r.hover);
  int traverse_frames = 1;
  while ((r = step(true, 0.5)).phase == Phase::kTraverse) {
    EXPECT_EQ(r.u, Eigen::Vector4d(0.5, 0.0, 0.0, 0.0));  // the error no longer matters
    ++traverse_frames;
  }
  EXPECT_EQ(traverse_frames, 4);  // 0.2 m at 0.05 m per frame
  EXPECT_EQ(r.phase, Phase::kDone);
  EXPECT_TRUE(r.u.isZero());
  EXPECT_TRUE(r.hover);
  EXPECT_TRUE(m.done());
  EXPECT_NEAR(*m.phaseStarts()[3] - *m.phaseStarts()[2], 0.4, 1e-9);
}

TEST(Mission, DownwardCameraIsDoneAfterTheHoldWithoutTraverse) {
  Mission m(settings(), features::MountKind::kDownward, kTs);
  for (int k = 0; k < 3; ++k) {
    StepRecord r = frame(k, true, 0.01);
    m.update(r);
  }
  EXPECT_EQ(m.phase(), Phase::kDone);
  EXPECT_FALSE(m.phaseStarts()[2].has_value());
}

TEST(Mission, DisabledServosForEver) {
  MissionSettings s = settings();
  s.enabled = false;
  Mission m(s, features::MountKind::kForward, kTs);
  for (int k = 0; k < 50; ++k) {
    StepRecord r = frame(k, true, 0.0);
    m.update(r);
    EXPECT_EQ(r.phase, Phase::kServo);
    EXPECT_EQ(r.u, Eigen::Vector4d(0.1, 0.2, 0.3, 0.4));
  }
  EXPECT_FALSE(m.finished(100.0));
}

TEST(Mission, FinishedOnlyAfterHoveringDoneHoverSeconds) {
  MissionSettings s = settings();
  s.done_hover_s = 0.5;
  Mission m(s, features::MountKind::kDownward, kTs);
  int k = 0;
  for (; !m.done(); ++k) {
    StepRecord r = frame(k, true, 0.0);
    m.update(r);
  }
  const double done_at = *m.phaseStarts()[3];
  EXPECT_FALSE(m.finished(done_at + 0.4));
  EXPECT_TRUE(m.finished(done_at + 0.5));
}

// Search: with nothing in view, hover for search_after_s, then turn at search_yaw_rate in
// widening arcs about the start heading (+30 deg, then to -60, then to +90 deg, ...);
// the first frame the controller runs ends it and its command goes through untouched.
TEST(Mission, WithNothingInViewItSearchesInWideningArcsUntilTheControllerRuns) {
  MissionSettings ms = settings();
  ms.search_yaw_rate = 0.5;  // rad/s: 0.05 rad a frame at kTs
  ms.search_after_s = 0.2;
  Mission m(ms, features::MountKind::kForward, kTs);
  double yaw = 0.0, lowest = 0.0, highest = 0.0;
  int reversals = 0;
  double last_rate = 0.0;
  int k = 0;
  for (; k < 200; ++k) {
    StepRecord r = frame(k, false, 0.0);
    r.u.setZero();  // the pipeline's hover
    m.update(r);
    EXPECT_EQ(r.phase, Phase::kAcquire);
    if (k * kTs < 0.2 - 1e-9) {
      EXPECT_EQ(r.u, Eigen::Vector4d::Zero()) << "frame " << k;  // waits first
      continue;
    }
    EXPECT_FALSE(r.hover);
    EXPECT_EQ(r.u.head<3>(), Eigen::Vector3d::Zero());
    EXPECT_DOUBLE_EQ(std::abs(r.u[3]), 0.5);
    if (last_rate != 0.0 && r.u[3] != last_rate) ++reversals;
    last_rate = r.u[3];
    yaw += r.u[3] * kTs;
    lowest = std::min(lowest, yaw);
    highest = std::max(highest, yaw);
  }
  // 198 frames of 0.05 rad: the turn reverses at +30, -60, +90 and -120 deg (each within
  // one frame's turn past the arc) and is on its way to +150 deg.
  EXPECT_EQ(reversals, 4);
  EXPECT_NEAR(highest, 3 * kSearchArcStep, 0.05);
  EXPECT_NEAR(lowest, -4 * kSearchArcStep, 0.05);
  StepRecord found = frame(k, true, 0.5);
  m.update(found);
  EXPECT_EQ(found.phase, Phase::kServo);
  EXPECT_EQ(found.u, Eigen::Vector4d(0.1, 0.2, 0.3, 0.4));
}

// A target lost while servoing is searched for toward the side of the image where the last
// estimate had it: right (positive yaw rate) for a target right of centre, left for left.
TEST(Mission, ATargetLostWhileServoingIsSearchedTowardTheSideItWasLastEstimatedOn) {
  for (const double side : {1.0, -1.0}) {
    MissionSettings s = settings();
    s.search_yaw_rate = 0.4;
    s.search_when_lost = true;
    Mission m(s, features::MountKind::kForward, kTs);
    StepRecord r = frame(0, true, 0.5);
    r.q = Eigen::Vector4d(side * 0.3, 0.0, 1.0, 0.0);  // target centre at x = +-0.3
    m.update(r);
    ASSERT_EQ(r.phase, Phase::kServo);
    r = frame(1, false, 0.0);
    r.lost = true;  // the filter gave up: the pipeline's command is hover
    m.update(r);
    EXPECT_EQ(r.phase, Phase::kServo);
    EXPECT_FALSE(r.hover);
    EXPECT_DOUBLE_EQ(r.u[3], side * 0.4) << "side " << side;
    EXPECT_DOUBLE_EQ(r.u.head<3>().norm(), 0.0);
  }
}

TEST(Mission, WithoutASearchRateAcquiringHovers) {
  Mission m(settings(), features::MountKind::kForward, kTs);
  for (int k = 0; k < 50; ++k) {
    StepRecord r = frame(k, false, 0.0);
    r.u.setZero();
    m.update(r);
    EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
  }
}

}  // namespace
}  // namespace tcmpc::pipeline
