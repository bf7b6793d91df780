#include "tcmpc/features/features.h"

#include <gtest/gtest.h>
#include <visp3/core/vpMomentAreaNormalized.h>
#include <visp3/core/vpMomentCentered.h>
#include <visp3/core/vpMomentDatabase.h>
#include <visp3/core/vpMomentGravityCenter.h>
#include <visp3/core/vpMomentGravityCenterNormalized.h>
#include <visp3/core/vpMomentObject.h>
#include <visp3/core/vpPixelMeterConversion.h>
#include <visp3/core/vpPoint.h>
#include <visp3/visual_features/vpFeatureMomentAreaNormalized.h>
#include <visp3/visual_features/vpFeatureMomentGravityCenterNormalized.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <vector>

#include "tcmpc/common/angles.h"
#include "tcmpc/testing/motion.h"

namespace tcmpc::features {
namespace {

using common::kPi;
constexpr double kTagSize = 0.25;  // m
double deg(double d) { return d * kPi / 180.0; }

using tcmpc::testing::bodyMotion;
using tcmpc::testing::Iso;
using tcmpc::testing::makeIso;

/// A world (NED) with a tag, a body pose and a camera mount.
struct Scene {
  CameraMount mount;
  Iso w_T_tag;
  Iso w_T_b;

