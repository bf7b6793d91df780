#include "tcmpc/estimation/kalman_filter.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <vector>

#include "tcmpc/common/angles.h"

namespace tcmpc::estimation {
namespace {

using common::kPi;
const Eigen::Vector4d kZeroU = Eigen::Vector4d::Zero();
const Eigen::Matrix4d kI = Eigen::Matrix4d::Identity();

template <class M>
double maxAbs(const Eigen::MatrixBase<M>& m) {
  return m.cwiseAbs().maxCoeff();
}

// The filter's defaults before the tracking error became a state (white tracking error,
// no motion noise, no adaptive noise, the chi-square 99 % gate): the settings the hand
// derivations and the behaviour tests below are written for; tests of the newer models
// switch them on themselves.
KfSettings whiteModelDefaults() {
  KfSettings s;
  s.tracking_error = TrackingError::kWhite;
  s.velocity_noise_std << 0.077, 0.061, 0.015, 0.001;
  s.tracking_error_std << 0.015, 0.015, 0.005, 0.0005;
  s.tracking_error_gain << 0.25, 0.25, 0.15, 0.0;
  s.process_noise_std << 0.003, 0.003, 0.003, 0.01;
  s.motion_noise_fraction = 0.0;
  s.adaptive_noise_time_s = 0.0;
  s.adaptive_noise_min = 1.0;
  s.pixel_noise_std = 0.075;
  s.pixel_noise_scale.setOnes();
  s.detector_error_std = 0.0;
  s.nis_gate = 13.28;
  return s;
}

KfSettings randomWalk() {
  KfSettings s = whiteModelDefaults();
  s.model = KfModel::kRandomWalk;
  return s;
}

// R = diag(measurement_noise_std^2) at every frame and P0 = diag(initial_std^2).
KfSettings fixedNoise(KfSettings s = whiteModelDefaults()) {
  s.measurement_noise = MeasurementNoise::kFixed;
  return s;
}

// The input model with a vehicle that flies the command at once (tau = 0): q += ts L_u u.
KfSettings instantVehicle(KfSettings s = whiteModelDefaults()) {
  s.velocity_lag_s.setZero();
  return s;
}

// The tracking error as white noise (no state b): Q = ts^2 L Qv L' + ts Qw exactly, the
// arithmetic the tests below check by hand.
KfSettings whiteTrackingError(KfSettings s = whiteModelDefaults()) {
  s.tracking_error = TrackingError::kWhite;
  return s;
}

// A level, centred view at ~2 m: the paper's L (docs/paper.md), good enough for a model.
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

// The first-order vehicle of KfSettings, one input: v(t) = u + (v0 - u) exp(-t / tau), t
// from the start of the command (tau = 0: v = u at once) ...
double lagVelocity(double u, double v0, double tau, double t) {
  return tau > 0.0 ? u + (v0 - u) * std::exp(-t / tau) : u;
}
// ... and int_t0^t1 v dt.
double lagIntegral(double u, double v0, double tau, double t0, double t1) {
  double w = u * (t1 - t0);
  if (tau > 0.0) w += (v0 - u) * tau * (std::exp(-t0 / tau) - std::exp(-t1 / tau));
  return w;
}

// A known command sequence that changes every frame (a drift, slow sines in time and a
// +-0.05 flip from one frame to the next, so that neighbouring commands differ): command j
// (u_j with L_j) is sent at t = j ts, the vehicle starts at rest, and v0_j is its velocity
// when command j starts.
struct CommandLog {
  double ts{0.0};
  Eigen::Vector4d tau{Eigen::Vector4d::Zero()};
  std::vector<Eigen::Vector4d> u;
  std::vector<Eigen::Vector4d> v0;
  std::vector<Eigen::Matrix4d> L;

  CommandLog(int frames, double ts_in, const Eigen::Vector4d& tau_in) : ts(ts_in), tau(tau_in) {
    Eigen::Vector4d v = Eigen::Vector4d::Zero();
    for (int j = 0; j < frames; ++j) {
      const double t = j * ts, flip = j % 2 == 0 ? 0.05 : -0.05;
      u.push_back(Eigen::Vector4d(
          0.3 + 0.2 * std::sin(3.0 * t) + flip, -0.2 + 0.15 * std::cos(5.0 * t) - flip,
          0.1 + 0.05 * std::sin(7.0 * t) + flip, 0.3 * std::sin(4.0 * t) + flip));
      L.push_back(
          paperL(Eigen::Vector4d(0.1 * std::sin(2.0 * t) + flip, 0.05 * std::cos(3.0 * t), 0, 0),
                 1.5 + 0.2 * std::sin(t) + flip));
      v0.push_back(v);
      for (int i = 0; i < 4; ++i) v[i] = lagVelocity(u.back()[i], v[i], tau[i], ts);
    }
  }

