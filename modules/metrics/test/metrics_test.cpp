#include "tcmpc/metrics/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace tcmpc::metrics {
namespace {

Sample sample(double t, Eigen::Vector4d e, Eigen::Vector4d u, bool servoing = true) {
  return Sample{t, e, u, servoing};
}

// Hand-computed series, servoing from t = 1.0 s to 1.4 s (samples before and after are
// not part of the servoing phase and must be ignored):
//   t    e                  |e|    u (vx, vy, vz, wz)     |v_e|
//   1.0  (0.3, 0.4, 0, 0)   0.5    (0.6, 0.8, 0, 0.1)     1.0
//   1.1  (0, 0, 0.2, 0)     0.2    (-0.3, 0, 0.4, -0.1)   0.5
//   1.2  (0, 0.06, 0, 0.08) 0.1    (0.3, 0, -0.4, 0.1)    0.5   (0.1 is not < 0.1)
//   1.3  (0.05, 0, 0, 0)    0.05   (0, 0, 0, 0)           0     <- first |e| < 0.1
//   1.4  (0, 0, 0, 0.2)     0.2    (-0.3, 0, 0.4, 0.1)    0.5
// sum |e|^2 = 0.25 + 0.04 + 0.01 + 0.0025 + 0.04 = 0.3425, mean 0.0685
// sum |v|^2 = 1 + 0.25 + 0.25 + 0 + 0.25 = 1.75, mean 0.35
// convergence time = 1.3 - 1.0 = 0.3 s; rmse_error = sqrt(0.0685);
// rmse_joint = sqrt(0.0685 + 0.35) = sqrt(0.4185); max speed 1.0 m/s.
// Signs (0 skipped): vx + - + . -  -> 3 changes; vy + . . . . -> 0;
//                    vz . + - . +  -> 2;          wz + - + . + -> 2.
// Duration 0.4 s -> oscillation (7.5, 0, 5, 5) 1/s.
std::vector<Sample> handSeries() {
  using V = Eigen::Vector4d;
  return {
      sample(0.9, V(5, 0, 0, 0), V(9, 0, 0, 0), false),
      sample(1.0, V(0.3, 0.4, 0, 0), V(0.6, 0.8, 0, 0.1)),
      sample(1.1, V(0, 0, 0.2, 0), V(-0.3, 0, 0.4, -0.1)),
      sample(1.2, V(0, 0.06, 0, 0.08), V(0.3, 0, -0.4, 0.1)),
      sample(1.3, V(0.05, 0, 0, 0), V(0, 0, 0, 0)),
      sample(1.4, V(0, 0, 0, 0.2), V(-0.3, 0, 0.4, 0.1)),
      sample(1.5, V(0.01, 0, 0, 0), V(-9, 9, -9, 9), false),
  };
}

TEST(RunMetrics, HandComputedSeries) {
  const RunMetrics m = computeRunMetrics(handSeries());
  EXPECT_EQ(m.samples, 5u);
  ASSERT_TRUE(m.convergence_time_s.has_value());
  EXPECT_NEAR(*m.convergence_time_s, 0.3, 1e-12);
  EXPECT_FALSE(m.settling_time_s.has_value());  // the last servoing |e| is 0.2
  EXPECT_NEAR(m.rmse_error, std::sqrt(0.0685), 1e-12);
  EXPECT_NEAR(m.rmse_joint, std::sqrt(0.4185), 1e-12);
  EXPECT_NEAR(m.max_speed, 1.0, 1e-12);
  EXPECT_NEAR(m.duration_s, 0.4, 1e-12);
  EXPECT_EQ(m.sign_changes, Eigen::Vector4i(3, 0, 2, 2));
  EXPECT_LT((m.oscillation_hz - Eigen::Vector4d(7.5, 0.0, 5.0, 5.0)).cwiseAbs().maxCoeff(), 1e-9);
}

// The limiter clipped the first command (generated (1.2, 1.6, 0, 0.1), |v| 2.0, flown
// (0.6, 0.8, 0, 0.1)): rmse_joint scores the flown command, rmse_joint_generated the
// generated one: sum |v_gen|^2 = 4 + 0.25 + 0.25 + 0 + 0.25 = 4.75, mean 0.95.
TEST(RunMetrics, JointRmseOfTheGeneratedCommandScoresWhatTheControllerAskedFor) {
  std::vector<Sample> s = handSeries();
  s[1].u_generated = Eigen::Vector4d(1.2, 1.6, 0, 0.1);
  const RunMetrics m = computeRunMetrics(s);
  EXPECT_NEAR(m.rmse_joint, std::sqrt(0.4185), 1e-12);
  EXPECT_NEAR(m.rmse_joint_generated, std::sqrt(0.0685 + 0.95), 1e-12);
  EXPECT_NEAR(m.max_speed, 1.0, 1e-12);  // what was flown
  // Without a generated command the two are the same.
  EXPECT_EQ(computeRunMetrics(handSeries()).rmse_joint_generated,
            computeRunMetrics(handSeries()).rmse_joint);
}

// Dead-band 0.35: vx 0.6 is +, +-0.3 are inside the band -> 0 changes; vz +-0.4 stay
// outside -> + - + = 2; wz +-0.1 all inside -> 0; vy 0.
TEST(RunMetrics, OscillationDeadBandIgnoresSmallComponents) {
  MetricsSettings s;
  s.oscillation_deadband = 0.35;
  const RunMetrics m = computeRunMetrics(handSeries(), s);
  EXPECT_EQ(m.sign_changes, Eigen::Vector4i(0, 0, 2, 0));
  // The dead-band changes oscillation only.
  EXPECT_NEAR(m.rmse_joint, std::sqrt(0.4185), 1e-12);
}

// The band is open at its edges: |u| <= deadband has no sign (header: "above +deadband",
// "below -deadband"; 0 means every non-zero value has a sign). So an exact hover (u = 0)
// between two negative commands is no sign change at a dead-band of 0, and a command of
// exactly the dead-band is inside it.
TEST(RunMetrics, ValuesOnTheDeadBandEdgeHaveNoSign) {
  using V = Eigen::Vector4d;
  const std::vector<Sample> s = {
      sample(0.0, V(1, 0, 0, 0), V(-0.5, 0.2, 0.3, -0.2)),
      sample(0.1, V(1, 0, 0, 0), V(0.0, -0.2, -0.2, 0.0)),
      sample(0.2, V(1, 0, 0, 0), V(-0.5, 0.2, 0.3, -0.2)),
  };
  MetricsSettings zero;
  zero.oscillation_deadband = 0.0;
  // vx - 0 - : none; vy + - + : 2; vz + - + : 2; wz - 0 - : none.
  EXPECT_EQ(computeRunMetrics(s, zero).sign_changes, Eigen::Vector4i(0, 2, 2, 0));
  MetricsSettings band;
  band.oscillation_deadband = 0.2;
  // vy +-0.2 and wz -0.2 sit on the edge: no sign; vz 0.3 / -0.2 / 0.3: + . + -> none.
  EXPECT_EQ(computeRunMetrics(s, band).sign_changes, Eigen::Vector4i(0, 0, 0, 0));
}

// A pure alternation +1, -1, +1, ... over 11 samples at 0.1 s: 10 changes in 1 s.
TEST(RunMetrics, AlternatingCommandCountsEveryFlip) {
  std::vector<Sample> s;
  for (int k = 0; k <= 10; ++k) {
    const double sgn = k % 2 ? -1.0 : 1.0;
    s.push_back(
        sample(0.1 * k, Eigen::Vector4d(1, 0, 0, 0), Eigen::Vector4d(sgn, 0.2, -sgn * 0.5, 0.0)));
  }
  const RunMetrics m = computeRunMetrics(s);
  EXPECT_EQ(m.sign_changes, Eigen::Vector4i(10, 0, 10, 0));
  EXPECT_NEAR(m.oscillation_hz[0], 10.0, 1e-9);
  EXPECT_NEAR(m.oscillation_hz[3], 0.0, 0.0);
}

// Settling: the start of the final stretch below the threshold. |e| = 0.5, 0.05 (first
// crossing, 1 s), 0.2 (back above), 0.05, 0.03, 0.01 -> settles at 3 s; a non-servoing
// sample after it (above) does not count.
TEST(RunMetrics, SettlingIsTheStartOfTheFinalStretchBelowTheThreshold) {
  using V = Eigen::Vector4d;
  const std::vector<Sample> s = {
      sample(10.0, V(0.5, 0, 0, 0), V::Zero()),     sample(11.0, V(0.05, 0, 0, 0), V::Zero()),
      sample(12.0, V(0, 0.2, 0, 0), V::Zero()),     sample(13.0, V(0, 0, 0.05, 0), V::Zero()),
      sample(14.0, V(0, 0, 0, 0.03), V::Zero()),    sample(15.0, V(0.01, 0, 0, 0), V::Zero()),
      sample(16.0, V(9, 0, 0, 0), V::Zero(), false)};
  const RunMetrics m = computeRunMetrics(s);
  ASSERT_TRUE(m.convergence_time_s.has_value());
  EXPECT_DOUBLE_EQ(*m.convergence_time_s, 1.0);
  ASSERT_TRUE(m.settling_time_s.has_value());
  EXPECT_DOUBLE_EQ(*m.settling_time_s, 3.0);
  // Exactly at the threshold is not below: a last |e| of 0.1 leaves it unsettled.
  std::vector<Sample> t = s;
  t[5].e = V(0.1, 0, 0, 0);
  EXPECT_FALSE(computeRunMetrics(t).settling_time_s.has_value());
}

TEST(RunMetrics, NeverConvergedIsNullopt) {
  // |e| = 0.1, 0.5, 0.1000001: never strictly below 0.1.
  const std::vector<Sample> s = {
      sample(0.0, Eigen::Vector4d(0.1, 0, 0, 0), Eigen::Vector4d::Zero()),
      sample(0.5, Eigen::Vector4d(0, 0.5, 0, 0), Eigen::Vector4d::Zero()),
      sample(1.0, Eigen::Vector4d(0, 0, 0, 0.1000001), Eigen::Vector4d::Zero()),
  };
  const RunMetrics m = computeRunMetrics(s);
  EXPECT_FALSE(m.convergence_time_s.has_value());
  // mean |e|^2 = (0.01 + 0.25 + 0.1000001^2) / 3; v = 0 -> rmse_joint = rmse_error.
  EXPECT_NEAR(m.rmse_error, std::sqrt((0.01 + 0.25 + 0.1000001 * 0.1000001) / 3.0), 1e-12);
  EXPECT_DOUBLE_EQ(m.rmse_joint, m.rmse_error);
  EXPECT_EQ(m.max_speed, 0.0);
}

TEST(RunMetrics, ConvergedAtServoingStartIsZero) {
  const std::vector<Sample> s = {
      sample(2.0, Eigen::Vector4d(1, 0, 0, 0), Eigen::Vector4d::Zero(), false),
      sample(3.0, Eigen::Vector4d(0.01, 0, 0, 0), Eigen::Vector4d::Zero()),
  };
  const RunMetrics m = computeRunMetrics(s);
  ASSERT_TRUE(m.convergence_time_s.has_value());
  EXPECT_EQ(*m.convergence_time_s, 0.0);
  EXPECT_EQ(m.duration_s, 0.0);
  EXPECT_EQ(m.oscillation_hz, Eigen::Vector4d::Zero());  // no duration, no rate
}

TEST(RunMetrics, NoServoingSamplesGivesNaN) {
  const std::vector<Sample> s = {
      sample(0.0, Eigen::Vector4d(0.01, 0, 0, 0), Eigen::Vector4d::Zero(), false)};
  const RunMetrics m = computeRunMetrics(s);
  EXPECT_EQ(m.samples, 0u);
  EXPECT_FALSE(m.convergence_time_s.has_value());
  EXPECT_TRUE(std::isnan(m.rmse_error));
  EXPECT_TRUE(std::isnan(m.rmse_joint));
  EXPECT_TRUE(std::isnan(computeRunMetrics({}).rmse_error));
}

TEST(RunMetrics, BadSettingsThrowNamingTheKey) {
  MetricsSettings s;
  s.oscillation_deadband = -1;
  try {
    computeRunMetrics(handSeries(), s);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "metrics.oscillation_deadband = -1: must be >= 0");
  }
}