  Iso b_T_c() const { return makeIso(mount.b_R_c, mount.b_t_c); }
  Iso c_T_tag() const { return (w_T_b * b_T_c()).inverse() * w_T_tag; }
  /// The tag seen after the body moved by b0_T_b1.
  Iso c_T_tagAfter(const Iso& b0_T_b1) const {
    return (w_T_b * b0_T_b1 * b_T_c()).inverse() * w_T_tag;
  }
};

/// Forward camera, tag upright on a vertical gate at the origin facing the drone
/// (tag x = east, y = down, z = north); body `dist` m south of it, offsets east/down.
Scene forwardScene(double dist, double lateral, double vertical, double yaw,
                   const Eigen::Vector3d& offset = Eigen::Vector3d(0.12, 0.0, 0.05)) {
  Scene s;
  s.mount = makeMount(MountKind::kForward, offset);
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitY();
  R.col(1) = Eigen::Vector3d::UnitZ();
  R.col(2) = Eigen::Vector3d::UnitX();
  s.w_T_tag = makeIso(R, Eigen::Vector3d::Zero());
  s.w_T_b = makeIso(common::rotationFromRpy(0.0, 0.0, yaw),
                    Eigen::Vector3d(-dist - offset.x(), lateral, vertical));
  return s;
}

/// Downward camera over a tag on the ground (tag x = east, y = south, z = down).
Scene downwardScene(double height, double north, double east, double yaw,
                    const Eigen::Vector3d& offset = Eigen::Vector3d(0.05, 0.0, 0.08)) {
  Scene s;
  s.mount = makeMount(MountKind::kDownward, offset);
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitY();
  R.col(1) = -Eigen::Vector3d::UnitX();
  R.col(2) = Eigen::Vector3d::UnitZ();
  s.w_T_tag = makeIso(R, Eigen::Vector3d::Zero());
  s.w_T_b = makeIso(common::rotationFromRpy(0.0, 0.0, yaw),
                    Eigen::Vector3d(north, east, -height - offset.z()));
  return s;
}

FeatureModel modelFor(const CameraMount& mount, ModelKind model = ModelKind::kVisp) {
  FeatureSettings fs;
  fs.model = model;
  const Desired d = FeatureModel::makeDesired(Eigen::Matrix3d::Identity(),
                                              Eigen::Vector3d(0.0, 0.0, 1.5), kTagSize, mount.kind);
  return FeatureModel(fs, mount, d);
}

Eigen::Vector4d qOf(const FeatureModel& fm, const Iso& c_T_tag) {
  const auto m = fm.measure(projectTag(c_T_tag.linear(), c_T_tag.translation(), kTagSize));
  EXPECT_TRUE(m.has_value());
  return m ? m->q : Eigen::Vector4d::Constant(std::nan(""));
}

/// Worst |FD - L_u| / max|row of L_u| over the four inputs, for one scene.
double worstFdRatio(const Scene& s) {
  const FeatureModel fm = modelFor(s.mount);
  const Iso cTt = s.c_T_tag();
  const auto m = fm.measure(projectTag(cTt.linear(), cTt.translation(), kTagSize));
  EXPECT_TRUE(m.has_value());
  if (!m) return 1e9;
  const Eigen::Matrix4d L =
      fm.inputInteraction(*m, planeOfTag(cTt.linear(), cTt.translation())).L_u;
  const double h = 1e-5;
  Eigen::Matrix4d fd;
  for (int j = 0; j < 4; ++j) {
    const Eigen::Vector4d u = Eigen::Vector4d::Unit(j);
    const Eigen::Vector4d qp = qOf(fm, s.c_T_tagAfter(bodyMotion(u, h)));
    const Eigen::Vector4d qm = qOf(fm, s.c_T_tagAfter(bodyMotion(u, -h)));
    Eigen::Vector4d dq = qp - qm;
    dq(3) = common::wrapAngle(dq(3));
    fd.col(j) = dq / (2.0 * h);
  }
  double worst = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double scale = L.row(i).cwiseAbs().maxCoeff();
    EXPECT_GT(scale, 1e-6) << "row " << i << " of L_u vanishes";
    const double r = (fd.row(i) - L.row(i)).cwiseAbs().maxCoeff() / scale;
    EXPECT_LT(r, 0.05) << "row " << i << "\nL_u =\n" << L << "\nFD =\n" << fd;
    worst = std::max(worst, r);
  }
  return worst;
}

TEST(Features, InputInteractionMatchesFiniteDifferencesForwardCamera) {
  // GIVEN a forward camera in front of a vertical tag over a grid of poses, WHEN the
  // body moves along each input, THEN q changes as L_u (with the plane of the pose) says.
  double worst = 0.0;
  int poses = 0;
  for (double dist : {0.7, 1.2, 2.0, 3.0})
    for (double lat : {-0.4, 0.0, 0.4})
      for (double vert : {-0.3, 0.0, 0.3})
        for (double yaw : {-30.0, -15.0, 0.0, 15.0, 30.0}) {
          SCOPED_TRACE(::testing::Message()
                       << "dist " << dist << " lat " << lat << " vert " << vert << " yaw " << yaw);
          worst = std::max(worst, worstFdRatio(forwardScene(dist, lat, vert, deg(yaw))));
          ++poses;
        }
  std::cout << "forward: worst |FD - L_u| / row max = " << worst << " over " << poses << " poses\n";
  EXPECT_LT(worst, 0.05);
}

TEST(Features, InputInteractionMatchesFiniteDifferencesDownwardCamera) {
  double worst = 0.0;
  int poses = 0;
  for (double h : {0.7, 1.5, 3.0})
    for (double north : {-0.4, 0.0, 0.4})
      for (double east : {-0.4, 0.0, 0.4})
        for (double yaw : {-30.0, 0.0, 30.0}) {
          SCOPED_TRACE(::testing::Message() << "height " << h << " north " << north << " east "
                                            << east << " yaw " << yaw);
          worst = std::max(worst, worstFdRatio(downwardScene(h, north, east, deg(yaw))));
          ++poses;
        }
  std::cout << "downward: worst |FD - L_u| / row max = " << worst << " over " << poses
            << " poses\n";
  EXPECT_LT(worst, 0.05);
}

// Worst |FD - L_u| / max|row| of the levelled virtual camera on a tilted vehicle: the level
// body (yaw only) of `s` moves along each input; the camera centre is L_R_b b_t_c from it
// (L_R_b = Ry(pitch) Rx(roll)), the virtual camera's axes the mount's in the level body.
// L_u from inputInteraction with the tilt (levelled lever arm) or without (body offset).
double worstLevelledFdRatio(const Scene& s, double roll, double pitch, bool levelled) {
  const FeatureModel fm = modelFor(s.mount);
  const Iso L_T_vc = makeIso(s.mount.b_R_c, common::rotationFromRpy(roll, pitch, 0.0) * s.mount.b_t_c);
  const auto cTt = [&](const Iso& motion) { return (s.w_T_b * motion * L_T_vc).inverse() * s.w_T_tag; };
  const Iso c0 = cTt(Iso::Identity());
  const auto m = fm.measure(projectTag(c0.linear(), c0.translation(), kTagSize));
  EXPECT_TRUE(m.has_value());
  if (!m) return 1e9;
  const Plane plane = planeOfTag(c0.linear(), c0.translation());
  const Eigen::Matrix4d L = levelled ? fm.inputInteraction(*m, plane, roll, pitch).L_u
                                     : fm.inputInteraction(*m, plane).L_u;
  const double h = 1e-6;
  double worst = 0.0;
  for (int j = 0; j < 4; ++j) {
    const Eigen::Vector4d u = Eigen::Vector4d::Unit(j);
    Eigen::Vector4d dq = qOf(fm, cTt(bodyMotion(u, h))) - qOf(fm, cTt(bodyMotion(u, -h)));
    dq(3) = common::wrapAngle(dq(3));
    const Eigen::Vector4d fd = dq / (2.0 * h);
    for (int i = 0; i < 4; ++i)
      worst = std::max(worst, std::abs(fd[i] - L(i, j)) / L.row(i).cwiseAbs().maxCoeff());
  }
  return worst;
}

// GIVEN a forward camera 0.12 m ahead of and 0.05 m below the body origin, on a vehicle
// rolled and pitched by up to 15 deg, WHEN the level body moves along each input, THEN the
// levelled virtual camera's q changes as L_u with the levelled lever arm says, to
// finite-difference precision; with the body-frame lever arm it does not (0.1 % or more).
TEST(Features, LevelledLeverArmMatchesFiniteDifferencesOfTheVirtualCameraAtAnyTilt) {
  double worst_levelled = 0.0, worst_body = 0.0;
  for (double dist : {0.8, 1.5, 2.5})
    for (double lat : {-0.3, 0.3})
      for (double yaw : {-20.0, 10.0})
        for (const auto& [roll, pitch] : {std::pair{0.0, 15.0}, {10.0, -15.0}, {-15.0, 5.0}}) {
          const Scene s = forwardScene(dist, lat, 0.2, deg(yaw));
          worst_levelled = std::max(worst_levelled, worstLevelledFdRatio(s, deg(roll), deg(pitch), true));
          worst_body = std::max(worst_body, worstLevelledFdRatio(s, deg(roll), deg(pitch), false));
        }
  std::cout << "levelled lever arm: worst |FD - L_u| / row max = " << worst_levelled
            << "; body-frame lever arm: " << worst_body << "\n";
  EXPECT_LT(worst_levelled, 1e-5);
  EXPECT_GT(worst_body, 1e-3);
}

// GIVEN a forward camera on a vehicle tilted by up to 15 deg looking at a tag yawed by up
// to 20 deg, WHEN the level body moves along each input, THEN every corner of the levelled
// virtual camera moves as cornerInteraction's L_u says (finite differences, 1e-5 of the
// row); and WHEN the body tilts by a small roll or pitch, THEN the real camera sees the
// level corners moved as its tilt rows say (levelCorners inverted, 1e-4 rad steps).
TEST(Features, CornerInteractionMatchesFiniteDifferencesOfBodyMotionAndTilt) {
  double worst_u = 0.0, worst_tilt = 0.0;
  for (double dist : {0.8, 2.5})
    for (double lat : {-0.3, 0.3})
      for (double yaw : {-20.0, 10.0})
        for (const auto& [roll, pitch] : {std::pair{0.0, 0.0}, {10.0, -15.0}, {-15.0, 5.0}}) {
          const Scene s = forwardScene(dist, lat, 0.2, deg(yaw));
          const Iso L_T_vc = makeIso(s.mount.b_R_c, common::rotationFromRpy(deg(roll), deg(pitch),
                                                                            0.0) * s.mount.b_t_c);
          const auto cTt = [&](const Iso& motion) {
            return (s.w_T_b * motion * L_T_vc).inverse() * s.w_T_tag;
          };
          const auto corners = [&](const Iso& c) {
            return projectTag(c.linear(), c.translation(), kTagSize);
          };
          const Iso c0 = cTt(Iso::Identity());
          const Corners level = corners(c0);
          const auto ci = cornerInteraction(level, planeOfTag(c0.linear(), c0.translation()),
                                            s.mount, deg(roll), deg(pitch));
          ASSERT_TRUE(ci.has_value());
          const double h = 1e-6;
          for (int j = 0; j < 4; ++j) {
            const Eigen::Vector4d u = Eigen::Vector4d::Unit(j);
            const Corners a = corners(cTt(bodyMotion(u, h))), b = corners(cTt(bodyMotion(u, -h)));
            for (int i = 0; i < 4; ++i)
              for (int c = 0; c < 2; ++c) {
                const double fd = (a[i][c] - b[i][c]) / (2.0 * h);
                const int row = 2 * i + c;
                worst_u = std::max(worst_u, std::abs(fd - ci->L_u(row, j)) /
                                                ci->L_u.row(row).cwiseAbs().maxCoeff());
              }
          }
          // The real camera at a small tilt t sees what levelCorners(., t) maps to `level`.
          const double dt = 1e-4;
          for (int k = 0; k < 2; ++k) {
            const auto realAt = [&](double t) {
              // Invert levelCorners by fixed-point iteration (a pure rotation: converges fast).
              Corners r = level;
              for (int it = 0; it < 20; ++it) {
                const Corners l = levelCorners(r, k == 0 ? t : 0.0, k == 1 ? t : 0.0, s.mount);
                for (int i = 0; i < 4; ++i) r[i] -= l[i] - level[i];
              }
              return r;
            };
            const Corners a = realAt(dt), b = realAt(-dt);
            for (int i = 0; i < 4; ++i)
              for (int c = 0; c < 2; ++c) {
                const double fd = (a[i][c] - b[i][c]) / (2.0 * dt);
                worst_tilt = std::max(worst_tilt, std::abs(fd - ci->tilt(2 * i + c, k)));
              }
          }
        }
  std::cout << "corners: worst |FD - L_u| / row max = " << worst_u
            << ", worst |FD - tilt| = " << worst_tilt << "\n";
  EXPECT_LT(worst_u, 1e-5);
  EXPECT_LT(worst_tilt, 1e-6);
}

TEST(Features, FeatureInteractionMatchesFiniteDifferencesOfCameraTwist) {
  // All six camera twist components on random tilted views (stronger than body inputs):
  // centroid, area and forward theta rows are exact, the downward theta row is first
  // order in the tag's angular size, so a looser bound of 5 % holds for all.
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> ang(-0.4, 0.4), off(-0.2, 0.2), dep(0.8, 2.5);
  for (MountKind kind : {MountKind::kForward, MountKind::kDownward}) {
    const CameraMount mount = makeMount(kind, Eigen::Vector3d::Zero());
    const FeatureModel fm = modelFor(mount);
    for (int trial = 0; trial < 40; ++trial) {
      const Eigen::Matrix3d R = common::rotationFromRpy(ang(gen), ang(gen), ang(gen));
      const Eigen::Vector3d t(off(gen), off(gen), dep(gen));
      const auto m = fm.measure(projectTag(R, t, kTagSize));
      ASSERT_TRUE(m.has_value());
      const Eigen::Matrix<double, 4, 6> L = fm.featureInteraction(*m, planeOfTag(R, t));
      const double h = 1e-6;
      for (int j = 0; j < 6; ++j) {
        // Camera moves by the twist: the tag pose in the new camera is c1_T_c0 c0_T_tag.
        auto moved = [&](double s) {
          common::Vector6d tw = common::Vector6d::Zero();
          tw(j) = s;
          const Eigen::Vector3d w = tw.tail<3>();
          Eigen::Matrix3d Rc = Eigen::Matrix3d::Identity();
          if (w.norm() > 0) Rc = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
          const Iso c0_T_c1 = makeIso(Rc, tw.head<3>());
          const Iso c1_T_tag = c0_T_c1.inverse() * makeIso(R, t);
          return fm.measure(projectTag(c1_T_tag.linear(), c1_T_tag.translation(), kTagSize))->q;
        };
        Eigen::Vector4d fd = (moved(h) - moved(-h)) / (2 * h);
        for (int i = 0; i < 4; ++i) {
          const double scale = L.row(i).cwiseAbs().maxCoeff();
          EXPECT_NEAR(fd(i), L(i, j), 0.05 * scale)
              << "mount " << static_cast<int>(kind) << " trial " << trial << " row " << i << " col "
              << j;
        }
      }
    }
  }
}

TEST(TagPlane, RecoversTheTruePlaneFromExactCornersWhateverTheLabellingAndWinding) {
  // GIVEN exact corners of random tilted, offset tags, THEN the homography plane equals
  // the pose's plane to 1e-6, for the corner list rotated (another corner first) or wound
  // the other way.
  std::mt19937 gen(5);
  std::uniform_real_distribution<double> ang(-0.6, 0.6), off(-0.5, 0.5), dep(0.5, 4.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Matrix3d R = common::rotationFromRpy(ang(gen), ang(gen), ang(gen));
    const Eigen::Vector3d t(off(gen), off(gen), dep(gen));
    const Corners c = projectTag(R, t, kTagSize);
    const Plane want = planeOfTag(R, t);
    const Corners variants[3] = {c, {c[1], c[2], c[3], c[0]}, {c[3], c[2], c[1], c[0]}};
    for (const Corners& v : variants) {
      const PlaneEstimate e = estimateTagPlane(v, kTagSize, PlaneLimits{});
      ASSERT_EQ(e.check, PlaneCheck::kOk) << "trial " << trial;
      EXPECT_EQ(e.source, PlaneSource::kTag);
      EXPECT_NEAR(e.plane.A, want.A, 1e-6) << "trial " << trial;
      EXPECT_NEAR(e.plane.B, want.B, 1e-6) << "trial " << trial;
      EXPECT_NEAR(e.plane.C, want.C, 1e-6) << "trial " << trial;
    }
  }
}

TEST(TagPlane, ASmallOrFarTagFallsBackToTheParallelPlane) {
  const FeatureModel fm = modelFor(makeMount(MountKind::kForward, Eigen::Vector3d::Zero()));
  const double focal = 615.0;
  const Eigen::Matrix3d R(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()));
  // 0.25 m at 2 m: 77 px across, estimated; at 8 m: 19 px < plane_min_side_px = 30.
  for (double z : {2.0, 8.0, 1e4}) {
    const Corners c = projectTag(R, Eigen::Vector3d(0.1, 0.0, z), kTagSize);
    const auto m = fm.measure(c);
    ASSERT_TRUE(m.has_value());
    const PlaneEstimate e = fm.plane(c, *m, focal);
    if (z < 3.0) {
      EXPECT_EQ(e.source, PlaneSource::kTag);
      EXPECT_EQ(e.check, PlaneCheck::kOk);
    } else {
      EXPECT_EQ(e.source, PlaneSource::kParallel) << "z " << z;
      EXPECT_EQ(e.check, PlaneCheck::kTooSmall) << "z " << z;
      EXPECT_EQ(e.plane.A, 0.0);
      EXPECT_EQ(e.plane.B, 0.0);
      EXPECT_DOUBLE_EQ(e.plane.C, 1.0 / m->q(2));
    }
  }
  // features.plane = parallel: never estimated.
  FeatureSettings fs;
  fs.plane = PlaneKind::kParallel;
  const FeatureModel par(fs, fm.mount(), fm.desired());
  const Corners c = projectTag(R, Eigen::Vector3d(0.1, 0.0, 1.0), kTagSize);
  const PlaneEstimate e = par.plane(c, *par.measure(c), focal);
  EXPECT_EQ(e.source, PlaneSource::kParallel);
  EXPECT_EQ(e.check, PlaneCheck::kDisabled);
}

