#include "tcmpc/estimation/kalman_filter.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>

#include "tcmpc/common/angles.h"

namespace tcmpc::estimation {
namespace {

using common::kPi;
const Eigen::Vector4d kZeroU = Eigen::Vector4d::Zero();
const Eigen::Matrix4d kI = Eigen::Matrix4d::Identity();

KfSettings randomWalk() {
  KfSettings s;
  s.model = KfModel::kRandomWalk;
  return s;
}

// A level, centred view at ~2 m: the paper's L (DESIGN section 4), good enough for a model.
Eigen::Matrix4d paperL(const Eigen::Vector4d& q, double Z) {
  Eigen::Matrix4d L;
  L << 1 / Z, 0, 0, q[1], 0, 1 / Z, 0, -q[0], 0, 0, 1 / Z, 0, 0, 0, 0, -1;
  return L;
}

// Starts the filter at z: a first measurement is only held; an agreeing second one
// initialises (no single measurement ever starts the filter).
void initialise(KalmanFilter& kf, const Eigen::Vector4d& z) {
  ASSERT_EQ(kf.update(z).status, KfStatus::kPending);
  ASSERT_EQ(kf.update(z).status, KfStatus::kInitialized);
}

// A random-walk filter started at q and settled by 30 frames of the same measurement.
KalmanFilter settledAt(const Eigen::Vector4d& q, double ts) {
  KalmanFilter kf(randomWalk());
  initialise(kf, q);
  for (int k = 0; k < 30; ++k) kf.step(kZeroU, kI, ts, q);
  return kf;
}

TEST(KfSettings, DefaultsAreValid) {
  KfSettings s;
  EXPECT_TRUE(common::validate(s, "kf").empty());
  EXPECT_NO_THROW(KalmanFilter{s});
}

TEST(KfSettings, ErrorsNameKeyValueAndRule) {
  KfSettings s;
  s.nis_gate = -1;
  s.model = static_cast<KfModel>(9);  // no such model
  s.measurement_noise_std[2] = 0.0;
  const auto errors = common::validate(s, "kf");
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_EQ(errors[0], "kf.model = 9: must be one of input, random_walk");
  EXPECT_EQ(errors[1],
            "kf.measurement_noise_std = [0.01, 0.01, 0, 0.03]: must be in [1e-09, 1000]");
  EXPECT_EQ(errors[2], "kf.nis_gate = -1: must be > 0");
  EXPECT_THROW(KalmanFilter{s}, std::invalid_argument);
}

TEST(KalmanFilter, UninitialisedIsLostFirstMeasurementIsHeldAndAnAgreeingOneInitialises) {
  KalmanFilter kf(randomWalk());
  EXPECT_FALSE(kf.initialized());
  EXPECT_TRUE(kf.lost());
  EXPECT_FALSE(kf.coasting());
  EXPECT_FALSE(kf.predict(kZeroU, kI, 0.1));  // no state to move yet
  EXPECT_EQ(kf.update(std::nullopt).status, KfStatus::kNoMeasurement);
  const Eigen::Vector4d z(0.1, -0.2, 2.0, 0.3);
  const KfResult held = kf.update(z);
  EXPECT_EQ(held.status, KfStatus::kPending);
  EXPECT_TRUE(held.lost);
  EXPECT_FALSE(kf.initialized());
  const KfResult r = kf.update(z);
  EXPECT_EQ(r.status, KfStatus::kInitialized);
  EXPECT_TRUE(std::isnan(r.nis));
  EXPECT_FALSE(r.lost);
  EXPECT_EQ(kf.estimate(), z);
  EXPECT_EQ(kf.covariance(),
            kf.settings().initial_std.array().square().matrix().asDiagonal().toDenseMatrix());
}

// With diagonal P0, Q and R every state is an independent scalar Kalman filter.
// ts = 0.5 s, Q_i = s_i^2 ts, random walk, one predict + update from x0 = z0:
//   i  P0    s    Q      R      P-     S      K       P+ = (1-K)^2 P- + K^2 R   r     x+
//   0  1     2    2      1      3      4      3/4     3/16 + 9/16 = 3/4        1     3/4
//   1  4     1    0.5    0.25   4.5    4.75   18/19   (1/19)^2 4.5 + (18/19)^2/4 = 4.5/19
//                                                                              2     36/19
//   2  0.25  0.5  0.125  0.25   0.375  0.625  3/5     (4/25) 3/8 + (9/25)/4 = 3/20
//                                                                              -1    -3/5
//   3  1     1    0.5    1      1.5    2.5    3/5     (4/25) 3/2 + 9/25 = 3/5
//      theta: x0 = 3, z = -3: r = -6 + 2 pi = 0.2831853..., x+ = 3 + 0.6 r - 2 pi (wrapped)
//   NIS = sum r_i^2 / S_i = 1/4 + 4/4.75 + 1/0.625 + r3^2/2.5.
TEST(KalmanFilter, HandDerivedScalarCaseMatchesTo1e12) {
  KfSettings s = randomWalk();
  s.initial_std << 1.0, 2.0, 0.5, 1.0;
  s.process_noise_std << 2.0, 1.0, 0.5, 1.0;
  s.measurement_noise_std << 1.0, 0.5, 0.5, 1.0;
  s.max_coast_s = 10.0;  // one 0.5 s step must not count as lost
  KalmanFilter kf(s);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 0.0, 3.0));
  kf.predict(kZeroU, kI, 0.5);
  EXPECT_NEAR(kf.covariance()(0, 0), 3.0, 1e-12);
  EXPECT_NEAR(kf.covariance()(1, 1), 4.5, 1e-12);
  EXPECT_NEAR(kf.covariance()(2, 2), 0.375, 1e-12);
  EXPECT_NEAR(kf.covariance()(3, 3), 1.5, 1e-12);

