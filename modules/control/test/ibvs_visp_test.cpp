// Cross-check of the IBVS law against ViSP's vpServo (DESIGN section 5): the same
// moment features, the same cVe and eJe, the same gain, EYEINHAND_L_cVe_eJe.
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
#include <visp3/visual_features/vpGenericFeature.h>
#include <visp3/vs/vpServo.h>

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

TEST(IbvsVisp, CommandEqualsVpServoEyeInHandLcVeeJe) {
  // GIVEN random views of the tag for both mounts, WHEN vpServo (EYEINHAND_L_cVe_eJe,
  // same features, cVe, eJe and gain) and IbvsController compute u, THEN they agree.
  std::mt19937 gen(2024);
  std::uniform_real_distribution<double> ang(-0.3, 0.3), off(-0.3, 0.3), dep(0.8, 3.0);
  const double tag = 0.25;
  for (const tf::MountKind kind : {tf::MountKind::kForward, tf::MountKind::kDownward}) {
    const tf::CameraMount mount = tf::makeMount(kind, Eigen::Vector3d(0.1, 0.02, 0.05));
    const tf::Desired desired = tf::FeatureModel::makeDesired(
        Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.05, -0.02, 1.2), tag, mount.kind);
    const tf::FeatureModel fm(tf::FeatureSettings{}, mount, desired);
    for (int trial = 0; trial < 25; ++trial) {
      const Eigen::Matrix3d R = common::rotationFromRpy(ang(gen), ang(gen), ang(gen));
      const tf::Corners c = tf::projectTag(R, Eigen::Vector3d(off(gen), off(gen), dep(gen)), tag);
      const auto m = fm.measure(c);
      ASSERT_TRUE(m.has_value());
      const tf::Plane plane{0.0, 0.0, 1.0 / m->q(2)};  // the runtime estimate
      const Eigen::Matrix<double, 4, 6> Ls = fm.featureInteraction(*m, plane);

      // ViSP side: current and desired moment features, theta as a generic feature.
      VispMoments cur(c, desired.a_star, desired.z_star, plane);
      VispMoments des(desired.corners, desired.a_star, desired.z_star,
                      tf::Plane{0.0, 0.0, 1.0 / desired.z_star});
      vpGenericFeature th(1), th_star(1);
      th.set_s(m->q(3));
      th_star.set_s(desired.q_star(3));
      vpMatrix Lth(1, 6);
      for (unsigned j = 0; j < 6; ++j) Lth[0][j] = Ls(3, j);
      th.setInteractionMatrix(Lth);

      vpServo task;
      task.setServo(vpServo::EYEINHAND_L_cVe_eJe);
      task.setInteractionMatrixType(vpServo::CURRENT);
      const double lambda = 0.7;
      task.setLambda(lambda);
      task.set_cVe(toVisp(tf::cameraFromBodyTwist(mount)));
      vpMatrix eJe(6, 4);
      const common::Matrix64d J = common::multirotorJacobian();
      for (unsigned i = 0; i < 6; ++i)
        for (unsigned j = 0; j < 4; ++j) eJe[i][j] = J(i, j);
      task.set_eJe(eJe);
      task.addFeature(cur.xy, des.xy);
      task.addFeature(*cur.fan, *des.fan);
      task.addFeature(th, th_star);
      const vpColVector v = task.computeControlLaw();
      ASSERT_EQ(v.size(), 4u);

      IbvsSettings s;
      s.lambda = lambda;
      IbvsController ibvs(s);
      const ControlOutput out = ibvs.update({fm.error(m->q), fm.inputInteraction(*m).L_u});
      for (unsigned i = 0; i < 4; ++i)
        EXPECT_NEAR(out.u(i), v[i], 1e-9) << tcmpc::common::enumName(kind) << " trial " << trial << " input " << i;
      // and the servo's interaction matrix is ours
      const vpMatrix Lv = task.getInteractionMatrix();
      for (unsigned i = 0; i < 4; ++i)
        for (unsigned j = 0; j < 6; ++j) EXPECT_NEAR(Lv[i][j], Ls(i, j), 1e-12);
    }
  }
}

}  // namespace
}  // namespace tcmpc::control
