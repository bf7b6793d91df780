// Cross-check of the IBVS law against ViSP's vpServo (docs/control.md): the same
// moment features, the same cVe and eJe, the same gain, EYEINHAND_L_cVe_eJe. Every
// feature on the ViSP side, theta included, is computed by ViSP from the corners, so
// that an error in any of our four rows shows: theta is ViSP's vpFeatureVanishingPoint
// atan(1/rho) for the forward mount and the orientation of ViSP's vpFeatureSegment for
// the edges 0->1 and 3->2 for the downward mount.
#include <gtest/gtest.h>
#include <visp3/core/vpMomentAreaNormalized.h>
#include <visp3/core/vpMomentCentered.h>
#include <visp3/core/vpMomentDatabase.h>
#include <visp3/core/vpMomentGravityCenter.h>
#include <visp3/core/vpMomentGravityCenterNormalized.h>
#include <visp3/core/vpMomentObject.h>
#include <visp3/core/vpPoint.h>
#include <visp3/core/vpVelocityTwistMatrix.h>
#include <visp3/visual_features/vpFeatureMomentAreaNormalized.h>
#include <visp3/visual_features/vpFeatureMomentGravityCenter.h>
#include <visp3/visual_features/vpFeatureSegment.h>
#include <visp3/visual_features/vpFeatureVanishingPoint.h>
#include <visp3/visual_features/vpGenericFeature.h>
#include <visp3/vs/vpAdaptiveGain.h>
#include <visp3/vs/vpServo.h>

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "tcmpc/control/ibvs.h"
#include "tcmpc/features/features.h"

namespace tcmpc::control {
namespace {

namespace tf = tcmpc::features;

/// ViSP moment primitives and moment features of one corner polygon, on plane (A, B, C).
/// x_n, y_n are a vpGenericFeature whose interaction matrix is ViSP's chain rule
/// L_xn = x_g L_an + a_n L_xg (ViSP's VISP_MOMENTS_COMBINE_MATRICES form): the default
/// build's vpFeatureMomentGravityCenterNormalized has a wrong dense d x_n / d v_x entry
/// (see features.cpp), so it cannot serve as the reference.
struct VispMoments {
  vpMomentObject obj{2};
  vpMomentDatabase db;
  vpMomentGravityCenter g;
  vpMomentCentered mc;
  vpMomentAreaNormalized an;
  vpMomentGravityCenterNormalized gn;
  std::unique_ptr<vpFeatureMomentGravityCenter> fg;
  std::unique_ptr<vpFeatureMomentAreaNormalized> fan;
  vpGenericFeature xy{2};