TEST(TagPlane, DegenerateOrInconsistentCornersFallBack) {
  const Corners good = projectTag(Eigen::Matrix3d::Identity(), {0.0, 0.0, 1.0}, kTagSize);
  PlaneLimits lim;
  // three collinear corners (corner 1 moved onto the line 0-2)
  Corners c = good;
  c[1] = 0.5 * (good[0] + good[2]);
  EXPECT_EQ(estimateTagPlane(c, kTagSize, lim).check, PlaneCheck::kDegenerate);
  // non-convex: corner 2 pulled inside the triangle 0-1-3
  c = good;
  c[2] = -0.2 * good[2];
  EXPECT_EQ(estimateTagPlane(c, kTagSize, lim).check, PlaneCheck::kDegenerate);
  // self-intersecting (bow tie): zero signed area
  c = {good[0], good[2], good[1], good[3]};
  EXPECT_NE(estimateTagPlane(c, kTagSize, lim).check, PlaneCheck::kOk);
  // all corners at one point, and NaN
  EXPECT_EQ(estimateTagPlane(zeroCorners(), kTagSize, lim).check, PlaneCheck::kTooSmall);
  c = good;
  c[3].y() = std::nan("");
  EXPECT_EQ(estimateTagPlane(c, kTagSize, lim).check, PlaneCheck::kNonFinite);
  EXPECT_EQ(estimateTagPlane(good, 0.0, lim).check, PlaneCheck::kNonFinite);
  // a 2:1 rectangle seen head-on is no square of any pose
  c = good;
  c[1].x() += kTagSize;
  c[2].x() += kTagSize;
  EXPECT_EQ(estimateTagPlane(c, kTagSize, lim).check, PlaneCheck::kNotASquare);
}