  const KfResult r = kf.update(Eigen::Vector4d(1.0, 2.0, -1.0, -3.0));
  ASSERT_EQ(r.status, KfStatus::kAccepted);
  const double r3 = -6.0 + 2 * kPi;
  const Eigen::Vector4d x_expected(0.75, 36.0 / 19.0, -0.6, 3.0 + 0.6 * r3 - 2 * kPi);
  Eigen::Matrix4d P_expected = Eigen::Matrix4d::Zero();
  P_expected.diagonal() << 0.75, 4.5 / 19.0, 0.15, 0.6;
  EXPECT_LT((kf.estimate() - x_expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((kf.covariance() - P_expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(r.nis, 0.25 + 4.0 / 4.75 + 1.0 / 0.625 + r3 * r3 / 2.5, 1e-12);
  EXPECT_NEAR(r.trace_p, P_expected.trace(), 1e-12);
  EXPECT_EQ(r.estimate, kf.estimate());
  EXPECT_FALSE(r.coasting);
  EXPECT_FALSE(r.lost);
}

// Same decoupling over many steps with intermittent measurements, against an
// independent scalar recursion x += K r, P = (1 - K) P.
TEST(KalmanFilter, DiagonalCaseEqualsFourScalarFiltersOverManySteps) {
  KfSettings s;              // input model
  s.speed_noise_gain = 0.0;  // plain Q = diag(std^2) ts, as in the hand recursion below
  s.initial_std << 0.1, 0.2, 0.3, 0.4;
  s.process_noise_std << 0.3, 0.2, 0.1, 0.5;
  s.measurement_noise_std << 0.05, 0.1, 0.2, 0.3;
  s.nis_gate = 1e6;  // accept everything: this test is about the arithmetic
  KalmanFilter kf(s);
  std::mt19937 gen(7);
  std::normal_distribution<double> n(0.0, 0.1);
  const double ts = 1.0 / 30.0;
  const Eigen::Matrix4d L = Eigen::Vector4d(-0.5, -0.4, -1.0, -1.0).asDiagonal();
  Eigen::Vector4d x(0.1, 0.2, 2.0, 0.1);
  Eigen::Vector4d p = s.initial_std.array().square();
  initialise(kf, x);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector4d u(n(gen), n(gen), n(gen), n(gen));
    kf.predict(u, L, ts);
    for (int i = 0; i < 4; ++i) {
      x[i] += ts * L(i, i) * u[i];
      p[i] += s.process_noise_std[i] * s.process_noise_std[i] * ts;
    }
    if (k % 3 == 2) {
      kf.update(std::nullopt);
      continue;
    }
    const Eigen::Vector4d z = x + Eigen::Vector4d(n(gen), n(gen), n(gen), n(gen)) * 0.1;
    ASSERT_EQ(kf.update(z).status, KfStatus::kAccepted) << "step " << k;
    for (int i = 0; i < 4; ++i) {
      const double r = s.measurement_noise_std[i] * s.measurement_noise_std[i];
      const double K = p[i] / (p[i] + r);
      x[i] += K * (z[i] - x[i]);
      p[i] = (1.0 - K) * p[i];
    }
    ASSERT_LT((kf.estimate() - x).cwiseAbs().maxCoeff(), 1e-12) << "step " << k;
    ASSERT_LT((kf.covariance().diagonal() - p).cwiseAbs().maxCoeff(), 1e-12) << "step " << k;
    Eigen::Matrix4d off = kf.covariance();
    off.diagonal().setZero();
    ASSERT_EQ(off.cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(KalmanFilter, CovarianceGrowsByExactlyQPerCoastedStep) {
  KfSettings s;
  s.speed_noise_gain = 2.0;
  s.yaw_rate_noise_gain = 1.0;
  KalmanFilter kf(s);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  // |v| = |(0.3, 0.4, 0)| = 0.5 -> std x (1 + 2 * 0.5) = 2 on x_n, y_n, a_n;
  // |wz| = 0.5 -> std x 1.5 on theta. Q = diag(0.1^2, 0.1^2, 0.1^2, 0.075^2) ts.
  const Eigen::Vector4d u(0.3, 0.4, 0.0, -0.5);
  const double ts = 0.04;
  const Eigen::Matrix4d Q = kf.processNoise(u, ts);
  Eigen::Matrix4d Q_hand = Eigen::Matrix4d::Zero();
  Q_hand.diagonal() << 0.01 * ts, 0.01 * ts, 0.01 * ts, 0.075 * 0.075 * ts;
  EXPECT_LT((Q - Q_hand).cwiseAbs().maxCoeff(), 1e-15);

  for (int k = 0; k < 10; ++k) {
    const Eigen::Matrix4d before = kf.covariance();
    kf.predict(u, paperL(kf.estimate(), 2.0), ts);
    const KfResult r = kf.update(std::nullopt);
    EXPECT_EQ(r.status, KfStatus::kNoMeasurement);
    EXPECT_TRUE(r.coasting);
    EXPECT_TRUE(std::isnan(r.nis));
    const Eigen::Matrix4d expected = before + Q;
    EXPECT_EQ(kf.covariance(), expected) << "step " << k;  // bit-exact
    EXPECT_NEAR(r.trace_p, expected.trace(), 1e-15);
  }
}

// Q(ts, u) of the header: s_i = process_noise_std_i (1 + speed_noise_gain |v|) for
// x_n, y_n, a_n and s_3 = process_noise_std_3 (1 + yaw_rate_noise_gain |wz|) for theta,
// on a command whose speed and yaw rate differ (1 m/s and 0.25 rad/s), with gains that
// differ too, so that each term can only come from its own input and gain.
TEST(KalmanFilter, ProcessNoiseScalesThetaWithTheYawRateAndTheRestWithTheSpeed) {
  KfSettings s;
  s.process_noise_std = Eigen::Vector4d(0.05, 0.04, 0.03, 0.02);
  s.speed_noise_gain = 0.5;
  s.yaw_rate_noise_gain = 4.0;
  const KalmanFilter kf(s);
  const double ts = 0.05;
  // |(0.6, 0, -0.8)| = 1 -> x 1.5;  |wz| = 0.25 -> x 2.
  Eigen::Matrix4d want = Eigen::Matrix4d::Zero();
  want.diagonal() << 0.075 * 0.075 * ts, 0.06 * 0.06 * ts, 0.045 * 0.045 * ts, 0.04 * 0.04 * ts;
  EXPECT_LT(
      (kf.processNoise(Eigen::Vector4d(0.6, 0.0, -0.8, -0.25), ts) - want).cwiseAbs().maxCoeff(),
      1e-15);
  // Yaw rate alone leaves x_n, y_n, a_n at their base std; speed alone leaves theta.
  want.diagonal() << 0.05 * 0.05 * ts, 0.04 * 0.04 * ts, 0.03 * 0.03 * ts, 0.06 * 0.06 * ts;
  EXPECT_LT((kf.processNoise(Eigen::Vector4d(0.0, 0.0, 0.0, 0.5), ts) - want).cwiseAbs().maxCoeff(),
            1e-15);
  want.diagonal() << 0.1 * 0.1 * ts, 0.08 * 0.08 * ts, 0.06 * 0.06 * ts, 0.02 * 0.02 * ts;
  EXPECT_LT((kf.processNoise(Eigen::Vector4d(0.0, 2.0, 0.0, 0.0), ts) - want).cwiseAbs().maxCoeff(),
            1e-15);
}

TEST(KalmanFilter, InputModelMovesByTsLuAndRandomWalkDoesNot) {
  const Eigen::Vector4d z(0.05, -0.1, 2.0, 0.2);
  const Eigen::Vector4d u(0.5, -0.2, 0.1, 0.3);
  const Eigen::Matrix4d L = paperL(z, 2.0);
  const double ts = 0.1;
  // L u = (0.25 - 0.03, -0.1 - 0.015, 0.05, -0.3) = (0.22, -0.115, 0.05, -0.3)
  const Eigen::Vector4d moved = z + ts * Eigen::Vector4d(0.22, -0.115, 0.05, -0.3);

  KalmanFilter input{KfSettings{}};
  initialise(input, z);
  EXPECT_TRUE(input.predict(u, L, ts));
  EXPECT_LT((input.estimate() - moved).cwiseAbs().maxCoeff(), 1e-15);

  KalmanFilter walk(randomWalk());
  initialise(walk, z);
  EXPECT_FALSE(walk.predict(u, L, ts));
  EXPECT_EQ(walk.estimate(), z);
  // Same process noise either way.
  EXPECT_EQ(walk.covariance(), input.covariance());

  // A non-finite interaction matrix (e.g. a_n = NaN) never poisons the state.
  Eigen::Matrix4d bad = L;
  bad(2, 2) = std::nan("");
  const Eigen::Vector4d before = input.estimate();
  EXPECT_FALSE(input.predict(u, bad, ts));
  EXPECT_EQ(input.estimate(), before);
  EXPECT_TRUE(input.covariance().allFinite());
  // ts <= 0 does nothing at all.
  const Eigen::Matrix4d P = input.covariance();
  EXPECT_FALSE(input.predict(u, L, 0.0));
  EXPECT_FALSE(input.predict(u, L, -0.1));
  EXPECT_EQ(input.covariance(), P);
}

TEST(KalmanFilter, PlantedOutlierIsRejectedAndNormalMeasurementIsNot) {
  const Eigen::Vector4d q(0.0, 0.0, 2.0, 0.0);
  const double ts = 1.0 / 30.0;
  KalmanFilter kf = settledAt(q, ts);
  // One-sigma measurement: NIS ~ 1 per component at most.
  const Eigen::Vector4d normal = q + kf.settings().measurement_noise_std;
  const KfResult ok = kf.step(kZeroU, kI, ts, normal);
  EXPECT_EQ(ok.status, KfStatus::kAccepted);
  EXPECT_LT(ok.nis, kf.settings().nis_gate);

  // One corner displaced: x_n off by 0.2 m, 20 sigma.
  const Eigen::Vector4d before = kf.estimate();
  const Eigen::Matrix4d P_pred = kf.covariance() + kf.processNoise(kZeroU, ts);
  const KfResult bad = kf.step(kZeroU, kI, ts, q + Eigen::Vector4d(0.2, 0.0, 0.0, 0.0));
  EXPECT_EQ(bad.status, KfStatus::kRejected);
  EXPECT_GT(bad.nis, 100.0);  // 20 sigma: huge, yet one measurement moves nothing
  EXPECT_EQ(kf.estimate(), before);
  EXPECT_EQ(kf.covariance(), P_pred);  // prediction kept, no update
  EXPECT_TRUE(bad.coasting);
  EXPECT_FALSE(bad.lost);

  // The next good measurement is accepted again.
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q).status, KfStatus::kAccepted);
}

// The gate is closed: NIS <= nis_gate is fused, only NIS > nis_gate is rejected. With
// R = 0.375^2 and P0 = 0.5^2 per component, S = 0.625^2 exactly, so an innovation of
// 1.25 in x_n gives NIS = (1.25 / 0.625)^2 = 4 exactly, on a gate of 4.
TEST(KalmanFilter, AMeasurementExactlyOnTheGateIsFused) {
  KfSettings s = randomWalk();
  s.measurement_noise_std.setConstant(0.375);
  s.initial_std.setConstant(0.5);
  s.nis_gate = 4.0;
  KalmanFilter kf(s);
  const Eigen::Vector4d z(0.0, 0.0, 2.0, 0.0);
  initialise(kf, z);
  const KfResult on = kf.update(z + Eigen::Vector4d(1.25, 0.0, 0.0, 0.0));
  EXPECT_EQ(on.nis, 4.0);
  EXPECT_EQ(on.status, KfStatus::kAccepted);
  KalmanFilter other(s);
  initialise(other, z);
  const KfResult over = other.update(z + Eigen::Vector4d(1.25, 1e-3, 0.0, 0.0));
  EXPECT_GT(over.nis, 4.0);
  EXPECT_EQ(over.status, KfStatus::kRejected);
}

TEST(KalmanFilter, GivenAPersistentJumpThenTheSecondAgreeingMeasurementReinitialises) {
  const Eigen::Vector4d q(0.0, 0.0, 2.0, 0.0);
  const double ts = 1.0 / 30.0;
  KalmanFilter kf = settledAt(q, ts);
  kf.step(kZeroU, kI, ts, std::nullopt);  // one frame without detection
  // GIVEN the measurements jump (e.g. the prediction drifted during a dropout):
  const Eigen::Vector4d far = q + Eigen::Vector4d(0.3, 0.0, 0.0, 0.0);
  const KfResult first = kf.step(kZeroU, kI, ts, far);
  // THEN the first one is only held (it could be an outlier) ...
  EXPECT_EQ(first.status, KfStatus::kRejected);
  EXPECT_GT(first.nis, kf.settings().nis_gate);
  EXPECT_EQ(kf.estimate(), q);
  // ... and a second one that agrees with it restarts the filter there.
  const KfResult second = kf.step(kZeroU, kI, ts, far + Eigen::Vector4d(0.005, 0, 0, 0));
  EXPECT_EQ(second.status, KfStatus::kReinitialized);
  EXPECT_LT((kf.estimate() - far).norm(), 0.01);
  EXPECT_FALSE(kf.coasting());

  // A lone 5-sigma measurement is rejected and the next normal one is fused.
  for (int k = 0; k < 30; ++k) kf.step(kZeroU, kI, ts, far);
  // S(0, 0) of the next step: P + Q(ts) + R.
  const double sigma = std::sqrt(kf.covariance()(0, 0) + kf.processNoise(kZeroU, ts)(0, 0) +
                                 kf.measurementNoise()(0, 0));
  const KfResult mid = kf.step(kZeroU, kI, ts, far + Eigen::Vector4d(5.0 * sigma, 0, 0, 0));
  EXPECT_NEAR(mid.nis, 25.0, 1e-9);
  EXPECT_EQ(mid.status, KfStatus::kRejected);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, far).status, KfStatus::kAccepted);
}

TEST(KalmanFilter, GivenTwoDifferentOutliersInARowThenNeitherMovesTheFilter) {
  const Eigen::Vector4d q(0.0, 0.0, 2.0, 0.0);
  const double ts = 1.0 / 30.0;
  KalmanFilter kf = settledAt(q, ts);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q + Eigen::Vector4d(0.3, 0, 0, 0)).status, KfStatus::kRejected);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q + Eigen::Vector4d(0, -0.3, 0, 0)).status,
            KfStatus::kRejected);
  EXPECT_LT((kf.estimate() - q).norm(), 1e-3);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q).status, KfStatus::kAccepted);
}