TEST(Summarize, MeanAndSampleStddev) {
  // 1, 2, 3: mean 2, sum of squares 2, / (3 - 1) = 1.
  const Stat s = summarize({1.0, 2.0, 3.0});
  EXPECT_EQ(s.n, 3u);
  EXPECT_NEAR(s.mean, 2.0, 1e-15);
  EXPECT_NEAR(s.stddev, 1.0, 1e-15);
  const Stat one = summarize({5.0, std::nan("")});  // NaN skipped
  EXPECT_EQ(one.n, 1u);
  EXPECT_EQ(one.mean, 5.0);
  EXPECT_TRUE(std::isnan(one.stddev));
  const Stat none = summarize({});
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.mean));
}

std::vector<RunMetrics> threeRuns() {
  // Time: 2, 4, never -> 2 converged, mean 3, stddev sqrt(((2-3)^2 + (4-3)^2) / 1) = sqrt 2.
  // rmse_error 0.5, 0.6, 0.7 -> 0.6 +- 0.1; rmse_joint 0.75 x 3 -> 0.75 +- 0.
  // max speed 1, 1, 1; oscillation sums 1, 2, 3 -> 2 +- 1.
  std::vector<RunMetrics> runs(3);
  // Settling: 2.5, 5.5, never -> 2 settled, mean 4, stddev sqrt(4.5).
  runs[0].convergence_time_s = 2.0;
  runs[1].convergence_time_s = 4.0;
  runs[0].settling_time_s = 2.5;
  runs[1].settling_time_s = 5.5;
  for (int i = 0; i < 3; ++i) {
    runs[i].samples = 10;
    runs[i].rmse_error = 0.5 + 0.1 * i;
    runs[i].rmse_joint = 0.75;
    runs[i].max_speed = 1.0;
    runs[i].oscillation_hz = Eigen::Vector4d(0.25, 0.25, 0.25, 0.25) * (i + 1);
  }
  return runs;
}