TEST(TagPlane, NeverNonFiniteAndAnAcceptedPlaneHasEveryCornerInFront) {
  // Random quadrilaterals (most are no square) and random noisy tags: whatever the
  // outcome, the plane is finite, and when accepted every corner has 1/Z > 0.
  std::mt19937 gen(17);
  std::uniform_real_distribution<double> pt(-0.6, 0.6), ang(-1.2, 1.2), dep(0.3, 6.0);
  std::normal_distribution<double> noise(0.0, 2.0 / 615.0);
  int accepted = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    Corners c;
    if (trial % 2) {
      for (auto& p : c) p = {pt(gen), pt(gen)};
    } else {
      c = projectTag(common::rotationFromRpy(ang(gen), ang(gen), ang(gen)),
                     Eigen::Vector3d(0.3 * pt(gen), 0.3 * pt(gen), dep(gen)), kTagSize);
      for (auto& p : c) p += Eigen::Vector2d(noise(gen), noise(gen));
    }
    PlaneLimits lim;
    lim.min_side = 30.0 / 615.0;
    const PlaneEstimate e = estimateTagPlane(c, kTagSize, lim);
    EXPECT_TRUE(std::isfinite(e.plane.A) && std::isfinite(e.plane.B) && std::isfinite(e.plane.C));
    if (e.check == PlaneCheck::kOk) {
      ++accepted;
      for (const auto& p : c) EXPECT_GT(e.plane.A * p.x() + e.plane.B * p.y() + e.plane.C, 0.0);
    }
  }
  EXPECT_GT(accepted, 300);  // the noisy tags mostly
}