TEST(KalmanFilter, LostAfterMaxCoastAndClearedByNextMeasurement) {
  KalmanFilter kf{KfSettings{}};  // max_coast_s = 0.5
  const double ts = 1.0 / 30.0;
  const Eigen::Vector4d q(0.1, 0.0, 2.0, 0.0);
  initialise(kf, q);
  for (int k = 1; k <= 14; ++k) {
    const KfResult r = kf.step(kZeroU, kI, ts, std::nullopt);
    EXPECT_TRUE(r.coasting);
    EXPECT_FALSE(r.lost) << "frame " << k;  // 14/30 s < 0.5 s
  }
  const KfResult r15 = kf.step(kZeroU, kI, ts, std::nullopt);  // 15/30 s = 0.5 s
  EXPECT_TRUE(r15.lost);
  EXPECT_TRUE(kf.lost());
  EXPECT_NEAR(kf.timeSinceMeasurement(), 0.5, 1e-12);

  // Far away on reacquisition: the stale prior is not used; the first detection is held
  // and an agreeing second one re-initialises there.
  const Eigen::Vector4d z = q + Eigen::Vector4d(0.5, 0.5, 0.5, 0.5);
  const KfResult held = kf.step(kZeroU, kI, ts, z);
  EXPECT_EQ(held.status, KfStatus::kPending);
  EXPECT_TRUE(held.lost);
  const KfResult back = kf.step(kZeroU, kI, ts, z);
  EXPECT_EQ(back.status, KfStatus::kInitialized);
  EXPECT_FALSE(back.lost);
  EXPECT_FALSE(back.coasting);
  EXPECT_EQ(kf.estimate(), z);
  EXPECT_EQ(kf.timeSinceMeasurement(), 0.0);
}