TEST(Aggregate, ConvergenceTimeOverConvergedRunsOnly) {
  const VariantSummary v = aggregate("tcmpc", threeRuns());
  EXPECT_EQ(v.method, "tcmpc");
  EXPECT_EQ(v.runs, 3u);
  EXPECT_EQ(v.converged, 2u);
  EXPECT_EQ(v.convergence_time_s.n, 2u);
  EXPECT_NEAR(v.convergence_time_s.mean, 3.0, 1e-15);
  EXPECT_NEAR(v.convergence_time_s.stddev, std::sqrt(2.0), 1e-15);
  EXPECT_EQ(v.settled, 2u);
  EXPECT_NEAR(v.settling_time_s.mean, 4.0, 1e-15);
  EXPECT_NEAR(v.settling_time_s.stddev, std::sqrt(4.5), 1e-15);
  EXPECT_NEAR(v.rmse_error.mean, 0.6, 1e-15);
  EXPECT_NEAR(v.rmse_error.stddev, 0.1, 1e-15);
  EXPECT_NEAR(v.rmse_joint.stddev, 0.0, 1e-15);
  EXPECT_NEAR(v.oscillation_hz.mean, 2.0, 1e-15);
  EXPECT_NEAR(v.oscillation_hz.stddev, 1.0, 1e-15);
}