TEST(Features, EitherCornerWindingGivesPositiveAreaAndIdenticalQ) {
  const CameraMount mount = makeMount(MountKind::kForward, Eigen::Vector3d::Zero());
  const FeatureModel fm = modelFor(mount);
  const Corners cw = projectTag(common::rotationFromRpy(0.1, -0.2, 0.15),
                                Eigen::Vector3d(0.1, -0.05, 1.8), kTagSize);
  const Corners ccw{cw[3], cw[2], cw[1], cw[0]};  // the same list, wound the other way
  const auto a = fm.measure(cw);
  const auto b = fm.measure(ccw);
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(std::isfinite(a->q(2)) && a->q(2) > 0.0);
  EXPECT_TRUE(std::isfinite(b->q(2)) && b->q(2) > 0.0);
  EXPECT_EQ(a->q, b->q);
  EXPECT_EQ(a->area, b->area);
  // Raw ViSP on the counter-clockwise list shows the pitfall the ordering avoids.
  std::vector<vpPoint> pts(4);
  for (int i = 0; i < 4; ++i) {
    pts[i].set_x(ccw[i].x());
    pts[i].set_y(ccw[i].y());
  }
  vpMomentObject obj(2);
  obj.setType(vpMomentObject::DENSE_POLYGON);
  obj.fromVector(pts);
  EXPECT_LT(obj.get(0, 0), 0.0);
}

TEST(Features, PaperMatrixEqualsGeneralOneUpToMinusZTranslationScaleDownwardLevelTag) {
  // GIVEN a level downward camera at height Z over a level tag, the general L_s on the
  // camera inputs (vx, vy, vz, wz) equals the printed L with its translation columns
  // multiplied by -Z (general -1 where the paper prints +1/Z); the w_z column is equal.
  const CameraMount mount = makeMount(MountKind::kDownward, Eigen::Vector3d::Zero());
  const FeatureModel visp = modelFor(mount, ModelKind::kVisp);
  const FeatureModel paper = modelFor(mount, ModelKind::kPaper);
  for (double Z : {0.7, 1.5, 3.0})
    for (double x : {-0.3, 0.0, 0.2})
      for (double y : {-0.2, 0.25})
        for (double yaw : {-0.5, 0.0, 0.4}) {
          const Eigen::Matrix3d R(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
          const Eigen::Vector3d t(x, y, Z);
          const auto m = visp.measure(projectTag(R, t, kTagSize));
          ASSERT_TRUE(m.has_value());
          EXPECT_NEAR(m->q(2), Z, 1e-9);  // a_n is the depth over a level tag
          const Eigen::Matrix<double, 4, 6> Ls = visp.featureInteraction(*m, planeOfTag(R, t));
          Eigen::Matrix4d G;
          G << Ls.col(0), Ls.col(1), Ls.col(2), Ls.col(5);
          const Eigen::Matrix4d P = paperInteraction(m->q, Z);
          EXPECT_LT((G.leftCols<3>() + Z * P.leftCols<3>()).cwiseAbs().maxCoeff(), 1e-9)
              << "G=\n"
              << G << "\nP=\n"
              << P;
          EXPECT_LT((G.col(3) - P.col(3)).cwiseAbs().maxCoeff(), 1e-9);
          // The same through the mount, with the runtime plane (C = 1 / a_n).
          const Eigen::Matrix4d Gu = visp.inputInteraction(*m).L_u;
          const Eigen::Matrix4d Pu = paper.inputInteraction(*m).L_u;
          // model = paper uses the printed matrix in our sign convention (translations
          // negated), so through the mount it is the general one divided by Z.
          EXPECT_LT((Gu.leftCols<3>() - Z * Pu.leftCols<3>()).cwiseAbs().maxCoeff(), 1e-9);
          EXPECT_LT((Gu.col(3) - Pu.col(3)).cwiseAbs().maxCoeff(), 1e-9);
        }
}

TEST(Features, LevelledCornersEqualThoseOfALevelCameraAtTheSamePositionAndYaw) {
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> tilt(-0.35, 0.35), yawd(-0.6, 0.6);
  for (const char* kind : {"forward", "downward"}) {
    for (int trial = 0; trial < 20; ++trial) {
      Scene s = std::string(kind) == "forward" ? forwardScene(2.0, 0.2, -0.1, yawd(gen))
                                               : downwardScene(2.0, 0.1, -0.2, yawd(gen));
      const double yaw = std::atan2(s.w_T_b.linear()(1, 0), s.w_T_b.linear()(0, 0));
      const double roll = tilt(gen), pitch = tilt(gen);
      const Iso level_c = s.w_T_b * s.b_T_c();  // level body: camera position and yaw
      s.w_T_b.linear() = common::rotationFromRpy(roll, pitch, yaw);
      // tilt about the camera centre so that only the orientation differs
      s.w_T_b.translation() = level_c.translation() - s.w_T_b.linear() * s.mount.b_t_c;
      const Iso tilted = s.c_T_tag();
      const Iso level = level_c.inverse() * s.w_T_tag;
      const Corners seen = projectTag(tilted.linear(), tilted.translation(), kTagSize);
      const Corners want = projectTag(level.linear(), level.translation(), kTagSize);
      const Corners got = levelCorners(seen, roll, pitch, s.mount);
      for (int i = 0; i < 4; ++i)
        EXPECT_LT((got[i] - want[i]).norm(), 1e-12) << kind << " trial " << trial;
    }
  }
}

TEST(Features, DesiredFeaturesOfACentredTagOneMetreAheadAreZeroZeroOneZero) {
  for (MountKind kind : {MountKind::kForward, MountKind::kDownward}) {
    const Desired d = FeatureModel::makeDesired(Eigen::Matrix3d::Identity(),
                                                Eigen::Vector3d(0, 0, 1.0), kTagSize, kind);
    EXPECT_LT((d.q_star - Eigen::Vector4d(0, 0, 1, 0)).norm(), 1e-12) << d.q_star.transpose();
    EXPECT_DOUBLE_EQ(d.z_star, 1.0);
    EXPECT_NEAR(d.a_star, kTagSize * kTagSize, 1e-15);
  }
  // Offsets: over a parallel plane x_n, y_n are the metric offsets and a_n the depth.
  const Desired d = FeatureModel::makeDesired(
      Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.1, -0.05, 1.5), kTagSize, MountKind::kForward);
  EXPECT_LT((d.q_star - Eigen::Vector4d(0.1, -0.05, 1.5, 0)).norm(), 1e-12);
  // Measuring the desired corners gives zero error.
  FeatureModel fm(FeatureSettings{}, makeMount(MountKind::kForward, Eigen::Vector3d::Zero()), d);
  const auto m = fm.measure(d.corners);
  ASSERT_TRUE(m.has_value());
  EXPECT_LT(fm.error(m->q).norm(), 1e-12);
}

