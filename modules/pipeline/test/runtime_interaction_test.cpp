// The interaction matrix the controller is given at run time, checked against finite
// differences of the true feature motion (docs/paper.md): corners are
// projected into pixels, go through the pipeline (normalisation, virtual camera, features,
// tag-plane estimate) and the L_u handed to the controller is compared with how q really
// moves when the body moves along each input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

#include "tcmpc/common/angles.h"
#include "tcmpc/common/geometry.h"
#include "tcmpc/features/target.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/testing/motion.h"

namespace tcmpc::pipeline {
namespace {

using tcmpc::testing::bodyMotion;
using tcmpc::testing::Iso;
using tcmpc::testing::makeIso;
constexpr double kDeg = common::kPi / 180.0;

/// Default run: forward camera on the default mount, default target, IBVS (the controller
/// does not matter: the test reads the L_u it was given), no filter.
PipelineSettings defaultSettings(features::PlaneKind plane) {
  PipelineSettings s;
  const features::TargetSettings target;
  s.mount = features::makeMount(features::MountKind::kForward, Eigen::Vector3d(0.1, 0.0, 0.0));
  s.desired = features::desiredFor(target, s.mount.kind);
  s.features.plane = plane;
  s.control.controller = control::ControllerKind::kIbvs;
  s.use_kf = false;
  return s;
}

/// A vertical gate tag at the world origin facing south (tag x = east, y = down, z =
/// north) and the body `dist` m south of it (camera centre), offsets east / down, yaw.
struct Gate {
  Iso w_T_tag{Iso::Identity()};
  Iso w_T_b{Iso::Identity()};
  Iso b_T_c{Iso::Identity()};