TEST(KalmanFilter, RejectedMeasurementsDoNotResetTheCoastClock) {
  KfSettings s = randomWalk();
  s.max_coast_s = 0.2;
  KalmanFilter kf(s);
  const double ts = 0.05;
  const Eigen::Vector4d q(0.0, 0.0, 2.0, 0.0);
  initialise(kf, q);
  // Outliers that never agree with each other (alternating sides): never fused.
  const Eigen::Vector4d a(0.4, 0.0, 2.0, 0.0), b(-0.4, 0.0, 2.0, 0.0);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(kf.step(kZeroU, kI, ts, k % 2 ? b : a).status, KfStatus::kRejected);
    EXPECT_FALSE(kf.lost());
  }
  // 4 x 0.05 = 0.2 s without an accepted measurement: lost; this one (b, unlike the held
  // a) is only held in turn.
  const KfResult r = kf.step(kZeroU, kI, ts, b);
  EXPECT_TRUE(kf.lost());
  EXPECT_EQ(r.status, KfStatus::kPending);
  EXPECT_EQ(kf.estimate(), q);
}

TEST(KalmanFilter, TheHeldMeasurementIsPredictedForwardWithTheCommand) {
  KfSettings s;  // input model
  s.speed_noise_gain = 0.0;
  KalmanFilter kf(s);
  const Eigen::Vector4d z0(0.0, 0.0, 2.0, 0.0);
  const Eigen::Matrix4d L = -Eigen::Matrix4d::Identity();
  const Eigen::Vector4d u(0.0, 0.0, 3.0, 0.0);  // a_n falls by ts * 3 = 0.3 over 0.1 s
  EXPECT_EQ(kf.update(z0).status, KfStatus::kPending);
  kf.predict(u, L, 0.1);
  // Where the vehicle went: agrees with the held measurement moved by ts L u (0.3 = 15
  // sigma of R away from where it was held).
  EXPECT_EQ(kf.update(z0 + Eigen::Vector4d(0.0, 0.0, -0.3, 0.0)).status, KfStatus::kInitialized);
  EXPECT_NEAR(kf.estimate()[2], 1.7, 1e-12);
  EXPECT_STREQ(toString(KfStatus::kPending), "pending");
}