  VispMoments(const tf::Corners& c, double a_star, double z_star, const tf::Plane& p)
      : an(a_star, z_star) {
    std::vector<vpPoint> pts(4);
    for (int i = 0; i < 4; ++i) {
      pts[i].set_x(c[i].x());
      pts[i].set_y(c[i].y());
    }
    obj.setType(vpMomentObject::DENSE_POLYGON);
    obj.fromVector(pts);
    g.linkTo(db);
    mc.linkTo(db);
    an.linkTo(db);
    gn.linkTo(db);
    db.updateAll(obj);
    g.compute();
    mc.compute();
    an.compute();
    gn.compute();
    fg = std::make_unique<vpFeatureMomentGravityCenter>(db, p.A, p.B, p.C);
    fan = std::make_unique<vpFeatureMomentAreaNormalized>(db, p.A, p.B, p.C);
    fg->update(p.A, p.B, p.C);
    fan->update(p.A, p.B, p.C);
    const double a_n = an.get()[0];
    const vpMatrix L_an = fan->interaction();
    const vpMatrix L_xy = vpMatrix::stack(
        g.getXg() * L_an + a_n * fg->interaction(vpFeatureMomentGravityCenter::selectXg()),
        g.getYg() * L_an + a_n * fg->interaction(vpFeatureMomentGravityCenter::selectYg()));
    xy.set_s(gn.get()[0], gn.get()[1]);
    xy.setInteractionMatrix(L_xy);
  }
};

vpVelocityTwistMatrix toVisp(const common::Matrix6d& V) {
  vpVelocityTwistMatrix out;
  for (unsigned i = 0; i < 6; ++i)
    for (unsigned j = 0; j < 6; ++j) out[i][j] = V(i, j);
  return out;
}

vpMatrix toVisp(const common::Matrix64d& J) {
  vpMatrix out(6, 4);
  for (unsigned i = 0; i < 6; ++i)
    for (unsigned j = 0; j < 4; ++j) out[i][j] = J(i, j);
  return out;
}

/// Vanishing point (x, y) of the lines through corners 0-1 and 3-2: p0 + t (p1 - p0) =
/// p3 + r (p2 - p3), solved here as a 2x2 system (not through our homogeneous form).
Eigen::Vector2d vanishingPoint(const tf::Corners& c) {
  Eigen::Matrix2d M;
  M.col(0) = c[1] - c[0];
  M.col(1) = c[3] - c[2];
  const Eigen::Vector2d tr = M.partialPivLu().solve(c[3] - c[0]);
  return c[0] + tr[0] * (c[1] - c[0]);
}

/// u of vpServo (EYEINHAND_L_cVe_eJe, current L) on our x_n, y_n and a_n moment features
/// and the given ViSP theta feature; *L receives the servo's feature interaction matrix.
vpColVector servo(const tf::CameraMount& mount, double lambda, VispMoments& cur, VispMoments& des,
                  vpBasicFeature& theta, vpBasicFeature& theta_star, unsigned theta_select,
                  vpMatrix* L) {
  vpServo task;
  task.setServo(vpServo::EYEINHAND_L_cVe_eJe);
  task.setInteractionMatrixType(vpServo::CURRENT);
  task.setLambda(lambda);
  task.set_cVe(toVisp(tf::cameraFromBodyTwist(mount)));
  task.set_eJe(toVisp(common::multirotorJacobian()));
  task.addFeature(cur.xy, des.xy);
  task.addFeature(*cur.fan, *des.fan);
  task.addFeature(theta, theta_star, theta_select);
  const vpColVector v = task.computeControlLaw();
  *L = task.getInteractionMatrix();
  return v;
}

// Our IbvsController at the measurement gives the servo's command v to 1e-9.
void expectIbvsCommandIs(const tf::FeatureModel& fm, const tf::Measurement& m, double lambda,
                         const vpColVector& v, int trial) {
  IbvsSettings s;
  s.lambda = lambda;
  IbvsController ibvs(s);
  const ControlOutput out = ibvs.update({fm.error(m.q), fm.inputInteraction(m).L_u});
  for (unsigned i = 0; i < 4; ++i)
    EXPECT_NEAR(out.u(i), v[i], 1e-9) << "trial " << trial << " input " << i;
}

// GIVEN random tilted views of a tag in front of the forward camera, WHEN vpServo runs
// on ViSP's vanishing-point feature atan(1/rho) of edges 0-1 and 3-2 (its interaction
// row computed by ViSP from the vanishing point) and IbvsController on our signed theta,
// THEN |theta| is ViSP's atan(1/rho), our theta row is ViSP's (times the sign relating
// the two), and the commands agree to 1e-9.
TEST(IbvsVisp, ForwardMountCommandEqualsVpServoOnViSPsVanishingPointFeature) {
  std::mt19937 gen(2024);
  std::uniform_real_distribution<double> ang(-0.3, 0.3), off(-0.3, 0.3), dep(0.8, 3.0);
  const double tag = 0.25, lambda = 0.7;
  const tf::CameraMount mount =
      tf::makeMount(tf::MountKind::kForward, Eigen::Vector3d(0.1, 0.02, 0.05));
  const tf::Desired desired = tf::FeatureModel::makeDesired(
      Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.05, -0.02, 1.2), tag, mount.kind);
  ASSERT_LT(std::abs(desired.q_star(3)), 1e-12);  // desired edges parallel: theta* = 0
  const tf::FeatureModel fm(tf::FeatureSettings{}, mount, desired);
  const unsigned select = vpFeatureVanishingPoint::selectAtanOneOverRho();
  int checked = 0;
  for (int trial = 0; trial < 25; ++trial) {
    const Eigen::Matrix3d R = common::rotationFromRpy(ang(gen), ang(gen), ang(gen));
    const tf::Corners c = tf::projectTag(R, Eigen::Vector3d(off(gen), off(gen), dep(gen)), tag);
    const auto m = fm.measure(c);
    ASSERT_TRUE(m.has_value());
    if (std::abs(m->q(3)) < 1e-3) continue;          // ViSP's |theta| has its kink at 0
    const tf::Plane plane{0.0, 0.0, 1.0 / m->q(2)};  // the runtime estimate
    const Eigen::Matrix<double, 4, 6> Ls = fm.featureInteraction(*m, plane);

    VispMoments cur(c, desired.a_star, desired.z_star, plane);
    VispMoments des(desired.corners, desired.a_star, desired.z_star,
                    tf::Plane{0.0, 0.0, 1.0 / desired.z_star});
    // ViSP's feature at that vanishing point: s = atan(1/rho) >= 0, row from its alpha.
    const Eigen::Vector2d xy = vanishingPoint(c);
    vpFeatureVanishingPoint vp, vp_star;
    vp.set_xy(xy.x(), xy.y());
    vp.setOneOverRho(1.0 / xy.norm());
    vp.setAtanOneOverRho(std::atan(1.0 / xy.norm()));
    vp.setAlpha(std::atan2(xy.y(), xy.x()));
    vp_star.setAtanOneOverRho(0.0);  // parallel edges: the vanishing point at infinity
    EXPECT_NEAR(std::abs(m->q(3)), vp.getAtanOneOverRho(), 1e-9) << "trial " << trial;
    // Our theta is signed (ViSP's is |theta|): the row flips with it.
    const double sign = m->q(3) > 0.0 ? 1.0 : -1.0;

    vpMatrix Lv;
    const vpColVector v = servo(mount, lambda, cur, des, vp, vp_star, select, &Lv);
    ASSERT_EQ(v.size(), 4u);
    ASSERT_EQ(Lv.getRows(), 4u);
    for (unsigned i = 0; i < 4; ++i)
      for (unsigned j = 0; j < 6; ++j)
        EXPECT_NEAR(Ls(i, j), (i == 3 ? sign : 1.0) * Lv[i][j], 1e-9)
            << "trial " << trial << " row " << i << " column " << j;

    expectIbvsCommandIs(fm, *m, lambda, v, trial);
    ++checked;
  }
  EXPECT_GE(checked, 20);
}

// GIVEN random views of a tag parallel to the downward camera's image plane (any
// in-plane angle, offset and depth; there the tag's image is a parallelogram and theta is
// exactly the orientation of its edges 0->1 and 3->2), WHEN vpServo runs on ViSP's
// vpFeatureSegment orientation of those edges (value of edge 0->1, interaction the mean
// of both edges' rows: the orientation of their sum moves like a segment at the tag's
// centroid) and IbvsController on our theta, THEN the theta value and row are ViSP's and
// the commands agree to 1e-9.
TEST(IbvsVisp, DownwardMountCommandEqualsVpServoOnViSPsSegmentOrientation) {
  std::mt19937 gen(2025);
  std::uniform_real_distribution<double> ang(-0.6, 0.6), off(-0.3, 0.3), dep(0.8, 3.0);
  const double tag = 0.25, lambda = 0.7;
  const tf::CameraMount mount =
      tf::makeMount(tf::MountKind::kDownward, Eigen::Vector3d(0.1, 0.02, 0.05));
  const tf::Desired desired = tf::FeatureModel::makeDesired(
      Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.05, -0.02, 1.2), tag, mount.kind);
  const tf::FeatureModel fm(tf::FeatureSettings{}, mount, desired);
  const auto edgeOrientation = [](const tf::Corners& c, double Z, vpMatrix* L) {
    vpFeatureSegment top, bottom;  // alpha = atan2(y1 - y2, x1 - x2): from point 2 to 1
    top.buildFrom(c[1].x(), c[1].y(), Z, c[0].x(), c[0].y(), Z);
    bottom.buildFrom(c[2].x(), c[2].y(), Z, c[3].x(), c[3].y(), Z);
    *L = 0.5 * (top.interaction(vpFeatureSegment::selectAlpha()) +
                bottom.interaction(vpFeatureSegment::selectAlpha()));
    return top.getAlpha();
  };
  for (int trial = 0; trial < 25; ++trial) {
    const double Z = dep(gen);
    const Eigen::Matrix3d R = common::rotationFromRpy(0.0, 0.0, ang(gen));
    const tf::Corners c = tf::projectTag(R, Eigen::Vector3d(off(gen), off(gen), Z), tag);
    const auto m = fm.measure(c);
    ASSERT_TRUE(m.has_value());
    const tf::Plane plane{0.0, 0.0, 1.0 / m->q(2)};  // the runtime estimate (exact here)
    const Eigen::Matrix<double, 4, 6> Ls = fm.featureInteraction(*m, plane);

    VispMoments cur(c, desired.a_star, desired.z_star, plane);
    VispMoments des(desired.corners, desired.a_star, desired.z_star,
                    tf::Plane{0.0, 0.0, 1.0 / desired.z_star});
    vpMatrix Lth, Lth_star;
    const double alpha = edgeOrientation(c, Z, &Lth);
    const double alpha_star = edgeOrientation(desired.corners, desired.z_star, &Lth_star);
    EXPECT_NEAR(m->q(3), alpha, 1e-12) << "trial " << trial;
    EXPECT_NEAR(desired.q_star(3), alpha_star, 1e-12);
    vpGenericFeature th(1), th_star(1);
    th.set_s(alpha);
    th.setInteractionMatrix(Lth);
    th_star.set_s(alpha_star);

    vpMatrix Lv;
    const vpColVector v =
        servo(mount, lambda, cur, des, th, th_star, vpBasicFeature::FEATURE_ALL, &Lv);
    ASSERT_EQ(v.size(), 4u);
    for (unsigned i = 0; i < 4; ++i)
      for (unsigned j = 0; j < 6; ++j)
        EXPECT_NEAR(Ls(i, j), Lv[i][j], 1e-9)
            << "trial " << trial << " row " << i << " column " << j;

    expectIbvsCommandIs(fm, *m, lambda, v, trial);
  }
}

// The adaptive gain is ViSP's: lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf,
// equal to vpAdaptiveGain(l0, linf, l0') at every |e|, for settings whose span l0 - linf
// is not 1 (a span of 1 hides a missing division by it).
TEST(IbvsVisp, AdaptiveGainEqualsVpAdaptiveGain) {
  IbvsSettings s;
  s.adaptive = true;
  s.lambda_0 = 2.5;
  s.lambda_inf = 0.3;
  s.lambda_slope = 7.0;
  const IbvsController c(s);
  const vpAdaptiveGain visp(s.lambda_0, s.lambda_inf, s.lambda_slope);
  for (const double x : {0.0, 0.01, 0.05, 0.1, 0.2, 0.35, 0.5, 1.0, 2.0, 10.0})
    EXPECT_NEAR(c.gain(x), visp.value_const(x), 1e-12) << "|e| = " << x;
}

}  // namespace
}  // namespace tcmpc::control