TEST(Tables, MarkdownAndCsvText) {
  std::vector<RunMetrics> never(1);  // one run that never converged
  never[0].samples = 4;
  never[0].rmse_error = 0.75;
  never[0].rmse_joint = 0.9;
  never[0].max_speed = 0.5;
  const std::vector<VariantSummary> rows = {aggregate("tcmpc", threeRuns()),
                                            aggregate("ibvs, raw", never)};
  EXPECT_EQ(markdownTable(rows),
            "| Method | Time (s) | Settling (s) | RMSE_error | RMSE_joint | Max speed (m/s) "
            "| Oscillation (1/s) | Converged |\n"
            "|---|---|---|---|---|---|---|---|\n"
            "| tcmpc | 3.000 ± 1.414 | 4.000 ± 2.121 | 0.6000 ± 0.1000 | 0.7500 ± 0.0000 "
            "| 1.000 ± 0.000 | 2.000 ± 1.000 | 2/3 |\n"
            "| ibvs, raw | - | - | 0.7500 | 0.9000 | 0.500 | 0.000 | 0/1 |\n");
  EXPECT_EQ(csvTable(rows),
            "method,runs,converged,time_s_mean,time_s_std,settling_s_mean,settling_s_std,"
            "rmse_error_mean,rmse_error_std,"
            "rmse_joint_mean,rmse_joint_std,max_speed_mean,max_speed_std,oscillation_hz_mean,"
            "oscillation_hz_std\n"
            "tcmpc,3,2,3,1.41421356,4,2.12132034,0.6,0.1,0.75,0,1,0,2,1\n"
            "\"ibvs, raw\",1,0,,,,,0.75,,0.9,,0.5,,0,\n");
}

}  // namespace
}  // namespace tcmpc::metrics
