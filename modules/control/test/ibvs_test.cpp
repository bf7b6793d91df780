#include "tcmpc/control/ibvs.h"

#include <gtest/gtest.h>

namespace tcmpc::control {
namespace {

TEST(Ibvs, ErrorDecaysExponentiallyOnTheLinearModel) {
  // GIVEN de/dt = L u with an invertible L, WHEN u = -lambda L^-1 e, THEN de/dt = -lambda e.
  IbvsSettings s;
  s.lambda = 0.8;
  IbvsController c(s);
  Eigen::Matrix4d L;
  L << -1.0, 0.0, 0.0, 0.2, 0.0, -1.1, 0.1, -0.3, 0.05, 0.0, -0.9, 0.0, 0.0, 0.0, 0.0, -1.0;
  const Eigen::Vector4d e(0.3, -0.2, 1.0, 0.1);
  const ControlOutput out = c.update({e, L});
  EXPECT_LT((L * out.u + s.lambda * e).norm(), 1e-12);
  EXPECT_FALSE(out.has_qp);
}

TEST(Ibvs, SingularInteractionGivesZeroCommand) {
  IbvsController c(IbvsSettings{});
  Eigen::Matrix4d L = Eigen::Matrix4d::Identity();
  L(3, 3) = 0.0;
  const ControlOutput out = c.update({Eigen::Vector4d::Ones(), L});
  EXPECT_EQ(out.u, Eigen::Vector4d::Zero());
}

TEST(Ibvs, AdaptiveGainSpansLambda0ToLambdaInf) {
  IbvsSettings s;
  s.adaptive = true;
  IbvsController c(s);
  EXPECT_NEAR(c.gain(0.0), s.lambda_0, 1e-12);
  EXPECT_NEAR(c.gain(1e6), s.lambda_inf, 1e-12);
  EXPECT_GT(c.gain(0.1), c.gain(0.5));
}

}  // namespace
}  // namespace tcmpc::control