// The held measurement's covariance grows like the state's, R + sum Q, while it waits.
// GIVEN a measurement held for 1 s of random-walk prediction, WHEN the next one differs
// from it by d in x_n, THEN it agrees (initialises) iff d^2 / (R + (R + 1 s * q^2)) is
// within the gate: checked at 0.9 and 1.1 times the gate (held at R alone, the 0.9 case
// would be 14 times over it).
TEST(KalmanFilter, TheHeldMeasurementsCovarianceGrowsByQWhileItWaits) {
  const KfSettings s = randomWalk();
  const double ts = 1.0 / 30.0;
  const double r0 = s.measurement_noise_std[0], q0 = s.process_noise_std[0];
  const double var = 2.0 * r0 * r0 + 30.0 * ts * q0 * q0;
  const Eigen::Vector4d z(0.05, -0.02, 2.0, 0.1);
  for (const double ratio : {0.9, 1.1}) {
    KalmanFilter kf(s);
    ASSERT_EQ(kf.update(z).status, KfStatus::kPending);
    for (int k = 0; k < 30; ++k)
      ASSERT_EQ(kf.step(kZeroU, kI, ts, std::nullopt).status, KfStatus::kNoMeasurement);
    const Eigen::Vector4d later = z + Eigen::Vector4d(std::sqrt(ratio * s.nis_gate * var), 0, 0, 0);
    const KfResult r = kf.update(later);
    if (ratio < 1.0) {
      EXPECT_EQ(r.status, KfStatus::kInitialized);
      EXPECT_EQ(kf.estimate(), later);
    } else {
      EXPECT_EQ(r.status, KfStatus::kPending);
      EXPECT_FALSE(kf.initialized());
    }
  }
}