TEST(Features, ForwardThetaIsSignedYawAndSmoothThroughAlignment) {
  // GIVEN a level forward camera facing a vertical tag, theta = asin of the tag's x axis
  // out of the image plane = the relative yaw, odd and smooth (no |yaw| kink at 0).
  const FeatureModel fm = modelFor(makeMount(MountKind::kForward, Eigen::Vector3d::Zero()));
  double prev = -1e9;
  for (double yaw = -0.5; yaw <= 0.5 + 1e-12; yaw += 0.05) {
    // camera rotated by yaw about its y axis (body z), tag straight ahead at 1.5 m
    const Eigen::Matrix3d c_R_tag(Eigen::AngleAxisd(-yaw, Eigen::Vector3d::UnitY()));
    const auto m = fm.measure(projectTag(c_R_tag, Eigen::Vector3d(0.0, 0.0, 1.5), kTagSize));
    ASSERT_TRUE(m.has_value());
    EXPECT_NEAR(std::abs(m->q(3)), std::abs(yaw), 1e-9);
    EXPECT_GT(m->q(3), prev);  // monotonic: a signed feature
    prev = m->q(3);
    EXPECT_NEAR(m->vp_alpha, 0.0, 1e-9);
  }
  const auto m0 = fm.measure(projectTag(Eigen::Matrix3d::Identity(), {0.2, 0.1, 1.5}, kTagSize));
  ASSERT_TRUE(m0.has_value());
  EXPECT_EQ(m0->q(3), 0.0);  // parallel edges
}

TEST(Features, InteractionFromStoredMomentsEqualsViSPOnTheCornerPolygon) {
  // The stored Measurement (q, shape) is enough to re-evaluate L_s (coasting); it must
  // equal ViSP's features computed on the corner polygon itself, except for the one
  // entry where ViSP 3.5's vpFeatureMomentGravityCenterNormalized is off.
  std::mt19937 gen(11);
  std::uniform_real_distribution<double> ang(-0.4, 0.4), off(-0.3, 0.3), dep(0.8, 3.0),
      pl(-0.3, 0.3);
  const FeatureModel fm = modelFor(makeMount(MountKind::kForward, Eigen::Vector3d::Zero()));
  for (int trial = 0; trial < 30; ++trial) {
    const Corners c = projectTag(common::rotationFromRpy(ang(gen), ang(gen), ang(gen)),
                                 Eigen::Vector3d(off(gen), off(gen), dep(gen)), kTagSize);
    const Plane p{pl(gen), pl(gen), 1.0 / dep(gen)};
    const auto m = fm.measure(c);
    ASSERT_TRUE(m.has_value());
    const Eigen::Matrix<double, 4, 6> L = fm.featureInteraction(*m, p);

    std::vector<vpPoint> pts(4);
    for (int i = 0; i < 4; ++i) {
      pts[i].set_x(c[i].x());
      pts[i].set_y(c[i].y());
    }
    vpMomentObject obj(6);
    obj.setType(vpMomentObject::DENSE_POLYGON);
    obj.fromVector(pts);
    vpMomentDatabase db;
    vpMomentGravityCenter g;
    vpMomentCentered mc;
    vpMomentAreaNormalized an(fm.desired().a_star, fm.desired().z_star);
    vpMomentGravityCenterNormalized gn;
    g.linkTo(db);
    mc.linkTo(db);
    an.linkTo(db);
    gn.linkTo(db);
    g.update(obj);  // one by one: db.updateAll() is a slow OpenMP loop
    mc.update(obj);
    an.update(obj);
    gn.update(obj);
    g.compute();
    mc.compute();
    an.compute();
    gn.compute();
    EXPECT_NEAR(gn.get()[0], m->q(0), 1e-12);
    EXPECT_NEAR(gn.get()[1], m->q(1), 1e-12);
    EXPECT_NEAR(an.get()[0], m->q(2), 1e-12);
    vpFeatureMomentAreaNormalized fan(db, p.A, p.B, p.C);
    vpFeatureMomentGravityCenterNormalized fgn(db, p.A, p.B, p.C);
    fan.update(p.A, p.B, p.C);
    fgn.update(p.A, p.B, p.C);
    const vpMatrix Lx = fgn.interaction(vpFeatureMomentGravityCenterNormalized::selectXn());
    const vpMatrix Ly = fgn.interaction(vpFeatureMomentGravityCenterNormalized::selectYn());
    const vpMatrix La = fan.interaction();
    // ViSP 3.5's dense d x_n / d v_x is -A x_n - B y_n - a_n C; the chain rule on
    // x_n = a_n x_g (and ViSP's documentation) give -A x_n / 2 - B y_n - a_n C.
    EXPECT_NEAR(L(0, 0), Lx[0][0] + 0.5 * p.A * m->q(0), 1e-10) << "trial " << trial;
    for (int j = 0; j < 6; ++j) {
      if (j > 0) {
        EXPECT_NEAR(L(0, j), Lx[0][j], 1e-10) << "trial " << trial << " col " << j;
      }
      EXPECT_NEAR(L(1, j), Ly[0][j], 1e-10) << "trial " << trial << " col " << j;
      EXPECT_NEAR(L(2, j), La[0][j], 1e-10) << "trial " << trial << " col " << j;
    }
  }
}