  Iso c_T_tag(const Iso& b0_T_b1 = Iso::Identity()) const {
    return (w_T_b * b0_T_b1 * b_T_c).inverse() * w_T_tag;
  }
};

Gate gate(const features::CameraMount& mount, double dist, double lat, double vert, double yaw,
          double roll = 0.0, double pitch = 0.0) {
  Gate g;
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitY();
  R.col(1) = Eigen::Vector3d::UnitZ();
  R.col(2) = Eigen::Vector3d::UnitX();
  g.w_T_tag = makeIso(R, Eigen::Vector3d::Zero());
  g.b_T_c = makeIso(mount.b_R_c, mount.b_t_c);
  // The camera centre at the same place whatever the attitude: a tilt is a pure rotation
  // of the camera, which the virtual camera undoes exactly.
  const Eigen::Vector3d cam(-dist, lat, vert);
  const Eigen::Matrix3d w_R_b = common::rotationFromRpy(roll, pitch, yaw);
  g.w_T_b = makeIso(w_R_b, cam - w_R_b * mount.b_t_c);
  return g;
}

Observation observe(const PipelineSettings& s, const Iso& c_T_tag, double roll, double pitch) {
  Observation o;
  o.detected = true;
  o.pixels = features::toPixels(
      features::projectTag(c_T_tag.linear(), c_T_tag.translation(), s.desired.tag_size),
      s.intrinsics);
  o.have_attitude = true;
  o.roll = roll;
  o.pitch = pitch;
  return o;
}

/// d q / d u by central differences of the true motion (level body), q from exact corners.
Eigen::Matrix4d finiteDifferences(const features::FeatureModel& fm, const Gate& g,
                                  double tag_size) {
  const double h = 1e-5;
  Eigen::Matrix4d fd;
  for (int j = 0; j < 4; ++j) {
    auto q = [&](double s) {
      const Iso T = g.c_T_tag(bodyMotion(Eigen::Vector4d::Unit(j), s));
      return fm.measure(features::projectTag(T.linear(), T.translation(), tag_size))->q;
    };
    Eigen::Vector4d dq = q(h) - q(-h);
    dq(3) = common::wrapAngle(dq(3));
    fd.col(j) = dq / (2.0 * h);
  }
  return fd;
}

/// Row error: max_j |L_ij - FD_ij| / max_j |FD_ij| (the largest entry of the true row).
Eigen::Vector4d rowErrors(const Eigen::Matrix4d& L, const Eigen::Matrix4d& fd) {
  Eigen::Vector4d e;
  for (int i = 0; i < 4; ++i)
    e(i) = (L.row(i) - fd.row(i)).cwiseAbs().maxCoeff() / fd.row(i).cwiseAbs().maxCoeff();
  return e;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct RowStats {
  std::array<double, 4> median{}, max{};
  int parallel_frames{0};
};

/// Runtime L_u over the gate grid (0.7-3 m, +-0.4 m lateral, +-0.3 m vertical, yaw up to
/// 30 deg: 180 poses) with the given plane model, against finite differences.
RowStats runtimeErrors(features::PlaneKind kind) {
  const PipelineSettings s = defaultSettings(kind);
  std::array<std::vector<double>, 4> err;
  RowStats out;
  for (double dist : {0.7, 1.2, 2.0, 3.0})
    for (double lat : {-0.4, 0.0, 0.4})
      for (double vert : {-0.3, 0.0, 0.3})
        for (double yaw : {-30.0, -15.0, 0.0, 15.0, 30.0}) {
          Pipeline p(s);
          const Gate g = gate(s.mount, dist, lat, vert, yaw * kDeg);
          const StepRecord r = p.step(observe(s, g.c_T_tag(), 0.0, 0.0));
          EXPECT_TRUE(r.servoing && !r.hover) << "dist " << dist << " yaw " << yaw;
          if (r.plane == features::PlaneSource::kParallel) ++out.parallel_frames;
          const Eigen::Vector4d e = rowErrors(
              p.lastInteraction(), finiteDifferences(p.featureModel(), g, s.desired.tag_size));
          for (int i = 0; i < 4; ++i) err[i].push_back(e(i));
        }
  for (int i = 0; i < 4; ++i) {
    out.median[i] = median(err[i]);
    out.max[i] = *std::max_element(err[i].begin(), err[i].end());
  }
  return out;
}

void print(const char* name, const RowStats& st) {
  std::printf(
      "runtime L_u vs FD, %-26s median x_n %.3g%% y_n %.3g%% a_n %.3g%% theta %.3g%% | "
      "max x_n %.3g%% y_n %.3g%% a_n %.3g%% theta %.3g%% | parallel frames %d/180\n",
      name, 100 * st.median[0], 100 * st.median[1], 100 * st.median[2], 100 * st.median[3],
      100 * st.max[0], 100 * st.max[1], 100 * st.max[2], 100 * st.max[3], st.parallel_frames);
}

TEST(RuntimeInteraction, MatchesFiniteDifferencesOverTheGateGridOnTheEstimatedPlane) {
  // GIVEN the default forward camera and a grid of gate poses, WHEN the pipeline forms L_u
  // from the projected corners, THEN every row matches the true feature motion (median
  // <= 2 %, max <= 10 %); the parallel-plane model it replaces does not.
  const RowStats before = runtimeErrors(features::PlaneKind::kParallel);
  const RowStats after = runtimeErrors(features::PlaneKind::kEstimated);
  print("before (parallel plane):", before);
  print("after (estimated plane):", after);
  EXPECT_EQ(after.parallel_frames, 0);  // no fallback anywhere on this grid
  for (int i = 0; i < 4; ++i) {
    EXPECT_LE(after.median[i], 0.02) << "row " << i;
    EXPECT_LE(after.max[i], 0.10) << "row " << i;
  }
  // The grid does exercise the problem: the parallel plane fails it.
  EXPECT_GT(*std::max_element(before.max.begin(), before.max.end()), 0.10);
}

TEST(RuntimeInteraction, TheTagPlaneIsTakenInTheVirtualCamera) {
  // GIVEN the same camera centre and yaw with and without roll and pitch, WHEN the
  // pipeline levels the tilted view, THEN it gives the L_u of the level view (the plane is
  // estimated in the virtual camera, the frame of q) except for the lever arm: the body
  // origin sits elsewhere, L_R_b b_t_c from the camera instead of b_t_c, so a yaw rate
  // moves the camera by wz z x (L_R_b b_t_c - b_t_c) more, through L_u's velocity columns.
  const PipelineSettings s = defaultSettings(features::PlaneKind::kEstimated);
  for (double yaw : {-25.0, 10.0})
    for (double tilt : {-0.25, 0.2}) {
      const double roll = tilt, pitch = -0.6 * tilt;
      Pipeline level(s), tilted(s);
      const Gate g0 = gate(s.mount, 1.5, 0.3, -0.2, yaw * kDeg);
      const Gate g1 = gate(s.mount, 1.5, 0.3, -0.2, yaw * kDeg, roll, pitch);
      const StepRecord r0 = level.step(observe(s, g0.c_T_tag(), 0.0, 0.0));
      const StepRecord r1 = tilted.step(observe(s, g1.c_T_tag(), roll, pitch));
      ASSERT_EQ(r0.plane, features::PlaneSource::kTag);
      ASSERT_EQ(r1.plane, features::PlaneSource::kTag);
      EXPECT_LT((r0.q - r1.q).cwiseAbs().maxCoeff(), 1e-9);
      const Eigen::Vector3d arm =
          common::rotationFromRpy(roll, pitch, 0.0) * s.mount.b_t_c - s.mount.b_t_c;
      Eigen::Matrix4d want = level.lastInteraction();
      want.col(3) += want.leftCols<3>() * Eigen::Vector3d::UnitZ().cross(arm);
      EXPECT_GT(arm.norm(), 0.005);  // the arm moves: the two matrices differ in column 3
      EXPECT_LT((want - tilted.lastInteraction()).cwiseAbs().maxCoeff(), 1e-6)
          << "yaw " << yaw << " tilt " << tilt << "\nwant\n"
          << want << "\ntilted\n"
          << tilted.lastInteraction();
    }
}

TEST(RuntimeInteraction, WhileCoastingTheFilterUsesThePlaneHeldFromTheLastMeasurement) {
  PipelineSettings s = defaultSettings(features::PlaneKind::kEstimated);
  s.use_kf = true;
  Pipeline p(s);
  const Gate g = gate(s.mount, 1.6, -0.2, 0.1, 20.0 * kDeg);
  const Iso T = g.c_T_tag();
  const Observation o = observe(s, T, 0.0, 0.0);
  for (int k = 0; k < 5; ++k) p.step(o);
  const features::Plane truth = features::planeOfTag(T.linear(), T.translation());
  ASSERT_EQ(p.heldPlane().source, features::PlaneSource::kTag);
  EXPECT_NEAR(p.heldPlane().plane.A, truth.A, 1e-9);
  EXPECT_NEAR(p.heldPlane().plane.B, truth.B, 1e-9);
  EXPECT_NEAR(p.heldPlane().plane.C, truth.C, 1e-9);
  Observation gone;
  gone.t = 0.2;
  const StepRecord r = p.step(gone);
  ASSERT_TRUE(r.predicted && r.servoing && !r.hover);
  EXPECT_EQ(r.plane, features::PlaneSource::kTag);
  features::Measurement est;
  est.q = r.q;
  est.shape = p.featureModel().measure(features::toNormalized(o.pixels, s.intrinsics))->shape;
  const features::Interaction L = p.featureModel().inputInteraction(est, truth);
  ASSERT_TRUE(L.ok());
  EXPECT_LT((p.lastInteraction() - L.L_u).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(RuntimeInteraction, ASmallTagFallsBackToTheParallelPlaneAndSaysSo) {
  // 0.3 m at 12 m is 15 px across, below features.plane_min_side_px = 30.
  const PipelineSettings s = defaultSettings(features::PlaneKind::kEstimated);
  Pipeline p(s);
  const Gate g = gate(s.mount, 12.0, 0.0, 0.0, 10.0 * kDeg);
  const StepRecord r = p.step(observe(s, g.c_T_tag(), 0.0, 0.0));
  ASSERT_TRUE(r.servoing);
  EXPECT_EQ(r.plane, features::PlaneSource::kParallel);
  EXPECT_EQ(p.heldPlane().check, features::PlaneCheck::kTooSmall);
  const auto m = p.featureModel().measure(
      features::toNormalized(observe(s, g.c_T_tag(), 0.0, 0.0).pixels, s.intrinsics));
  ASSERT_TRUE(m.has_value());
  EXPECT_LT((p.lastInteraction() - p.featureModel().inputInteraction(*m).L_u).norm(), 1e-12);
  // A hover (no detection, no filter) has no L: the plane column is empty.
  EXPECT_EQ(p.step(Observation{}).plane, features::PlaneSource::kNone);
}

}  // namespace
}  // namespace tcmpc::pipeline