TEST(KalmanFilter, GivenAnOutlierFirstThenItNeverInitialisesTheFilter) {
  KalmanFilter kf(randomWalk());
  const Eigen::Vector4d good(0.0, 0.0, 2.0, 0.0), outlier(0.4, 0.0, 2.0, 0.0);
  EXPECT_EQ(kf.update(outlier).status, KfStatus::kPending);
  EXPECT_EQ(kf.step(kZeroU, kI, 0.05, good).status, KfStatus::kPending);  // disagrees
  EXPECT_FALSE(kf.initialized());
  EXPECT_EQ(kf.step(kZeroU, kI, 0.05, good).status, KfStatus::kInitialized);
  EXPECT_EQ(kf.estimate(), good);
  EXPECT_EQ(kf.step(kZeroU, kI, 0.05, outlier).status, KfStatus::kRejected);
  EXPECT_EQ(kf.step(kZeroU, kI, 0.05, good).status, KfStatus::kAccepted);
}

TEST(KalmanFilter, ZeroMaxCoastIsLostOnFirstMissedFrame) {
  KfSettings s;
  s.max_coast_s = 0.0;
  KalmanFilter kf(s);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  EXPECT_FALSE(kf.lost());
  EXPECT_TRUE(kf.step(kZeroU, kI, 0.033, std::nullopt).lost);
}