TEST(Features, MountsPutTheOpticalAxisForwardOrDown) {
  const CameraMount f = makeMount(MountKind::kForward, Eigen::Vector3d(0.1, 0.0, 0.0));
  EXPECT_EQ(f.kind, MountKind::kForward);
  EXPECT_EQ(f.b_R_c * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX());
  EXPECT_EQ(f.b_R_c * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  EXPECT_EQ(f.b_R_c * Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ());
  const CameraMount d = makeMount(MountKind::kDownward, Eigen::Vector3d::Zero());
  EXPECT_EQ(d.b_R_c * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ());
  EXPECT_EQ(d.b_R_c * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY());
  EXPECT_EQ(d.b_R_c * Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitX());
  EXPECT_NEAR(f.b_R_c.determinant(), 1.0, 1e-15);
  EXPECT_NEAR(d.b_R_c.determinant(), 1.0, 1e-15);
}

TEST(Features, DegenerateOrNonFiniteCornersGiveNoMeasurement) {
  const FeatureModel fm = modelFor(makeMount(MountKind::kForward, Eigen::Vector3d::Zero()));
  Corners c = zeroCorners();
  EXPECT_FALSE(fm.measure(c).has_value());
  c = projectTag(Eigen::Matrix3d::Identity(), {0, 0, 1}, kTagSize);
  c[2].x() = std::nan("");
  EXPECT_FALSE(fm.measure(c).has_value());
}

TEST(Features, BadSettingsThrow) {
  const CameraMount m = makeMount(MountKind::kForward, Eigen::Vector3d::Zero());
  EXPECT_THROW(FeatureModel(FeatureSettings{}, m, Desired{}), std::invalid_argument);
  EXPECT_THROW(projectTag(Eigen::Matrix3d::Identity(), {0, 0, -1}, kTagSize),
               std::invalid_argument);
}

TEST(Features, PixelsAndNormalisedCoordinatesRoundTrip) {
  const CameraIntrinsics k;
  const Corners px{Eigen::Vector2d(10, 20), {600, 30}, {590, 470}, {15, 460}};
  const Corners back = toPixels(toNormalized(px, k), k);
  for (int i = 0; i < 4; ++i) EXPECT_LT((back[i] - px[i]).norm(), 1e-12);
  EXPECT_TRUE(insideImage(px, k));
  Corners out = px;
  out[1].x() = 640.0;
  EXPECT_FALSE(insideImage(out, k));
}

// The pinhole model u = u0 + px x, v = v0 + py y with a rectangular pixel (px != py) and
// an off-centre principal point, checked on hand values both ways: the default camera
// (px = py) cannot tell the two focal lengths apart.
TEST(Features, NormalisationUsesEachAxisOwnFocalLengthAndPrincipalPoint) {
  CameraIntrinsics k;
  k.px = 600.0;
  k.py = 500.0;
  k.u0 = 300.0;
  k.v0 = 200.0;
  const Corners px{Eigen::Vector2d(360.0, 150.0), {300.0, 200.0}, {240.0, 300.0}, {420.0, 100.0}};
  const Corners want{Eigen::Vector2d(0.1, -0.1), {0.0, 0.0}, {-0.1, 0.2}, {0.2, -0.2}};
  const Corners n = toNormalized(px, k);
  const Corners back = toPixels(want, k);
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT((n[i] - want[i]).norm(), 1e-15) << "corner " << i;
    EXPECT_LT((back[i] - px[i]).norm(), 1e-12) << "corner " << i;
  }
}

}  // namespace
}  // namespace tcmpc::features

