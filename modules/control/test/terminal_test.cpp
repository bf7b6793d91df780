#include "tcmpc/control/terminal.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

namespace tcmpc::control {
namespace {

Eigen::Matrix4d randomInteraction(std::mt19937& rng) {
  std::uniform_real_distribution<double> d(-0.4, 0.4);
  Eigen::Matrix4d L = -Eigen::Matrix4d::Identity();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) L(i, j) += d(rng);
  return L;
}

TEST(Dare, SatisfiesTheRiccatiEquationTo1e9) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix4d B = (1.0 / 30.0) * randomInteraction(rng);
    const Eigen::Matrix4d Q = Eigen::Vector4d(10, 10, 10, 10).asDiagonal();
    const Eigen::Matrix4d R = Eigen::Vector4d(1, 2, 1, 0.5).asDiagonal();
    Eigen::Matrix4d P;
    ASSERT_TRUE(solveDare(Eigen::Matrix4d::Identity(), B, Q, R, &P));
    EXPECT_LE(dareResidual(Eigen::Matrix4d::Identity(), B, Q, R, P), 1e-9 * P.norm());
    EXPECT_LT((P - P.transpose()).norm(), 1e-12 * P.norm());
    EXPECT_EQ(Eigen::LLT<Eigen::Matrix4d>(P).info(), Eigen::Success);
  }
}

TEST(Dare, ScalarCaseMatchesTheClosedForm) {
  // e+ = e + b u, cost q e^2 + r u^2: p^2 b^2 - q b^2 p - q r = 0, p = (q + sqrt(q^2 + 4qr/b^2))/2.
  const double b = 0.05, q = 3.0, r = 0.7;
  const Eigen::Matrix4d B = b * Eigen::Matrix4d::Identity();
  Eigen::Matrix4d P;
  ASSERT_TRUE(solveDare(Eigen::Matrix4d::Identity(), B, q * Eigen::Matrix4d::Identity(),
                        r * Eigen::Matrix4d::Identity(), &P));
  const double p = 0.5 * (q + std::sqrt(q * q + 4.0 * q * r / (b * b)));
  EXPECT_NEAR(P(0, 0), p, 1e-9 * p);
  EXPECT_NEAR(P(1, 2), 0.0, 1e-12);
}

TEST(Dare, NonPositiveDefiniteRIsRejected) {
  Eigen::Matrix4d P;
  Eigen::Matrix4d R = Eigen::Matrix4d::Identity();
  R(2, 2) = 0.0;
  EXPECT_FALSE(solveDare(Eigen::Matrix4d::Identity(), Eigen::Matrix4d::Identity(),
                         Eigen::Matrix4d::Identity(), R, &P));
}

}  // namespace
}  // namespace tcmpc::control