TEST(KalmanFilter, NonFiniteMeasurementIsRejectedNeverInitialises) {
  KalmanFilter kf{KfSettings{}};
  const Eigen::Vector4d nan_z(0.0, std::nan(""), 2.0, 0.0);
  EXPECT_EQ(kf.update(nan_z).status, KfStatus::kRejected);
  EXPECT_FALSE(kf.initialized());
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  EXPECT_EQ(kf.step(kZeroU, kI, 0.03, nan_z).status, KfStatus::kRejected);
  EXPECT_TRUE(kf.estimate().allFinite());
}

TEST(KalmanFilter, ThetaInnovationWrapsAcrossPi) {
  KalmanFilter kf(randomWalk());
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, kPi - 0.01));
  // -pi + 0.01 is 0.02 rad away, not 2 pi - 0.02.
  const KfResult r = kf.step(kZeroU, kI, 0.03, Eigen::Vector4d(0.0, 0.0, 2.0, -kPi + 0.01));
  EXPECT_EQ(r.status, KfStatus::kAccepted);
  EXPECT_LT(r.nis, 1.0);
  EXPECT_GT(std::abs(kf.estimate()[3]), kPi - 0.02);
}

// A long intermittent run with a tiny R stays exactly symmetric and positive definite.
// (With A = I and diagonal P0, Q and R, P stays diagonal, and with the optimal gain the
// Joseph and the short (I - K)P forms agree in exact arithmetic: this run does not tell
// them apart; the next test does.)
TEST(KalmanFilter, CovarianceStaysSymmetricPositiveDefiniteOverALongIntermittentRun) {
  KfSettings s;
  s.measurement_noise_std << 1e-4, 1e-4, 1e-4, 1e-4;  // tiny R: K ~ I
  s.initial_std << 10.0, 10.0, 10.0, 10.0;
  s.speed_noise_gain = 1.0;
  s.nis_gate = 1e12;
  KalmanFilter kf(s);
  std::mt19937 gen(42);
  std::normal_distribution<double> n(0.0, 1.0);
  std::bernoulli_distribution detect(0.7);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  for (int k = 0; k < 5000; ++k) {
    const Eigen::Vector4d u(0.5 * n(gen), 0.5 * n(gen), 0.5 * n(gen), 0.3 * n(gen));
    Eigen::Matrix4d L;  // a full, non-symmetric interaction matrix
    for (int i = 0; i < 16; ++i) L(i) = 0.5 * n(gen);
    std::optional<Eigen::Vector4d> z;
    if (detect(gen)) z = kf.estimate() + 1e-4 * Eigen::Vector4d(n(gen), n(gen), n(gen), n(gen));
    kf.step(u, L, 1.0 / 30.0, z);
    const Eigen::Matrix4d& P = kf.covariance();
    ASSERT_EQ((P - P.transpose()).cwiseAbs().maxCoeff(), 0.0) << "step " << k;
    const double min_eig = Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(P).eigenvalues()[0];
    ASSERT_GT(min_eig, 0.0) << "step " << k;
  }
}