namespace tcmpc::features {
namespace {

// R = sigma^2 J J' (docs/filter.md) is only as good as J. GIVEN a tilted camera (roll,
// pitch: the chain levels the corners) in front of a yawed, offset tag at 2.5 m, WHEN
// 20000 draws of 0.5 px corner noise go through the same chain, THEN their sample
// covariance of q matches sigma^2 J J': each variance to 5 % (its sampling std is 1 %)
// and each correlation to 0.03. A J that skipped the levelling, or the pixel scale, or a
// theta wrap, would miss.
TEST(PixelJacobian, ItsCovarianceMatchesMonteCarloThroughTheLevelledChain) {
  const double roll = 0.12, pitch = -0.18;
  Scene s = forwardScene(2.5, 0.4, -0.2, 0.3);
  s.w_T_b.linear() = common::rotationFromRpy(roll, pitch, 0.3);
  const FeatureModel fm = modelFor(s.mount);
  CameraIntrinsics k;
  const Iso cTt = s.c_T_tag();
  const Corners pixels = toPixels(projectTag(cTt.linear(), cTt.translation(), kTagSize), k);
  const auto J = fm.pixelJacobian(pixels, k, true, roll, pitch);
  ASSERT_TRUE(J.has_value());
  const double sigma = 0.5;
  const Eigen::Matrix4d R = sigma * sigma * (*J) * J->transpose();

  const auto q_of = [&](const Corners& px) {
    const auto m = fm.measure(levelCorners(toNormalized(px, k), roll, pitch, s.mount));
    EXPECT_TRUE(m.has_value());
    return m ? m->q : Eigen::Vector4d::Zero();
  };
  const Eigen::Vector4d q0 = q_of(pixels);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, sigma);
  const int kDraws = 20000;
  Eigen::Matrix4d C = Eigen::Matrix4d::Zero();
  for (int i = 0; i < kDraws; ++i) {
    Corners px = pixels;
    for (auto& c : px) c += Eigen::Vector2d(n(rng), n(rng));
    Eigen::Vector4d d = q_of(px) - q0;
    d(3) = common::wrapAngle(d(3));
    C += d * d.transpose();
  }
  C /= kDraws;
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(C(i, i) / R(i, i), 1.0, 0.05) << "variance of q_" << i;
    for (int j = 0; j < i; ++j) {
      const double rho_mc = C(i, j) / std::sqrt(C(i, i) * C(j, j));
      const double rho_j = R(i, j) / std::sqrt(R(i, i) * R(j, j));
      EXPECT_NEAR(rho_mc, rho_j, 0.03) << "correlation of q_" << i << ", q_" << j;
    }
  }
}

TEST(PixelJacobian, ADegenerateQuadHasNone) {
  const FeatureModel fm = modelFor(makeMount(MountKind::kForward, Eigen::Vector3d::Zero()));
  CameraIntrinsics k;
  Corners line{Eigen::Vector2d(100, 100), Eigen::Vector2d(200, 100), Eigen::Vector2d(300, 100),
               Eigen::Vector2d(400, 100)};
  EXPECT_FALSE(fm.pixelJacobian(line, k, false, 0.0, 0.0).has_value());
}

// quickQ (closed-form polygon moments, what the pixel Jacobian differentiates) is the q
// of measure() (ViSP's moment objects) to rounding, for both mounts over random views.
TEST(QuickQ, EqualsMeasureOverRandomViewsForBothMounts) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 200; ++n) {
    const bool forward = n % 2 == 0;
    const Scene s =
        forward ? forwardScene(1.0 + 1.5 * (u(rng) + 1.0), 0.4 * u(rng), 0.3 * u(rng), 0.5 * u(rng))
                : downwardScene(1.0 + u(rng) * 0.5 + 1.0, 0.4 * u(rng), 0.4 * u(rng), 3.0 * u(rng));
    const FeatureModel fm = modelFor(s.mount);
    const Iso cTt = s.c_T_tag();
    const Corners c = projectTag(cTt.linear(), cTt.translation(), kTagSize);
    const auto m = fm.measure(c);
    const auto q = fm.quickQ(c);
    ASSERT_TRUE(m.has_value());
    ASSERT_TRUE(q.has_value());
    EXPECT_LT((*q - m->q).cwiseAbs().maxCoeff(), 1e-12) << "view " << n;
  }
}

// Radial distortion on the corners: toNormalized is ViSP's pixel-to-metre conversion with
// distortion (vpPixelMeterConversion, kdu), and toPixels is its inverse.
TEST(Distortion, CornersAreCorrectedAsViSPDoesAndToPixelsInvertsIt) {
  CameraIntrinsics k;
  k.px = 605.5;
  k.py = 606.5;
  k.u0 = 318.25;
  k.v0 = 241.75;
  k.kdu = 0.23;
  vpCameraParameters cam;
  cam.initPersProjWithDistortion(k.px, k.py, k.u0, k.v0, -0.21, k.kdu);
  const Corners px{Eigen::Vector2d(12.5, 8.0), Eigen::Vector2d(630.0, 20.0),
                   Eigen::Vector2d(600.5, 470.25), Eigen::Vector2d(330.0, 250.0)};
  const Corners n = toNormalized(px, k);
  for (int i = 0; i < 4; ++i) {
    double x = 0.0, y = 0.0;
    vpPixelMeterConversion::convertPoint(cam, px[i].x(), px[i].y(), x, y);
    EXPECT_NEAR(n[i].x(), x, 1e-12) << "corner " << i;
    EXPECT_NEAR(n[i].y(), y, 1e-12) << "corner " << i;
  }
  const Corners back = toPixels(n, k);
  for (int i = 0; i < 4; ++i) EXPECT_LT((back[i] - px[i]).norm(), 1e-9) << "corner " << i;
  k.kdu = 0.0;  // no distortion: the plain pinhole
  EXPECT_NEAR(toNormalized(px, k)[0].x(), (12.5 - k.u0) / k.px, 1e-15);
}

}  // namespace
}  // namespace tcmpc::features