  // L_j int v dt over [f0 ts, f1 ts] of command j (f0, f1 fractions of its frame); nothing
  // for j < 0 (before the filter's first predict, no command is known).
  Eigen::Vector4d motion(int j, double f0 = 0.0, double f1 = 1.0) const {
    if (j < 0) return Eigen::Vector4d::Zero();
    Eigen::Vector4d w;
    for (int i = 0; i < 4; ++i) w[i] = lagIntegral(u[j][i], v0[j][i], tau[i], f0 * ts, f1 * ts);
    return L[j] * w;
  }
};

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
  s.latency_s = 0.6;
  const auto errors = common::validate(s, "kf");
  ASSERT_EQ(errors.size(), 4u);
  EXPECT_EQ(errors[0], "kf.model = 9: must be one of input, random_walk, feature_rate");
  EXPECT_EQ(errors[1],
            "kf.measurement_noise_std = [0.01, 0.01, 0, 0.03]: must be in [1e-09, 1000]");
  EXPECT_EQ(errors[2], "kf.latency_s = 0.6: must be in [0, 0.5]");
  EXPECT_EQ(errors[3], "kf.nis_gate = -1: must be > 0");
  EXPECT_THROW(KalmanFilter{s}, std::invalid_argument);
}

TEST(KalmanFilter, UninitialisedIsLostFirstMeasurementIsHeldAndAnAgreeingOneInitialises) {
  KfSettings s = fixedNoise(randomWalk());
  s.initial_std << 0.02, 0.03, 0.04, 0.05;  // unlike R, so P0 can only come from here
  KalmanFilter kf(s);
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
// ts = 0.5 s, Q_i = s_i^2 ts (velocity_noise_std = 0), random walk, one predict + update
// from x0 = z0:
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
  KfSettings s = fixedNoise(randomWalk());
  s.initial_std << 1.0, 2.0, 0.5, 1.0;
  s.velocity_noise_std.setZero();  // Q = ts diag(process_noise_std^2), as in the table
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
// independent scalar recursion x += ts L_ii u_i, p += ts^2 L_ii^2 sv_i^2 + ts sw_i^2,
// x += K r, P = (1 - K) P (a diagonal L keeps Q, and so P, diagonal).
TEST(KalmanFilter, DiagonalCaseEqualsFourScalarFiltersOverManySteps) {
  KfSettings s = whiteTrackingError(fixedNoise(instantVehicle()));  // x += ts L u
  s.initial_std << 0.1, 0.2, 0.3, 0.4;
  s.velocity_noise_std << 0.2, 0.1, 0.3, 0.05;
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
      const double sv = s.velocity_noise_std[i], sw = s.process_noise_std[i];
      p[i] += ts * ts * L(i, i) * L(i, i) * sv * sv + sw * sw * ts;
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
  KfSettings s = whiteTrackingError();
  s.velocity_noise_std << 0.2, 0.1, 0.05, 0.3;
  s.process_noise_std << 0.01, 0.02, 0.03, 0.04;
  KalmanFilter kf(s);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  // At q = (0, 0, 2, 0), L = diag(0.5, 0.5, 0.5, -1):
  // Q = ts^2 diag(0.25 * 0.04, 0.25 * 0.01, 0.25 * 0.0025, 0.09) + ts diag(1, 4, 9, 16) 1e-4.
  const Eigen::Vector4d u(0.3, 0.4, 0.0, -0.5);
  const double ts = 0.04;
  Eigen::Matrix4d Q_hand = Eigen::Matrix4d::Zero();
  Q_hand.diagonal() << ts * ts * 0.01 + ts * 1e-4, ts * ts * 0.0025 + ts * 4e-4,
      ts * ts * 0.000625 + ts * 9e-4, ts * ts * 0.09 + ts * 16e-4;
  EXPECT_LT((kf.processNoise(paperL(kf.estimate(), 2.0), ts) - Q_hand).cwiseAbs().maxCoeff(),
            1e-15);

  for (int k = 0; k < 10; ++k) {
    const Eigen::Matrix4d before = kf.covariance();
    const Eigen::Matrix4d L = paperL(kf.estimate(), 2.0);  // changes as the state moves
    const Eigen::Matrix4d Q = kf.processNoise(L, ts);
    kf.predict(u, L, ts);
    const KfResult r = kf.update(std::nullopt);
    EXPECT_EQ(r.status, KfStatus::kNoMeasurement);
    EXPECT_TRUE(r.coasting);
    EXPECT_TRUE(std::isnan(r.nis));
    const Eigen::Matrix4d expected = before + Q;
    EXPECT_EQ(kf.covariance(), expected) << "step " << k;  // bit-exact
    EXPECT_NEAR(r.trace_p, expected.trace(), 1e-15);
  }
}

// Q(ts) = ts^2 L_u diag(sv^2) L_u' + ts diag(sw^2) of the header, by hand, for a
// non-diagonal, non-symmetric L_u (so that L' D L or D alone give other numbers) and
// ts = 0.1 (so that swapping ts and ts^2 does too). L_u = paperL at q = (1, 2), Z = 1:
//   rows (1, 0, 0, 2), (0, 1, 0, -1), (0, 0, 1, 0), (0, 0, 0, -1);  d = sv^2, w = sw^2:
//   L D L' = [d0 + 4 d3, -2 d3, 0, -2 d3; -2 d3, d1 + d3, 0, d3; 0, 0, d2, 0; -2 d3, d3, 0, d3]
//   sv = (0.1, 0.2, 0.3, 0.5): d = (0.01, 0.04, 0.09, 0.25);
//   sw = (0.05, 0.04, 0.03, 0.02): w = (25, 16, 9, 4) 1e-4.
//   Q00 = 0.01 (0.01 + 1) + 0.1 25e-4 = 0.01035     Q01 = Q03 = 0.01 (-0.5) = -0.005
//   Q11 = 0.01 (0.04 + 0.25) + 0.1 16e-4 = 0.00306  Q13 = 0.01 0.25 = 0.0025
//   Q22 = 0.01 0.09 + 0.1 9e-4 = 0.00099            Q33 = 0.01 0.25 + 0.1 4e-4 = 0.00254
TEST(KalmanFilter, ProcessNoiseIsTheVelocityErrorThroughLuPlusARandomWalk) {
  KfSettings s = whiteModelDefaults();
  s.velocity_noise_std << 0.1, 0.2, 0.3, 0.5;
  s.process_noise_std << 0.05, 0.04, 0.03, 0.02;
  const KalmanFilter kf(s);
  const double ts = 0.1;
  const Eigen::Matrix4d L = paperL(Eigen::Vector4d(1.0, 2.0, 1.0, 0.0), 1.0);
  Eigen::Matrix4d want;
  want << 0.01035, -0.005, 0.0, -0.005,  //
      -0.005, 0.00306, 0.0, 0.0025,      //
      0.0, 0.0, 0.00099, 0.0,            //
      -0.005, 0.0025, 0.0, 0.00254;
  const Eigen::Matrix4d Q = kf.processNoise(L, ts);
  EXPECT_LT((Q - want).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(Q, Q.transpose());
  // Without a velocity error only the random walk is left: Q = ts diag(sw^2), whatever L.
  s.velocity_noise_std.setZero();
  want = s.process_noise_std.array().square().matrix().asDiagonal();
  EXPECT_LT((KalmanFilter(s).processNoise(L, ts) - ts * want).cwiseAbs().maxCoeff(), 1e-18);
}

TEST(KalmanFilter, InputModelMovesByTsLuAndRandomWalkDoesNot) {
  const Eigen::Vector4d z(0.05, -0.1, 2.0, 0.2);
  const Eigen::Vector4d u(0.5, -0.2, 0.1, 0.3);
  const Eigen::Matrix4d L = paperL(z, 2.0);
  const double ts = 0.1;
  // L u = (0.25 - 0.03, -0.1 - 0.015, 0.05, -0.3) = (0.22, -0.115, 0.05, -0.3)
  const Eigen::Vector4d moved = z + ts * Eigen::Vector4d(0.22, -0.115, 0.05, -0.3);

  KalmanFilter input(whiteTrackingError(instantVehicle()));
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

// GIVEN the lagged vehicle at rest and a constant command u from t = 0, THEN after n
// predicts (t = n ts) q has moved by L_u (u t - u tau (1 - exp(-t / tau))) per input, the
// closed form of int_0^t v however t is cut into frames, and modelVelocity() is
// u + (0 - u) exp(-t / tau). A filter initialised only at t1 = 10 ts moves by the integral
// from t1 on (its vehicle model ran while it was uninitialised). WHEN the command then
// stops, v decays from v1 as v1 exp(-t / tau) and q coasts on by L_u v1 tau (1 - exp(-t / tau)).
TEST(KalmanFilter, GivenAConstantCommandFromRestThenTheStateFollowsTheClosedFormLag) {
  KfSettings s = fixedNoise();
  s.velocity_lag_s << 0.5, 0.3, 0.2, 0.1;
  const Eigen::Vector4d tau = s.velocity_lag_s;
  const double ts = 1.0 / 30.0;
  const Eigen::Vector4d u(0.4, -0.3, 0.2, 0.5);
  const Eigen::Matrix4d L = paperL(Eigen::Vector4d(0.2, -0.1, 2.0, 0.0), 1.5);
  const Eigen::Vector4d z0(0.2, -0.1, 2.0, 0.1);
  const auto moved = [&](double t) {  // L_u int_0^t v dt from rest
    Eigen::Vector4d w;
    for (int i = 0; i < 4; ++i) w[i] = u[i] * t - u[i] * tau[i] * (1.0 - std::exp(-t / tau[i]));
    return Eigen::Vector4d(L * w);
  };
  KalmanFilter kf(s), late(s);
  initialise(kf, z0);
  EXPECT_EQ(kf.modelVelocity(), Eigen::Vector4d::Zero());
  constexpr int kLate = 10;
  for (int n = 1; n <= 45; ++n) {
    kf.predict(u, L, ts);
    late.predict(u, L, ts);
    if (n == kLate) initialise(late, z0);
    const double t = n * ts;
    ASSERT_LT(maxAbs(kf.estimate() - (z0 + moved(t))), 1e-12) << "n = " << n;
    Eigen::Vector4d v;
    for (int i = 0; i < 4; ++i) v[i] = u[i] + (0.0 - u[i]) * std::exp(-t / tau[i]);
    ASSERT_LT(maxAbs(kf.modelVelocity() - v), 1e-12) << "n = " << n;
    if (n >= kLate) {
      ASSERT_LT(maxAbs(late.estimate() - (z0 + moved(t) - moved(kLate * ts))), 1e-12)
          << "n = " << n;
    }
  }
  const Eigen::Vector4d v1 = kf.modelVelocity(), x1 = kf.estimate();
  for (int n = 1; n <= 30; ++n) {
    kf.predict(kZeroU, L, ts);
    const double t = n * ts;
    Eigen::Vector4d v, w;
    for (int i = 0; i < 4; ++i) {
      v[i] = v1[i] * std::exp(-t / tau[i]);
      w[i] = v1[i] * tau[i] * (1.0 - std::exp(-t / tau[i]));
    }
    ASSERT_LT(maxAbs(kf.modelVelocity() - v), 1e-12) << "n = " << n;
    ASSERT_LT(maxAbs(kf.estimate() - (x1 + L * w)), 1e-12) << "n = " << n;
  }
  EXPECT_GT((kf.estimate() - z0).norm(), 0.3);  // the vehicle did move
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
  const Eigen::Matrix4d P_pred = kf.covariance() + kf.processNoise(kI, ts);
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
// R = 0.375^2 and P0 = 0.5^2 per component (fixed model), S = 0.625^2 exactly, so an
// innovation of 1.25 in x_n gives NIS = (1.25 / 0.625)^2 = 4 exactly, on a gate of 4.
TEST(KalmanFilter, AMeasurementExactlyOnTheGateIsFused) {
  KfSettings s = fixedNoise(randomWalk());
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

// update(z, R) uses this R, not the fixed one, in the gate, the gain and the Joseph form.
// P = I (fixed model, initial_std = 1), R non-diagonal in two blocks, r = (1, 2, 1, -1):
//   (x, y):     R = [3 1; 1 3],  S = [4 1; 1 4],  S^-1 = [4 -1; -1 4] / 15
//   (a, theta): R = [1 -1; -1 2], S = [2 -1; -1 3], S^-1 = [3 1; 1 2] / 5
//   NIS = (4 + 16 - 4) / 15 + (3 + 2 - 2) / 5 = 5/3;  K = P S^-1 = S^-1:
//   x+ = x + (2/15, 7/15, 2/5, -1/5);  Joseph P+ = (I - K)(I - K)' + K R K' = I - S^-1 =
//   [11 1; 1 11] / 15 and [2 -1; -1 3] / 5.
// With the fixed R = 0.01 I instead, NIS = 7 / 1.01 > the gate of 4: rejected.
TEST(KalmanFilter, TheUpdateUsesThePassedCovarianceInTheGateTheGainAndTheJosephForm) {
  KfSettings s = fixedNoise(randomWalk());
  s.initial_std.setConstant(1.0);
  s.measurement_noise_std.setConstant(0.1);
  s.nis_gate = 4.0;
  KalmanFilter kf(s);
  const Eigen::Vector4d z0(0.0, 0.0, 2.0, 0.0);
  initialise(kf, z0);
  ASSERT_EQ(kf.covariance(), kI);
  Eigen::Matrix4d R;
  R << 3, 1, 0, 0,  //
      1, 3, 0, 0,   //
      0, 0, 1, -1,  //
      0, 0, -1, 2;
  const Eigen::Vector4d z = z0 + Eigen::Vector4d(1.0, 2.0, 1.0, -1.0);

  KalmanFilter with_fixed_r = kf;
  const KfResult fixed_r = with_fixed_r.update(z);
  EXPECT_NEAR(fixed_r.nis, 7.0 / 1.01, 1e-12);
  EXPECT_EQ(fixed_r.status, KfStatus::kRejected);

  const KfResult out = kf.update(z, R);
  ASSERT_EQ(out.status, KfStatus::kAccepted);
  EXPECT_NEAR(out.nis, 5.0 / 3.0, 1e-12);
  const Eigen::Vector4d x_want = z0 + Eigen::Vector4d(2.0 / 15, 7.0 / 15, 0.4, -0.2);
  Eigen::Matrix4d P_want;
  P_want << 11.0 / 15, 1.0 / 15, 0, 0,  //
      1.0 / 15, 11.0 / 15, 0, 0,        //
      0, 0, 0.4, -0.2,                  //
      0, 0, -0.2, 0.6;
  EXPECT_LT(maxAbs(kf.estimate() - x_want), 1e-12);
  EXPECT_LT(maxAbs(kf.covariance() - P_want), 1e-12);
  EXPECT_EQ(kf.covariance(), kf.covariance().transpose());
  EXPECT_NEAR(out.trace_p, P_want.trace(), 1e-12);
}

// A non-finite R (a degenerate Jacobian) rejects its measurement: it is neither fused nor
// held, so it can neither start the filter nor move it.
TEST(KalmanFilter, ANonFiniteMeasurementCovarianceRejectsAndNeverStartsTheFilter) {
  KalmanFilter kf{whiteModelDefaults()};
  const Eigen::Vector4d z(0.0, 0.0, 2.0, 0.0);
  Eigen::Matrix4d R_nan = 1e-4 * kI, R_inf = 1e-4 * kI;
  R_nan(1, 2) = R_nan(2, 1) = std::nan("");
  R_inf(0, 0) = std::numeric_limits<double>::infinity();
  for (const Eigen::Matrix4d& bad : {R_nan, R_inf, R_nan}) {
    const KfResult r = kf.update(z, bad);
    EXPECT_EQ(r.status, KfStatus::kRejected);
    EXPECT_TRUE(std::isnan(r.nis));
    EXPECT_FALSE(kf.initialized());
  }
  initialise(kf, z);  // nothing was held: the first finite one is pending again
  const Eigen::Vector4d x = kf.estimate();
  const Eigen::Matrix4d P = kf.covariance();
  for (const Eigen::Matrix4d& bad : {R_nan, R_inf}) {
    const KfResult r = kf.update(z + Eigen::Vector4d(0.001, 0, 0, 0), bad);
    EXPECT_EQ(r.status, KfStatus::kRejected);
    EXPECT_TRUE(std::isnan(r.nis));
    EXPECT_EQ(kf.estimate(), x);
    EXPECT_EQ(kf.covariance(), P);
  }
  EXPECT_EQ(kf.update(z, 1e-4 * kI).status, KfStatus::kAccepted);
}

// The covariance a (re)start takes: with measurement_noise = pixels, the R of the
// measurement that (re)starts the filter (the second of the agreeing pair); with fixed,
// diag(initial_std^2) whatever R was passed.
TEST(KalmanFilter, GivenThePixelsModelThenARestartTakesThatMeasurementsCovariance) {
  Eigen::Matrix4d Ra;
  Ra << 4, 1, 0, 0.5,  //
      1, 3, 0.5, 0,    //
      0, 0.5, 2, 0,    //
      0.5, 0, 0, 1;
  Ra *= 1e-4;
  const Eigen::Matrix4d Rb = 2.0 * Ra, Rc = 3.0 * Ra, Rd = 0.5 * Ra;
  const Eigen::Vector4d z(0.1, -0.1, 2.0, 0.2);
  const Eigen::Vector4d far = z + Eigen::Vector4d(0.3, 0.0, 0.0, 0.0);
  for (const MeasurementNoise model : {MeasurementNoise::kPixels, MeasurementNoise::kFixed}) {
    KfSettings s = randomWalk();
    s.measurement_noise = model;
    s.initial_std << 0.02, 0.03, 0.04, 0.05;
    const Eigen::Matrix4d P0 = s.initial_std.array().square().matrix().asDiagonal();
    const bool pixels = model == MeasurementNoise::kPixels;
    KalmanFilter kf(s);
    ASSERT_EQ(kf.update(z, Ra).status, KfStatus::kPending);
    ASSERT_EQ(kf.update(z, Rb).status, KfStatus::kInitialized);
    EXPECT_EQ(kf.covariance(), pixels ? Rb : P0) << (pixels ? "pixels" : "fixed");
    // A persistent jump: held with Rc, then an agreeing one with Rd restarts there.
    ASSERT_EQ(kf.update(far, Rc).status, KfStatus::kRejected);
    ASSERT_EQ(kf.update(far, Rd).status, KfStatus::kReinitialized);
    EXPECT_EQ(kf.estimate(), far);
    EXPECT_EQ(kf.covariance(), pixels ? Rd : P0) << (pixels ? "pixels" : "fixed");
  }
}

// GIVEN latency_s = 2 frames and a command that changes every frame, THEN the state (q at
// capture time) after predict k has moved by L_u int v over [(k-1) ts - 2 ts, k ts - 2 ts],
// i.e. by exactly command k-3 (summed by hand below), and commandEstimate() adds the two
// commands sent since the capture (k-2 and k-1); for the instant and the lagged vehicle.
TEST(KalmanFilterLatency, GivenTwoFramesThenTheStateMovesWithTheCommandThreeFramesBack) {
  const double ts = 1.0 / 30.0;
  for (const Eigen::Vector4d& tau :
       {Eigen::Vector4d(0.0, 0.0, 0.0, 0.0), Eigen::Vector4d(0.5, 0.3, 0.2, 0.1)}) {
    KfSettings s = fixedNoise();
    s.velocity_lag_s = tau;
    s.latency_s = 2.0 * ts;
    KalmanFilter kf(s);
    const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
    initialise(kf, z0);
    const CommandLog log(40, ts, tau);
    Eigen::Vector4d x = z0;
    for (int k = 1; k <= 40; ++k) {
      kf.predict(log.u[k - 1], log.L[k - 1], ts);
      x += log.motion(k - 3);
      ASSERT_LT(maxAbs(kf.estimate() - x), 1e-12) << "k = " << k << ", tau = " << tau[0];
      const Eigen::Vector4d sent = log.motion(k - 2) + log.motion(k - 1);
      ASSERT_LT(maxAbs(kf.commandEstimate() - (x + sent)), 1e-12)
          << "k = " << k << ", tau = " << tau[0];
    }
    EXPECT_GT((x - z0).norm(), 0.2);  // the commands did move it
  }
}

// latency_s = 1.5 frames: the interval of predict k, [(k - 2.5) ts, (k - 1.5) ts], is the
// second half of command k-3 and the first half of command k-2; commandEstimate() adds the
// second half of k-2 and all of k-1. With the lag, each half starts from the velocity the
// vehicle has there.
TEST(KalmanFilterLatency, GivenOneAndAHalfFramesThenEachIntervalSpansTwoHalfCommands) {
  const double ts = 1.0 / 30.0;
  for (const Eigen::Vector4d& tau :
       {Eigen::Vector4d(0.0, 0.0, 0.0, 0.0), Eigen::Vector4d(0.5, 0.3, 0.2, 0.1)}) {
    KfSettings s = fixedNoise();
    s.velocity_lag_s = tau;
    s.latency_s = 1.5 * ts;
    KalmanFilter kf(s);
    const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
    initialise(kf, z0);
    const CommandLog log(40, ts, tau);
    Eigen::Vector4d x = z0;
    for (int k = 1; k <= 40; ++k) {
      kf.predict(log.u[k - 1], log.L[k - 1], ts);
      x += log.motion(k - 3, 0.5, 1.0) + log.motion(k - 2, 0.0, 0.5);
      ASSERT_LT(maxAbs(kf.estimate() - x), 1e-12) << "k = " << k << ", tau = " << tau[0];
      const Eigen::Vector4d sent = log.motion(k - 2, 0.5, 1.0) + log.motion(k - 1);
      ASSERT_LT(maxAbs(kf.commandEstimate() - (x + sent)), 1e-12)
          << "k = " << k << ", tau = " << tau[0];
    }
    EXPECT_GT((x - z0).norm(), 0.2);
  }
}

// Without latency the state is q now: it moves with the command just sent and
// commandEstimate() is estimate() bit for bit. The random walk predicts no motion, so it
// has nothing to add over any latency either.
TEST(KalmanFilterLatency, WithoutLatencyOrMotionTheCommandEstimateIsTheEstimate) {
  const double ts = 1.0 / 30.0;
  const KfSettings lagged;  // latency_s = 0, velocity_lag_s > 0
  ASSERT_EQ(lagged.latency_s, 0.0);
  KalmanFilter kf(lagged);
  const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
  initialise(kf, z0);
  const CommandLog log(30, ts, lagged.velocity_lag_s);
  Eigen::Vector4d x = z0;
  for (int k = 1; k <= 30; ++k) {
    kf.predict(log.u[k - 1], log.L[k - 1], ts);
    x += log.motion(k - 1);
    ASSERT_LT(maxAbs(kf.estimate() - x), 1e-12) << "k = " << k;
    ASSERT_EQ(kf.commandEstimate(), kf.estimate()) << "k = " << k;
  }
  KfSettings s = randomWalk();
  s.latency_s = 2.0 * ts;
  KalmanFilter walk(s);
  initialise(walk, z0);
  for (int k = 1; k <= 5; ++k) {
    walk.predict(log.u[k - 1], log.L[k - 1], ts);
    ASSERT_EQ(walk.commandEstimate(), z0);
    ASSERT_EQ(walk.estimate(), z0);
  }
}

// GIVEN latency_s = 480 frames (ts = 2^-10 s and the latency are exact in binary, so every
// window edge is exactly a command boundary) and 1300 predicts, more than twice the
// 484 commands the history ring holds for that latency and rate, THEN the state still
// moves by command k-481 and commandEstimate() adds the last 480 commands: only the
// recent ones matter.
TEST(KalmanFilterLatency, GivenMorePredictsThanTheHistoryHoldsThenOnlyRecentCommandsMatter) {
  const double ts = 1.0 / 1024.0;
  constexpr int kLatencyFrames = 480, kFrames = 1300;
  KfSettings s = fixedNoise();
  s.latency = KfLatency::kFixed;  // the ring sized for latency_s alone (per_frame: 0.5 s)
  s.velocity_lag_s << 0.2, 0.1, 0.05, 0.02;
  s.latency_s = kLatencyFrames * ts;
  KalmanFilter kf(s, ts);
  const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
  initialise(kf, z0);
  const CommandLog log(kFrames, ts, s.velocity_lag_s);
  Eigen::Vector4d x = z0;
  for (int k = 1; k <= kFrames; ++k) {
    kf.predict(log.u[k - 1], log.L[k - 1], ts);
    x += log.motion(k - 1 - kLatencyFrames);
    ASSERT_LT(maxAbs(kf.estimate() - x), 1e-12) << "k = " << k;
    Eigen::Vector4d sent = Eigen::Vector4d::Zero();
    for (int j = k - kLatencyFrames; j < k; ++j) sent += log.motion(j);
    ASSERT_LT(maxAbs(kf.commandEstimate() - (x + sent)), 1e-12) << "k = " << k;
  }
  EXPECT_GT((x - z0).norm(), 0.2);
}

// The history is sized from the latency and the frame period the filter is given (a
// fixed 512-command ring, "0.5 s at 1 kHz", once let a valid config outrun it: control.ts
// admits 1e-4 s). GIVEN ts = 2^-11 s (2048 Hz) and latency_s = 0.5 s (1024 frames), THEN
// after 1 s the state has moved by L u (t - 0.5) and commandEstimate() by L u t.
TEST(KalmanFilterLatency, GivenMoreThan1kHzAndTheLargestLatencyThenTheStateStillMoves) {
  const double ts = 1.0 / 2048.0;
  KfSettings s = fixedNoise(instantVehicle());
  s.latency_s = 0.5;
  KalmanFilter kf(s, ts);
  const Eigen::Vector4d z0(0.0, 0.0, 2.0, 0.0);
  initialise(kf, z0);
  const Eigen::Vector4d u(1.0, 0.0, 0.0, 0.0);
  for (int k = 1; k <= 2048; ++k) kf.predict(u, kI, ts);
  EXPECT_NEAR(kf.estimate()[0], 0.5, 1e-9);         // q at capture time, t = 0.5 s
  EXPECT_NEAR(kf.commandEstimate()[0], 1.0, 1e-9);  // q now, t = 1 s
}

// kf.latency per_frame: GIVEN every frame's age equal to latency_s (each command sent
// latency_s after its frame's capture), THEN commandSent() + predictCapture() +
// commandEstimateAt(send time) give the state, covariance, command estimate and model
// velocity that predict() + commandEstimate() give with that constant latency, to 1e-12;
// for the instant and the lagged vehicle, a latency shorter and longer than a frame, and
// with measurements fused along the way.
TEST(KalmanFilterFrameAge, AnAgeEqualToLatencySPredictsAsTheConstantLatency) {
  const double ts = 1.0 / 30.0;
  for (const Eigen::Vector4d& tau :
       {Eigen::Vector4d(0.0, 0.0, 0.0, 0.0), Eigen::Vector4d(0.5, 0.3, 0.2, 0.1)}) {
    for (const double latency : {0.02, 2.0 * ts, 0.0707}) {
      // White: with the gauss_markov state the tracking error's level is taken from the
      // command of the clock's interval in one and of the capture's in the other.
      KfSettings s = whiteTrackingError(fixedNoise());
      s.velocity_lag_s = tau;
      s.latency_s = latency;
      KalmanFilter constant(s), aged(s);
      const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
      initialise(constant, z0);
      initialise(aged, z0);
      const CommandLog log(40, ts, tau);
      for (int k = 1; k <= 40; ++k) {
        constant.predict(log.u[k - 1], log.L[k - 1], ts);
        aged.commandSent(log.u[k - 1], log.L[k - 1], aged.time() + latency);
        aged.predictCapture(ts);
        if (k % 3 == 0) {
          const Eigen::Vector4d z = constant.estimate() + Eigen::Vector4d(0.004, -0.003, 0.002, 0.01);
          ASSERT_EQ(constant.update(z).status, KfStatus::kAccepted);
          ASSERT_EQ(aged.update(z).status, KfStatus::kAccepted);
        }
        const std::string at = "k = " + std::to_string(k) + ", latency " + std::to_string(latency);
        ASSERT_LT(maxAbs(aged.estimate() - constant.estimate()), 1e-12) << at;
        ASSERT_LT(maxAbs(aged.covariance() - constant.covariance()), 1e-12) << at;
        const double t_send = aged.time() + latency;
        ASSERT_LT(maxAbs(aged.commandEstimateAt(t_send) - constant.commandEstimate()), 1e-12) << at;
        ASSERT_LT(maxAbs(aged.modelVelocityAt(t_send) - constant.modelVelocity()), 1e-12) << at;
      }
      EXPECT_GT((constant.commandEstimate() - z0).norm(), 0.2);  // the commands did move it
    }
  }
}

// GIVEN a command that leaves at t_s = 50 ms, after the next frame's capture at 33 ms
// (an image older than a frame period), THEN neither that capture's state nor the
// prediction to any time up to t_s moves with it; after t_s they move by L u (t - t_s).
TEST(KalmanFilterFrameAge, ACommandSentAtTsMovesThePredictionOnlyAfterTs) {
  const double ts = 1.0 / 30.0, t_s = 0.05;
  KalmanFilter kf(fixedNoise(instantVehicle()));
  const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
  initialise(kf, z0);
  const Eigen::Vector4d u(0.3, -0.2, 0.1, 0.0);
  kf.commandSent(u, kI, t_s);
  EXPECT_EQ(kf.commandEstimateAt(0.5 * t_s), z0);
  EXPECT_EQ(kf.commandEstimateAt(t_s), z0);
  EXPECT_LT(maxAbs(kf.commandEstimateAt(t_s + 0.02) - (z0 + 0.02 * u)), 1e-12);
  EXPECT_EQ(kf.modelVelocityAt(0.5 * t_s), kZeroU);
  kf.predictCapture(ts);  // captured at 33 ms, before the command left
  EXPECT_EQ(kf.estimate(), z0);
  kf.predictCapture(ts);  // captured at 67 ms: 17 ms of the command
  EXPECT_LT(maxAbs(kf.estimate() - (z0 + (2.0 * ts - t_s) * u)), 1e-12);
}

// Ages that differ per frame: GIVEN u1 sent at 10 ms and u2 at 40 ms, THEN u1 is flown
// from 10 to 40 ms and u2 from 40 ms on, for the instant vehicle and, with the lag, from
// the velocity u1 built up by 40 ms.
TEST(KalmanFilterFrameAge, EachCommandIsFlownFromItsSendTimeUntilTheNext) {
  const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
  const Eigen::Vector4d u1(0.3, 0.0, 0.1, 0.2), u2(-0.1, 0.2, 0.0, 0.0);
  const Eigen::Vector4d tau(0.5, 0.3, 0.2, 0.1);
  for (const bool lagged : {false, true}) {
    KfSettings s = fixedNoise();
    s.velocity_lag_s = lagged ? tau : Eigen::Vector4d::Zero();
    KalmanFilter kf(s);
    initialise(kf, z0);
    kf.commandSent(u1, kI, 0.01);
    kf.commandSent(u2, kI, 0.04);
    Eigen::Vector4d expect = z0, v40;
    for (int i = 0; i < 4; ++i) {
      const double ti = s.velocity_lag_s[i];
      v40[i] = lagVelocity(u1[i], 0.0, ti, 0.03);
      expect[i] += lagIntegral(u1[i], 0.0, ti, 0.0, 0.03) + lagIntegral(u2[i], v40[i], ti, 0.0, 0.02);
    }
    EXPECT_LT(maxAbs(kf.commandEstimateAt(0.06) - expect), 1e-12) << "lagged " << lagged;
    // The lagged vehicle's velocity is continuous: u2 starts from what u1 built up.
    if (lagged) {
      EXPECT_LT(maxAbs(kf.modelVelocityAt(0.04) - v40), 1e-12);
    }
  }
}

// reset() forgets the state (uninitialised, lost, the held measurement dropped) but not
// the vehicle: its model's velocity and the command history are kept, so after a restart
// the state moves with the velocity the vehicle had, and commandEstimate() still adds the
// commands sent before the reset.
TEST(KalmanFilter, ResetForgetsTheStateButKeepsTheVehicleModelAndTheCommandHistory) {
  const double ts = 1.0 / 30.0;
  KfSettings s = fixedNoise();
  s.velocity_lag_s << 0.5, 0.3, 0.2, 0.1;
  s.latency_s = 2.0 * ts;
  KalmanFilter kf(s);
  const Eigen::Vector4d z0(0.1, -0.05, 2.0, 0.2);
  initialise(kf, z0);
  const CommandLog log(13, ts, s.velocity_lag_s);
  for (int k = 1; k <= 10; ++k) kf.predict(log.u[k - 1], log.L[k - 1], ts);
  const Eigen::Vector4d far = kf.estimate() + Eigen::Vector4d(0.3, 0.0, 0.0, 0.0);
  ASSERT_EQ(kf.update(far).status, KfStatus::kRejected);  // held
  const Eigen::Vector4d v = kf.modelVelocity();
  ASSERT_GT(v.norm(), 0.01);
  ASSERT_LT(maxAbs(v - log.v0[10]), 1e-12);

  kf.reset();
  EXPECT_FALSE(kf.initialized());
  EXPECT_TRUE(kf.lost());
  EXPECT_EQ(kf.modelVelocity(), v);
  // The measurement held before the reset is forgotten: `far` again is only held.
  EXPECT_EQ(kf.update(far).status, KfStatus::kPending);
  EXPECT_EQ(kf.update(far).status, KfStatus::kInitialized);
  EXPECT_EQ(kf.estimate(), far);
  EXPECT_LT(maxAbs(kf.commandEstimate() - (far + log.motion(8) + log.motion(9))), 1e-12);
  for (int k = 11; k <= 12; ++k) {
    kf.predict(log.u[k - 1], log.L[k - 1], ts);
    EXPECT_LT(maxAbs(kf.modelVelocity() - log.v0[k]), 1e-12) << "k = " << k;
  }
  EXPECT_LT(maxAbs(kf.estimate() - (far + log.motion(8) + log.motion(9))), 1e-12);
  EXPECT_LT(maxAbs(kf.commandEstimate() -
                   (far + log.motion(8) + log.motion(9) + log.motion(10) + log.motion(11))),
            1e-12);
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

  // A lone 5-sigma measurement is rejected and the next normal one is fused (5 sigma from
  // the prediction, which the 0.005 offset above still leaves a little off far).
  for (int k = 0; k < 30; ++k) kf.step(kZeroU, kI, ts, far);
  // S(0, 0) of the next step: P + Q(ts) + R.
  const double sigma = std::sqrt(kf.covariance()(0, 0) + kf.processNoise(kI, ts)(0, 0) +
                                 kf.measurementNoise()(0, 0));
  const KfResult mid =
      kf.step(kZeroU, kI, ts, kf.estimate() + Eigen::Vector4d(5.0 * sigma, 0, 0, 0));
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
  KalmanFilter kf{whiteModelDefaults()};  // max_coast_s = 0.5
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
  KalmanFilter kf(instantVehicle());  // input model, q += ts L u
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
// GIVEN a measurement held for 1 s (30 frames) of random-walk prediction with L_u = I,
// WHEN the next one differs from it by d in x_n, THEN it agrees (initialises) iff
// d^2 / (R + (R + 30 (ts^2 sv^2 + ts sw^2))) is within the gate: checked at 0.9 and 1.1
// times the gate (held at R alone, the 0.9 case would be 26 times over it; without the
// velocity or the random-walk term of Q, 1.9 or 1.6 times).
TEST(KalmanFilter, TheHeldMeasurementsCovarianceGrowsByQWhileItWaits) {
  KfSettings s = randomWalk();
  s.velocity_noise_std[0] = 0.3;
  s.process_noise_std[0] = 0.05;
  const double ts = 1.0 / 30.0;
  const double r0 = s.measurement_noise_std[0], q0 = s.process_noise_std[0];
  const double v0 = s.velocity_noise_std[0];
  const double var = 2.0 * r0 * r0 + 30.0 * (ts * ts * v0 * v0 + ts * q0 * q0);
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

TEST(KalmanFilter, MeasurementsMovingAtARateTheCommandsDoNotExplainStartItOnTheThird) {
  // A recording made in flight replayed open loop: the features drift 10 sigma a frame
  // while the commands (zero) say they should stand still. No two agree; the third on
  // their line starts the filter, where it is.
  KalmanFilter kf{whiteModelDefaults()};
  const double ts = 1.0 / 30.0;
  const double sigma = std::sqrt(kf.measurementNoise()(0, 0));
  const Eigen::Vector4d q0(0.0, 0.0, 2.0, 0.0), rate(10.0 * sigma, -6.0 * sigma, 0.0, 0.0);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q0).status, KfStatus::kPending);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q0 + rate).status, KfStatus::kPending);
  EXPECT_EQ(kf.step(kZeroU, kI, ts, q0 + 2.0 * rate).status, KfStatus::kInitialized);
  EXPECT_EQ(kf.estimate(), q0 + 2.0 * rate);
  // Off the line by as much as the step, it does not.
  KalmanFilter other{whiteModelDefaults()};
  other.step(kZeroU, kI, ts, q0);
  other.step(kZeroU, kI, ts, q0 + rate);
  EXPECT_EQ(
      other.step(kZeroU, kI, ts, q0 + 2.0 * rate + Eigen::Vector4d(0, 10.0 * sigma, 0, 0)).status,
      KfStatus::kPending);
  // Nor when the two held measurements are too far apart in time to give a rate.
  KalmanFilter gap{whiteModelDefaults()};
  gap.step(kZeroU, kI, ts, q0);
  for (int k = 0; k < 8; ++k) gap.step(kZeroU, kI, ts, std::nullopt);  // 0.27 s later
  gap.step(kZeroU, kI, ts, q0 + rate);
  EXPECT_EQ(gap.step(kZeroU, kI, ts, q0 + 2.0 * rate).status, KfStatus::kPending);
}

TEST(KalmanFilter, ZeroMaxCoastIsLostOnFirstMissedFrame) {
  KfSettings s = whiteModelDefaults();
  s.max_coast_s = 0.0;
  KalmanFilter kf(s);
  initialise(kf, Eigen::Vector4d(0.0, 0.0, 2.0, 0.0));
  EXPECT_FALSE(kf.lost());
  EXPECT_TRUE(kf.step(kZeroU, kI, 0.033, std::nullopt).lost);
}

TEST(KalmanFilter, NonFiniteMeasurementIsRejectedNeverInitialises) {
  KalmanFilter kf{whiteModelDefaults()};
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

// A long intermittent run with a tiny R stays exactly symmetric and positive definite,
// with a full Q = ts^2 L sv^2 L' + ts sw^2 from a full, random L at every frame. (With the
// optimal gain the Joseph and the short (I - K)P forms agree in exact arithmetic: this
// run does not tell them apart; the next test does.)
TEST(KalmanFilter, CovarianceStaysSymmetricPositiveDefiniteOverALongIntermittentRun) {
  KfSettings s = fixedNoise();
  s.measurement_noise_std << 1e-4, 1e-4, 1e-4, 1e-4;  // tiny R: K ~ I
  s.initial_std << 10.0, 10.0, 10.0, 10.0;
  s.velocity_noise_std << 0.5, 0.5, 0.2, 0.1;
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
  KfSettings s = fixedNoise(randomWalk());            // P0 = diag(initial_std^2), not R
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
// exactly as the input model of instantVehicle() says (q += ts L u, tau = 0), detections
// carry the filter's R noise and drop out for 9 frames (0.3 s) from frame 60,
// mid-approach.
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
  const LoopOutcome out = runLoop(fixedNoise(instantVehicle()));
  EXPECT_FALSE(out.ever_lost);
  EXPECT_LT(out.worst_coast_error, 0.05);
  EXPECT_LT(out.final_error, 0.05);
}

// GIVEN the same loop and dropout, WHEN the filter uses the paper's random walk instead
// of the commanded input, THEN its estimate freezes while the vehicle moves, so the
// coasting error is several times larger than with the input model.
TEST(KalmanFilterClosedLoop, GivenShortDropoutWhenRandomWalkThenCoastErrorIsLarger) {
  const LoopOutcome input = runLoop(fixedNoise(instantVehicle()));
  const LoopOutcome walk = runLoop(fixedNoise(randomWalk()));
  EXPECT_GT(walk.worst_coast_error, 3.0 * input.worst_coast_error);
}

}  // namespace
}  // namespace tcmpc::estimation

namespace tcmpc::estimation {
namespace {

/// Features moving at a constant rate plus white measurement noise, through a filter
/// that gets no commands (the feature_rate model): RMS error of the estimates and of the
/// raw measurements over the last `tail` frames, and the count of rejected frames.
struct RateRun {
  double rms_est{0.0}, rms_raw{0.0};
  int rejected{0}, restarts{0};
  Eigen::Vector4d rate{Eigen::Vector4d::Zero()};
};
RateRun runAtConstantRate(KfModel model, const Eigen::Vector4d& v) {
  KfSettings s = fixedNoise();
  s.model = model;
  s.measurement_noise_std = Eigen::Vector4d(0.004, 0.004, 0.004, 0.01);
  s.initial_std = s.measurement_noise_std;
  KalmanFilter kf(s, 1.0 / 30.0);
  std::mt19937 gen(11);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector4d q0(0.1, -0.2, 1.0, 0.3);
  RateRun out;
  const int frames = 150, tail = 90;
  for (int k = 0; k < frames; ++k) {
    const double t = k / 30.0;
    const Eigen::Vector4d truth = q0 + v * t;
    Eigen::Vector4d z = truth;
    for (int i = 0; i < 4; ++i) z[i] += s.measurement_noise_std[i] * n(gen);
    // A command that has nothing to do with the motion: the model must not use it.
    const KfResult r = kf.step(Eigen::Vector4d(0.5, 0.5, 0.0, 0.3), kI, 1.0 / 30.0, z);
    out.rejected += r.status == KfStatus::kRejected;
    out.restarts += r.status == KfStatus::kReinitialized;
    if (k >= frames - tail) {
      out.rms_est += (r.estimate - truth).squaredNorm() / tail;
      out.rms_raw += (z - truth).squaredNorm() / tail;
    }
  }
  out.rms_est = std::sqrt(out.rms_est);
  out.rms_raw = std::sqrt(out.rms_raw);
  out.rate = kf.featureRate();
  return out;
}

TEST(KalmanFilter, FeatureRateModelTracksAConstantRateWithoutCommandsAndSmoothsTheNoise) {
  const Eigen::Vector4d v(0.06, -0.04, 0.05, 0.2);  // (m, m, m, rad)/s
  const RateRun r = runAtConstantRate(KfModel::kFeatureRate, v);
  EXPECT_LE(r.rejected, 4);  // of 150: the 99 % gate rejects 1.5 consistent ones on average
  EXPECT_EQ(r.restarts, 0);
  EXPECT_LT(r.rms_est, 0.8 * r.rms_raw);
  EXPECT_LT((r.rate - v).cwiseAbs().maxCoeff(), 0.03) << r.rate.transpose();
  // The input model predicts with the (unrelated) command: it rejects and restarts.
  const RateRun wrong = runAtConstantRate(KfModel::kInput, v);
  EXPECT_GT(wrong.rejected + wrong.restarts, 20);
  std::cout << "feature_rate: " << r.rejected << " rejected, " << r.restarts << " restarts, RMS "
            << r.rms_est << " vs raw " << r.rms_raw << "; input model with unrelated commands: "
            << wrong.rejected << " rejected, " << wrong.restarts << " restarts\n";
}

}  // namespace
}  // namespace tcmpc::estimation

namespace tcmpc::estimation {
namespace {

// GIVEN a vehicle that flies every command with a constant error b (0.05 m/s forward,
// -0.03 m/s right: a velocity loop's offset), measured exactly, WHEN the gauss_markov
// filter (correlation time 100 s: near constant) runs 5 s THEN it learns b to 2 mm/s and
// its last second's innovations are under a fifth of the white model's, which predicts
// with the command alone and meets the same offset in every frame.
TEST(KalmanFilterTrackingError, AConstantVelocityErrorIsLearntAndTheInnovationsVanish) {
  const double ts = 1.0 / 30.0;
  const Eigen::Vector4d u(0.2, 0.1, 0.0, 0.0), b(0.05, -0.03, 0.0, 0.0);
  KfSettings s = fixedNoise(instantVehicle());
  s.tracking_error = TrackingError::kGaussMarkov;
  s.measurement_noise_std.setConstant(1e-4);
  s.initial_std.setConstant(1e-4);
  s.tracking_error_time_s.setConstant(100.0);
  s.tracking_error_std << 0.1, 0.1, 0.01, 0.01;
  s.tracking_error_gain.setZero();
  s.process_noise_std.setConstant(1e-5);
  KfSettings white = whiteTrackingError(s);
  white.velocity_noise_std << 0.1, 0.1, 0.01, 0.01;
  KalmanFilter markov(s), plain(white);
  Eigen::Vector4d q(0.1, -0.05, 2.0, 0.1);
  initialise(markov, q);
  initialise(plain, q);
  double late_markov = 0.0, late_plain = 0.0;
  for (int k = 0; k < 150; ++k) {
    const Eigen::Matrix4d L = paperL(q, 2.0);
    q += ts * L * (u + b);
    markov.predict(u, L, ts);
    plain.predict(u, L, ts);
    const KfResult rm = markov.update(q), rp = plain.update(q);
    ASSERT_EQ(rm.status, KfStatus::kAccepted) << "k = " << k;
    ASSERT_EQ(rp.status, KfStatus::kAccepted) << "k = " << k;
    if (k >= 120) {
      late_markov += rm.innovation.head<2>().cwiseAbs().sum();
      late_plain += rp.innovation.head<2>().cwiseAbs().sum();
    }
  }
  EXPECT_LT((markov.trackingError() - b).cwiseAbs().maxCoeff(), 0.002) << markov.trackingError().transpose();
  EXPECT_EQ(plain.trackingError(), Eigen::Vector4d::Zero());
  EXPECT_LT(late_markov, 0.2 * late_plain);
}

}  // namespace
}  // namespace tcmpc::estimation

namespace tcmpc::estimation {
namespace {

// GIVEN an initialised filter and a held (gated-out) candidate WHEN the detector's slow
// error since the last measurement is added (addMeasurementDrift) THEN the state's
// covariance grows by exactly that Q and the next measurement is judged against it: a
// difference the narrower S gates out is accepted after the drift.
TEST(KalmanFilterDetectorError, AddMeasurementDriftWidensThePredictionByQ) {
  KfSettings s = whiteModelDefaults();
  s.measurement_noise = MeasurementNoise::kFixed;
  s.measurement_noise_std = Eigen::Vector4d::Constant(0.001);
  s.initial_std = Eigen::Vector4d::Constant(0.001);
  KalmanFilter kf(s, 1.0 / 30.0);
  const Eigen::Vector4d z0(0.1, -0.1, 1.0, 0.2);
  kf.update(z0);
  kf.update(z0);  // two that agree initialise
  ASSERT_TRUE(kf.initialized());
  const Eigen::Matrix4d before = kf.covariance();
  const Eigen::Matrix4d Q = Eigen::Vector4d(4e-6, 1e-6, 9e-6, 2e-6).asDiagonal();
  kf.addMeasurementDrift(Q);
  EXPECT_LT(maxAbs(kf.covariance() - before - Q), 1e-15);
  // A non-finite Q changes nothing.
  Eigen::Matrix4d bad = Q;
  bad(0, 0) = std::numeric_limits<double>::quiet_NaN();
  kf.addMeasurementDrift(bad);
  EXPECT_LT(maxAbs(kf.covariance() - before - Q), 1e-15);
  // 0.006 in x_n: NIS 0.006^2 / (P + R) = 18 without the drift's 4e-6 (gated out at 13.28),
  // 0.006^2 / (2e-6 + 4e-6) = 6 with it.
  Eigen::Vector4d z = z0;
  z[0] += 0.006;
  const KfResult r = kf.update(z);
  EXPECT_EQ(r.status, KfStatus::kAccepted) << "NIS " << r.nis;
}

}  // namespace
}  // namespace tcmpc::estimation

namespace tcmpc::estimation {
namespace {

// GIVEN the input model with kf.motion_noise_fraction f WHEN a frame's predicted motion is
// dx THEN the prediction's covariance grows by Q(ts) plus diag((f dx)^2): the filter with
// f = 0.2 and the one with f = 0 differ by exactly that after the same predict().
TEST(KalmanFilterMotionNoise, ThePredictionWidensInProportionToThePredictedMotion) {
  KfSettings s = whiteModelDefaults();
  s.velocity_lag_s.setZero();  // dx = ts L u exactly
  s.measurement_noise = MeasurementNoise::kFixed;
  KalmanFilter plain(s, 0.1);
  s.motion_noise_fraction = 0.2;
  KalmanFilter scaled(s, 0.1);
  const Eigen::Vector4d z0(0.0, 0.0, 1.0, 0.0);
  for (KalmanFilter* kf : {&plain, &scaled}) {
    kf->update(z0);
    kf->update(z0);
    ASSERT_TRUE(kf->initialized());
  }
  const Eigen::Vector4d u(0.5, -0.2, 0.1, 0.3);
  const double ts = 0.1;
  plain.predict(u, kI, ts);
  scaled.predict(u, kI, ts);
  const Eigen::Vector4d dx = ts * u;
  const Eigen::Matrix4d expected = (0.2 * dx).cwiseAbs2().asDiagonal();
  EXPECT_LT(maxAbs(scaled.covariance() - plain.covariance() - expected), 1e-15);
  EXPECT_LT(maxAbs(scaled.estimate() - plain.estimate()), 1e-15);
}

// The detector's slow error over a gap: none over no gap, (1 - 1/e) of its variance over
// half its time constant (the variance of a Gauss-Markov process decorrelates at twice
// its rate), all of it after many time constants.
TEST(KalmanFilterDetectorError, TheDriftOverAGapIsWhatAGaussMarkovErrorDecorrelates) {
  EXPECT_EQ(gaussMarkovDrift(0.5, 0.3, 0.0), 0.0);
  EXPECT_NEAR(gaussMarkovDrift(0.5, 0.3, 0.15), 0.25 * (1.0 - std::exp(-1.0)), 1e-15);
  EXPECT_NEAR(gaussMarkovDrift(0.5, 0.3, 30.0), 0.25, 1e-15);
}


// The adaptive noise (kf.adaptive_noise_time_s) on a still target: a random-walk filter
// with a fixed R of std 0.01 per component, measured with noise of std `noise_std`, at
// 30 frames per second. Returns the mean normalised innovation squared per component over
// the updates after the first `settle` frames.
struct AdaptiveRun {
  Eigen::Vector4d mean_nu2{Eigen::Vector4d::Zero()};
  Eigen::Vector4d scale{Eigen::Vector4d::Ones()};
};
KfSettings adaptiveSettings() {
  KfSettings s;
  s.model = KfModel::kRandomWalk;
  s.measurement_noise = MeasurementNoise::kFixed;
  s.measurement_noise_std = Eigen::Vector4d::Constant(0.01);
  s.initial_std = Eigen::Vector4d::Constant(0.01);
  s.process_noise_std = Eigen::Vector4d::Constant(1e-4);
  s.adaptive_noise_time_s = 0.3;
  s.adaptive_noise_min = 0.01;
  s.adaptive_noise_max = 30.0;  // room for the first test's noise, nine times R's variance (the default is 5)
  return s;
}
AdaptiveRun flyStill(double noise_std, int frames, int settle) {
  KalmanFilter kf(adaptiveSettings(), 1.0 / 30.0);
  std::mt19937 gen(11);
  std::normal_distribution<double> n(0.0, noise_std);
  const Eigen::Vector4d q(0.1, -0.2, 1.0, 0.3);
  AdaptiveRun out;
  int count = 0;
  for (int k = 0; k < frames; ++k) {
    const Eigen::Vector4d z = q + Eigen::Vector4d(n(gen), n(gen), n(gen), n(gen));
    const KfResult r = kf.step(Eigen::Vector4d::Zero(), kI, 1.0 / 30.0, z);
    if (k >= settle && r.status == KfStatus::kAccepted) {
      out.mean_nu2 += r.innovation.cwiseAbs2();
      ++count;
    }
  }
  out.mean_nu2 /= std::max(count, 1);
  out.scale = kf.noiseScale();
  return out;
}

// GIVEN measurements three times noisier than R says WHEN the adaptive noise is on THEN
// S widens (the scale above 3) until the accepted innovations' mean square is 1 (without
// it they would be about 9 and most gated out).
TEST(KalmanFilterAdaptiveNoise, GivenInnovationsWiderThanSThenTheScaleGrowsUntilTheyAreUnit) {
  const AdaptiveRun run = flyStill(0.03, 3000, 600);
  for (int i = 0; i < 4; ++i) {
    EXPECT_GT(run.scale[i], 3.0) << i;
    EXPECT_GT(run.mean_nu2[i], 0.8) << i;
    EXPECT_LT(run.mean_nu2[i], 1.25) << i;
  }
}

// GIVEN measurements three times quieter than R says THEN S narrows (the scale below
// 0.5, both P and R scaled) until the innovations' mean square is 1 again.
TEST(KalmanFilterAdaptiveNoise, GivenInnovationsNarrowerThanSThenTheScaleFallsUntilTheyAreUnit) {
  const AdaptiveRun run = flyStill(0.0033, 3000, 600);
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(run.scale[i], 0.5) << i;
    EXPECT_GT(run.mean_nu2[i], 0.8) << i;
    EXPECT_LT(run.mean_nu2[i], 1.25) << i;
  }
}

// GIVEN a filter whose noise matches its data WHEN one outlier (1 m, 100 sigma) arrives
// THEN it is rejected and leaves the scale as it was (only accepted innovations steer it);
// the next clean measurement is fused.
TEST(KalmanFilterAdaptiveNoise, GivenOneOutlierThenItIsRejectedAndTheScaleIsUnchanged) {
  const KfSettings s = adaptiveSettings();
  const double ts = 1.0 / 30.0;
  KalmanFilter kf(s, ts);
  std::mt19937 gen(5);
  std::normal_distribution<double> n(0.0, 0.01);
  const Eigen::Vector4d q(0.1, -0.2, 1.0, 0.3);
  const auto noisy = [&] { return Eigen::Vector4d(q + Eigen::Vector4d(n(gen), n(gen), n(gen), n(gen))); };
  for (int k = 0; k < 300; ++k) kf.step(Eigen::Vector4d::Zero(), kI, ts, noisy());
  const Eigen::Vector4d before = kf.noiseScale();
  const KfResult r = kf.step(Eigen::Vector4d::Zero(), kI, ts, Eigen::Vector4d(q.array() + 1.0));
  EXPECT_EQ(r.status, KfStatus::kRejected);
  EXPECT_EQ(kf.noiseScale(), before);
  EXPECT_EQ(kf.step(Eigen::Vector4d::Zero(), kI, ts, noisy()).status, KfStatus::kAccepted);
}

// GIVEN innovations of 100 sigma that pass a wide gate WHEN they are fused THEN each
// widens S by at most exp(8 g): a normalised innovation counts as 3 sigma, no more.
TEST(KalmanFilterAdaptiveNoise, GivenAHugeAcceptedInnovationThenTheScaleRisesByAtMostTheBound) {
  KfSettings s = adaptiveSettings();
  s.nis_gate = 1e9;
  const double ts = 1.0 / 30.0;
  KalmanFilter kf(s, ts);
  const Eigen::Vector4d q(0.1, -0.2, 1.0, 0.3);
  for (int k = 0; k < 3; ++k) kf.step(Eigen::Vector4d::Zero(), kI, ts, q);
  const Eigen::Vector4d before = kf.noiseScale();
  const KfResult r = kf.step(Eigen::Vector4d::Zero(), kI, ts, Eigen::Vector4d(q.array() + 1.0));
  ASSERT_EQ(r.status, KfStatus::kAccepted);
  const double bound = std::exp(8.0 * -std::expm1(-ts / s.adaptive_noise_time_s));
  for (int i = 0; i < 4; ++i) {
    EXPECT_GT(kf.noiseScale()[i], before[i]) << i;
    EXPECT_LE(kf.noiseScale()[i], before[i] * bound * (1.0 + 1e-12)) << i;
  }
}

}  // namespace
}  // namespace tcmpc::estimation