// GIVEN a vague prior (P = 1e10 .. 1e6) and a precise measurement (R = 1e-10 .. 1e-8),
// WHEN it is fused, THEN the posterior variance is the exact p r / (p + r) ~ r to 1e-9
// and P stays positive definite. In floating point p + r rounds to p, so K rounds to
// (nearly) 1: the short form (1 - K) p cancels catastrophically (measured: -2e-6, 0, 0 and
// 0.08 % off for these four components, the first one no longer positive), while the
// Joseph form (1 - K)^2 p + K^2 r keeps r.
TEST(KalmanFilter, GivenAVaguePriorAndAPreciseMeasurementThenThePosteriorVarianceIsExactNotZero) {
  KfSettings s = randomWalk();
  s.initial_std << 1e3, 1e3, 1e3, 1e3;                // the largest the settings admit
  s.measurement_noise_std << 1e-6, 5e-7, 2e-6, 1e-6;  // variance ratios 2.5e17 .. 4e18
  s.nis_gate = 1e12;
  s.max_coast_s = 10.0;
  KalmanFilter kf(s);
  const Eigen::Vector4d z(0.1, -0.2, 2.0, 0.3);
  initialise(kf, z);
  const Eigen::Vector4d p = kf.covariance().diagonal();
  const Eigen::Vector4d r = kf.measurementNoise().diagonal();
  const KfResult out = kf.update(z + Eigen::Vector4d(1e-5, -1e-5, 2e-5, 1e-5));
  ASSERT_EQ(out.status, KfStatus::kAccepted);
  for (int i = 0; i < 4; ++i) {
    const double exact = p[i] * r[i] / (p[i] + r[i]);
    EXPECT_NEAR(kf.covariance()(i, i), exact, 1e-9 * exact) << "component " << i;
  }
  EXPECT_EQ(Eigen::LLT<Eigen::Matrix4d>(kf.covariance()).info(), Eigen::Success);
  // The filter goes on sensibly: one more predict + update stays positive definite.
  kf.predict(kZeroU, kI, 1.0 / 30.0);
  ASSERT_EQ(kf.update(z).status, KfStatus::kAccepted);
  EXPECT_EQ(Eigen::LLT<Eigen::Matrix4d>(kf.covariance()).info(), Eigen::Success);
}

struct LoopOutcome {
  double worst_coast_error{0.0};  // max |x_hat - q| while coasting
  double final_error{0.0};        // |q - q*| at the end
  bool ever_lost{false};
};

// An IBVS-like loop u = -0.8 L^-1 (x_hat - q*) fed by the estimate; the world moves
// exactly as the input model says (q += ts L u), detections carry the filter's R noise
// and drop out for 9 frames (0.3 s) from frame 60, mid-approach.
LoopOutcome runLoop(const KfSettings& s) {
  KalmanFilter kf(s);
  std::mt19937 gen(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const double ts = 1.0 / 30.0;
  const Eigen::Vector4d q_star(0.0, 0.0, 1.0, 0.0);
  Eigen::Vector4d q(0.3, -0.2, 2.5, 0.3);
  const Eigen::Vector4d sd = s.measurement_noise_std;
  Eigen::Vector4d u = Eigen::Vector4d::Zero();
  Eigen::Matrix4d L = paperL(q, q[2]);
  LoopOutcome out;
  for (int k = 0; k < 300; ++k) {
    q += ts * L * u;  // the world moves under last frame's command
    const bool dropout = k >= 60 && k < 69;
    std::optional<Eigen::Vector4d> z;
    if (!dropout) z = q + sd.cwiseProduct(Eigen::Vector4d(n(gen), n(gen), n(gen), n(gen)));
    const KfResult r = kf.step(u, L, ts, z);
    out.ever_lost = out.ever_lost || (kf.initialized() && r.lost);
    if (dropout) out.worst_coast_error = std::max(out.worst_coast_error, (r.estimate - q).norm());
    if (!kf.initialized()) continue;  // first detection held: hover (u = 0)
    L = paperL(r.estimate, r.estimate[2]);
    u = -0.8 * L.inverse() * (r.estimate - q_star);
  }
  out.final_error = (q - q_star).norm();
  return out;
}

// GIVEN the model the filter assumes and noisy detections, WHEN detections drop out for
// 0.3 s (< max_coast_s) mid-approach, THEN the filter coasts without being declared lost,
// its prediction stays within 0.05 of the truth, and the loop still converges.
TEST(KalmanFilterClosedLoop, GivenShortDropoutWhenServoingThenPredictionTracksTruth) {
  const LoopOutcome out = runLoop(KfSettings{});
  EXPECT_FALSE(out.ever_lost);
  EXPECT_LT(out.worst_coast_error, 0.05);
  EXPECT_LT(out.final_error, 0.05);
}

// GIVEN the same loop and dropout, WHEN the filter uses the paper's random walk instead
// of the commanded input, THEN its estimate freezes while the vehicle moves, so the
// coasting error is several times larger than with the input model.
TEST(KalmanFilterClosedLoop, GivenShortDropoutWhenRandomWalkThenCoastErrorIsLarger) {
  const LoopOutcome input = runLoop(KfSettings{});
  const LoopOutcome walk = runLoop(randomWalk());
  EXPECT_GT(walk.worst_coast_error, 3.0 * input.worst_coast_error);
}

}  // namespace
}  // namespace tcmpc::estimation
