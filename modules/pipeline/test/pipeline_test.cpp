#include "tcmpc/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <optional>
#include <vector>

#include "tcmpc/control/ibvs.h"
#include "tcmpc/control/mpc.h"
#include "tcmpc/features/target.h"

namespace tcmpc::pipeline {
namespace {

PipelineSettings ibvsSettings() {
  PipelineSettings s;
  s.mount = features::makeMount(features::MountKind::kForward, Eigen::Vector3d::Zero());
  s.desired = features::desiredFor(features::TargetSettings{}, s.mount.kind);
  s.control.controller = control::ControllerKind::kIbvs;
  s.use_kf = false;  // raw measurements unless a test turns the filter on
  // The filter these tests derive by hand: the white tracking error, no motion noise, no
  // adaptive noise, no slow detector error, independent corner errors, the 99 % gate (the
  // defaults before the tracking error became a state); tests of those turn them on.
  s.kf.tracking_error = estimation::TrackingError::kWhite;
  s.kf.velocity_noise_std << 0.077, 0.061, 0.015, 0.001;
  s.kf.process_noise_std << 0.003, 0.003, 0.003, 0.01;
  s.kf.motion_noise_fraction = 0.0;
  s.kf.adaptive_noise_time_s = 0.0;
  s.kf.pixel_noise_std = 0.075;
  s.kf.pixel_noise_scale.setOnes();
  s.kf.detector_error_std = 0.0;
  s.kf.nis_gate = 13.28;
  return s;
}

Observation seen(const PipelineSettings& s, const Eigen::Vector3d& c_t_tag) {
  Observation o;
  o.detected = true;
  o.pixels = features::toPixels(features::projectTag(Eigen::Matrix3d::Identity(), c_t_tag, 0.3),
                                s.intrinsics);
  return o;
}

TEST(Pipeline, AtTheDesiredViewTheErrorAndCommandVanish) {
  const PipelineSettings s = ibvsSettings();
  Pipeline p(s);
  const StepRecord r = p.step(seen(s, {0.0, 0.0, 1.0}));
  EXPECT_TRUE(r.servoing);
  EXPECT_LT(r.e_norm, 1e-9);
  EXPECT_LT(r.u.norm(), 1e-9);
}

TEST(Pipeline, TagFarAheadCommandsForwardMotionWithinTheSpeedLimit) {
  const PipelineSettings s = ibvsSettings();
  Pipeline p(s);
  const StepRecord r = p.step(seen(s, {0.0, 0.0, 3.0}));
  EXPECT_GT(r.e[2], 1.0);  // a_n above a_n* = 1
  EXPECT_GT(r.u[0], 0.0);  // fly forward (body x)
  EXPECT_LE(r.u.head<3>().norm(), s.limiter.max_speed + 1e-12);
  EXPECT_TRUE(r.limited);
}

TEST(Pipeline, TagToTheRightCommandsRightwardMotion) {
  const PipelineSettings s = ibvsSettings();
  Pipeline p(s);
  const StepRecord r = p.step(seen(s, {0.3, 0.0, 1.0}));
  EXPECT_GT(r.e[0], 0.0);
  EXPECT_GT(r.u[1] + 0.0 * r.u[3], 0.0);  // body y is right
}

TEST(Pipeline, NoDetectionWithoutEstimatorHovers) {
  Pipeline p(ibvsSettings());
  Observation o;
  o.detected = false;
  const StepRecord r = p.step(o);
  EXPECT_TRUE(r.hover);
  EXPECT_FALSE(r.servoing);
  EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
}

TEST(Pipeline, DegenerateCornersAreAFaultAndHover) {
  const PipelineSettings s = ibvsSettings();
  Pipeline p(s);
  Observation o;
  o.detected = true;
  for (auto& c : o.pixels) c = Eigen::Vector2d(100.0, 100.0);
  const StepRecord r = p.step(o);
  EXPECT_TRUE(r.hover);
  EXPECT_EQ(r.fault, Fault::kDegenerateCorners);
  EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
}

TEST(Pipeline, GivenTheKalmanFilterWhenFramesAreMissingThenItCoastsThenHoversExactlyThenResumes) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.kf.max_coast_s = 0.2;  // 6 frames at 30 Hz
  Pipeline p(s);
  Observation o = seen(s, {0.2, 0.1, 2.0});
  double t = 0.0;
  for (int k = 0; k < 10; ++k, t += s.control.ts) {
    o.t = t;
    const StepRecord r = p.step(o);
    // The first detection waits for a second one to confirm it, then servoing starts.
    ASSERT_EQ(r.servoing, k > 0) << "frame " << k;
    ASSERT_FALSE(r.predicted);
    ASSERT_FALSE(r.lost);
  }
  // GIVEN the tag disappears: the controller runs on the prediction while coasting,
  Observation gone;
  int coasted = 0;
  StepRecord r;
  for (int k = 0; k < 30; ++k, t += s.control.ts) {
    gone.t = t;
    r = p.step(gone);
    if (r.predicted) {
      ++coasted;
      EXPECT_TRUE(r.servoing);
      EXPECT_GT(r.u.norm(), 0.0);
      EXPECT_GT(r.kf_trace, 0.0);
    }
  }
  EXPECT_GE(coasted, 5);
  EXPECT_LE(coasted, 6);
  // THEN after max_coast_s the target is lost and the command is exactly zero (hover),
  EXPECT_TRUE(r.lost);
  EXPECT_TRUE(r.hover);
  EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
  // AND when the tag is detected again, servoing resumes once a second detection confirms
  // the first (a lone detection could be an outlier): hover one more frame, then servo.
  o.t = t;
  const StepRecord first = p.step(o);
  EXPECT_TRUE(first.detected);
  EXPECT_TRUE(first.hover);
  EXPECT_EQ(first.u, Eigen::Vector4d::Zero());
  o.t = t + s.control.ts;
  const StepRecord back = p.step(o);
  EXPECT_TRUE(back.servoing);
  EXPECT_TRUE(back.detected);
  EXPECT_FALSE(back.lost);
  EXPECT_GT(back.u.norm(), 0.0);
}

TEST(Pipeline, GivenServoingWithoutEstimatorWhenTheTagIsLostThenTheVeryNextCommandIsExactlyZero) {
  const PipelineSettings s = ibvsSettings();
  Pipeline p(s);
  const StepRecord moving = p.step(seen(s, {0.2, 0.1, 2.0}));
  ASSERT_TRUE(moving.servoing);
  ASSERT_GT(moving.u.norm(), 0.1);  // a real command that hover must not keep
  Observation gone;
  gone.t = s.control.ts;
  const StepRecord r = p.step(gone);
  EXPECT_TRUE(r.hover);
  EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
  EXPECT_EQ(r.u_raw, Eigen::Vector4d::Zero());
}

// GIVEN the filter has declared the target lost after coasting under a real command,
// WHEN the pipeline hovers, THEN every later prediction uses the command actually sent,
// zero: the vehicle model's velocity is zero (no lag here, so a stale command would
// show as itself), the state does not move, the covariance grows by exactly
// trace Q(L_u, ts) per frame, and every hover command is zero.
TEST(Pipeline, GivenTheKalmanFilterWhenHoveringAfterLossThenItPredictsWithTheZeroCommandSent) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.kf.max_coast_s = 0.2;
  s.kf.velocity_lag_s.setZero();
  s.kf.tracking_error = estimation::TrackingError::kWhite;  // Q exactly processNoise()
  Pipeline p(s);
  const double ts = s.control.ts;
  Observation o = seen(s, {0.2, 0.1, 2.0});
  double t = 0.0;
  for (int k = 0; k < 10; ++k, t += ts) {
    o.t = t;
    p.step(o);
  }
  Observation gone;
  double last_coast_speed = 0.0;
  std::vector<double> lost_traces;
  Eigen::Vector4d lost_estimate = Eigen::Vector4d::Zero();
  for (int k = 0; k < 20; ++k, t += ts) {
    gone.t = t;
    const StepRecord r = p.step(gone);
    if (r.predicted) last_coast_speed = r.u.head<3>().norm();
    if (r.lost) {
      EXPECT_TRUE(r.hover) << "frame " << k;
      EXPECT_EQ(r.u, Eigen::Vector4d::Zero()) << "frame " << k;
      if (!lost_traces.empty()) {
        EXPECT_EQ(p.filter().modelVelocity(), Eigen::Vector4d::Zero()) << "frame " << k;
        EXPECT_EQ(p.filter().estimate(), lost_estimate) << "frame " << k;
      }
      lost_estimate = p.filter().estimate();
      lost_traces.push_back(r.kf_trace);
    }
  }
  ASSERT_GT(last_coast_speed, 0.1);  // the last command before the loss was a real one
  ASSERT_GE(lost_traces.size(), 10u);
  const double q0 = estimation::KalmanFilter(s.kf).processNoise(p.lastInteraction(), ts).trace();
  for (size_t i = 1; i < lost_traces.size(); ++i)
    EXPECT_NEAR(lost_traces[i] - lost_traces[i - 1], q0, 1e-12) << "lost frame " << i;
}

// GIVEN the filter tracking a tag so far ahead that the limiter scales the command,
// WHEN the next frame has no detection, THEN the filter predicted with the command sent
// (after the limiter), not the controller's raw output: with no vehicle lag the estimate
// moved by exactly ts L_u u_sent, the model velocity is u_sent, and the covariance grew
// by exactly Q(L_u, ts).
TEST(Pipeline, GivenALimitedCommandThenTheFilterPredictsWithTheCommandSentNotTheRawOne) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.control.ibvs.lambda = 1.5;
  s.kf.velocity_lag_s.setZero();
  s.kf.tracking_error = estimation::TrackingError::kWhite;  // Q exactly processNoise()
  Pipeline p(s);
  const double ts = s.control.ts;
  Observation o = seen(s, {0.1, -0.05, 3.0});
  StepRecord sent;
  for (int k = 0; k < 5; ++k, o.t += ts) sent = p.step(o);
  ASSERT_TRUE(sent.servoing);
  ASSERT_TRUE(sent.limited);  // u_raw is well above the 1 m/s limit
  ASSERT_GT(sent.u_raw.head<3>().norm(), 1.5);
  const auto m = p.featureModel().measure(features::toNormalized(o.pixels, s.intrinsics));
  ASSERT_TRUE(m.has_value());
  features::Measurement est;
  est.q = sent.q;  // the estimate the command was computed from
  est.shape = m->shape;
  // on the tag plane of the last measurement, as the command was
  ASSERT_EQ(p.heldPlane().source, features::PlaneSource::kTag);
  const features::Interaction L = p.featureModel().inputInteraction(est, p.heldPlane().plane);
  ASSERT_EQ(L.status, features::InteractionStatus::kOk);
  ASSERT_LT((L.L_u - p.lastInteraction()).cwiseAbs().maxCoeff(), 1e-12);

  Observation gone;
  gone.t = o.t;
  const StepRecord r = p.step(gone);
  ASSERT_TRUE(r.predicted);
  EXPECT_LT((r.q - (sent.q + ts * L.L_u * sent.u)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(p.filter().modelVelocity(), sent.u);
  const double q_sent = estimation::KalmanFilter(s.kf).processNoise(L.L_u, ts).trace();
  EXPECT_NEAR(r.kf_trace - sent.kf_trace, q_sent, 1e-12);
}

// frame_times (live): a frame the camera dropped is predicted over, two periods, not one.
TEST(Pipeline, GivenFrameTimesThenTheFilterPredictsOverTheObservationsOwnInterval) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.kf.velocity_lag_s.setZero();
  const double ts = s.control.ts;
  for (const bool frame_times : {false, true}) {
    s.frame_times = frame_times;
    Pipeline p(s);
    Observation o = seen(s, {0.1, -0.05, 3.0});
    StepRecord sent;
    for (int k = 0; k < 5; ++k, o.t += ts) sent = p.step(o);
    ASSERT_TRUE(sent.servoing);
    const Eigen::Matrix4d L = p.lastInteraction();
    Observation gone;
    gone.t = o.t - ts + 2.0 * ts;  // the next frame was dropped: this one is 2 ts later
    const StepRecord r = p.step(gone);
    ASSERT_TRUE(r.predicted);
    const double dt = frame_times ? 2.0 * ts : ts;
    EXPECT_LT((r.q - (sent.q + dt * L * sent.u)).cwiseAbs().maxCoeff(), 1e-12) << frame_times;
  }
}

// A live-like run: the tag drifting across the view, every fourth frame dropped by the
// camera (frame_times predicts over the gap) and every seventh undetected. With
// `command_t`, each frame's command leaves `age(k)` after its capture.
std::vector<StepRecord> flyLive(PipelineSettings s, estimation::KfLatency latency,
                                const std::function<std::optional<double>(int)>& age) {
  s.use_kf = true;
  s.frame_times = true;
  s.kf.latency = latency;
  Pipeline p(s);
  std::vector<StepRecord> out;
  for (int k = 0; k < 40; ++k) {
    if (k % 4 == 3) continue;
    Observation o = k % 7 == 6 ? Observation{}
                               : seen(s, {0.3 - 0.01 * k, -0.1 + 0.004 * k, 3.0 - 0.02 * k});
    o.t = k * s.control.ts;
    if (const std::optional<double> a = age(k)) o.command_t = o.t + *a;
    out.push_back(p.step(o));
  }
  return out;
}

// kf.latency per_frame: GIVEN each frame's command leaving exactly kf.latency_s after its
// capture (command_t), THEN the features the controller gets and the commands are those
// of kf.latency fixed with no command times, to 1e-9 (the filter agrees to 1e-12); and
// without command times per_frame is fixed, bit for bit (simulate, replay).
TEST(Pipeline, GivenCommandTimesAsOldAsLatencySThenPerFrameFliesAsTheFixedLatency) {
  PipelineSettings s = ibvsSettings();
  s.kf.latency_s = 0.05;
  const auto none = [](int) { return std::optional<double>(); };
  const auto latency = [&](int) { return std::optional<double>(s.kf.latency_s); };
  const std::vector<StepRecord> fixed = flyLive(s, estimation::KfLatency::kFixed, none);
  const std::vector<StepRecord> aged = flyLive(s, estimation::KfLatency::kPerFrame, latency);
  const std::vector<StepRecord> unaged = flyLive(s, estimation::KfLatency::kPerFrame, none);
  ASSERT_EQ(fixed.size(), aged.size());
  int servoing = 0;
  for (size_t i = 0; i < fixed.size(); ++i) {
    servoing += fixed[i].servoing;
    EXPECT_LT((aged[i].q - fixed[i].q).cwiseAbs().maxCoeff(), 1e-9) << "record " << i;
    EXPECT_LT((aged[i].u - fixed[i].u).cwiseAbs().maxCoeff(), 1e-9) << "record " << i;
    EXPECT_EQ(unaged[i].q, fixed[i].q) << "record " << i;
    EXPECT_EQ(unaged[i].u, fixed[i].u) << "record " << i;
  }
  EXPECT_GT(servoing, 20);
}

// GIVEN ages that differ per frame (20 to 80 ms), THEN per_frame's commands differ from a
// fixed latency_s at the mean age: each frame is predicted over its own age.
TEST(Pipeline, GivenAgesThatDifferPerFrameThenTheCommandsDifferFromTheMeanLatency) {
  PipelineSettings s = ibvsSettings();
  s.kf.latency_s = 0.05;
  const auto jitter = [](int k) { return std::optional<double>(0.02 + 0.06 * ((k * 7) % 11) / 10.0); };
  const auto mean = [&](int) { return std::optional<double>(s.kf.latency_s); };
  const std::vector<StepRecord> a = flyLive(s, estimation::KfLatency::kPerFrame, jitter);
  const std::vector<StepRecord> b = flyLive(s, estimation::KfLatency::kPerFrame, mean);
  double most = 0.0;
  for (size_t i = 0; i < a.size(); ++i) most = std::max(most, (a[i].u - b[i].u).norm());
  EXPECT_GT(most, 1e-4);
}

// kf_input flown: the next prediction moves the features with the command the recording
// says was flown at this frame, not with the one this pipeline computed; none: with no
// command at all.
TEST(Pipeline, GivenFlownCommandsThenTheFilterPredictsWithThemAndWithNoneWithoutAny) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.kf.velocity_lag_s.setZero();
  const double ts = s.control.ts;
  const Eigen::Vector4d flown(0.3, -0.2, 0.1, 0.2);
  for (const KfInput input : {KfInput::kCommands, KfInput::kFlown, KfInput::kNone}) {
    s.kf_input = input;
    Pipeline p(s);
    Observation o = seen(s, {0.1, -0.05, 3.0});
    o.u_flown = flown;
    StepRecord sent;
    for (int k = 0; k < 5; ++k, o.t += ts) sent = p.step(o);
    ASSERT_TRUE(sent.servoing);
    ASSERT_GT((sent.u - flown).norm(), 0.1);  // the controller asks for something else
    const Eigen::Matrix4d L = p.lastInteraction();
    Observation gone;
    gone.t = o.t;
    const StepRecord r = p.step(gone);
    ASSERT_TRUE(r.predicted);
    const Eigen::Vector4d u = input == KfInput::kFlown ? flown : sent.u;
    if (input == KfInput::kNone) {
      // The features' own rate: they did not move while seen, so neither does the estimate.
      EXPECT_LT((r.q - sent.q).cwiseAbs().maxCoeff(), 1e-9) << common::enumName(input);
    } else {
      EXPECT_LT((r.q - (sent.q + ts * L * u)).cwiseAbs().maxCoeff(), 1e-12)
          << common::enumName(input);
    }
  }
}

// With the filter on, the controller runs on the estimate with the shape (centred
// moments) of the latest detection. GIVEN a tag turned one way far away, then turned
// the other way close by (theta != 0, so the yaw-rate column, where the shape enters,
// carries a command), WHEN servoing on the second view, THEN the command is exactly ibvs
// on the estimate with the interaction matrix of the second view's shape, not the first's.
TEST(Pipeline, GivenTheKalmanFilterThenTheInteractionUsesTheShapeOfTheLatestDetection) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  Pipeline p(s);
  const Eigen::Matrix3d tilted =
      Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Observation first;
  first.detected = true;
  first.pixels = features::toPixels(
      features::projectTag(tilted, Eigen::Vector3d(-0.2, 0.1, 2.5), 0.3), s.intrinsics);
  Observation second;
  second.detected = true;
  second.pixels = features::toPixels(
      features::projectTag(Eigen::AngleAxisd(-0.25, Eigen::Vector3d::UnitY()).toRotationMatrix(),
                           Eigen::Vector3d(0.1, 0.05, 1.2), 0.3),
      s.intrinsics);
  double t = 0.0;
  for (int k = 0; k < 4; ++k, t += s.control.ts) {
    Observation o = first;
    o.t = t;
    p.step(o);
  }
  StepRecord r;
  for (int k = 0; k < 4; ++k, t += s.control.ts) {
    Observation o = second;
    o.t = t;
    r = p.step(o);
  }
  ASSERT_TRUE(r.servoing);
  ASSERT_FALSE(r.predicted);
  ASSERT_GT(std::abs(r.e[3]), 0.1);
  const auto m1 = p.featureModel().measure(features::toNormalized(first.pixels, s.intrinsics));
  const auto m2 = p.featureModel().measure(features::toNormalized(second.pixels, s.intrinsics));
  ASSERT_TRUE(m1 && m2);
  ASSERT_GT(std::abs(m1->shape.n20 - m2->shape.n20), 1e-4);  // the two shapes differ
  features::Measurement est;
  est.q = r.q;
  est.shape = m2->shape;
  // ... and the tag plane of the latest detection.
  const features::PlaneEstimate plane = p.featureModel().plane(
      features::toNormalized(second.pixels, s.intrinsics), *m2, s.intrinsics.px);
  ASSERT_EQ(plane.source, features::PlaneSource::kTag);
  EXPECT_EQ(r.plane, features::PlaneSource::kTag);
  const features::Interaction L = p.featureModel().inputInteraction(est, plane.plane);
  ASSERT_EQ(L.status, features::InteractionStatus::kOk);
  control::IbvsController ibvs(s.control.ibvs);
  const control::ControlOutput want = ibvs.update({r.e, L.L_u});
  EXPECT_LT((r.u_raw - want.u).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Pipeline, GivenTheKalmanFilterAnOutlierIsRejectedAndTheEstimateIsUsed) {
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  Pipeline p(s);
  Observation o = seen(s, {0.2, 0.1, 2.0});
  for (int k = 0; k < 10; ++k) p.step(o);
  Observation bad = o;
  bad.pixels[1] += Eigen::Vector2d(60.0, -40.0);  // one corner displaced
  const StepRecord r = p.step(bad);
  EXPECT_TRUE(r.rejected);
  EXPECT_TRUE(r.predicted);
  EXPECT_GT(r.nis, s.kf.nis_gate);
}

// GIVEN tcmpc with the corner rows and the filter (the parallel plane, so that only the
// corners can differ), the tag past the window's right edge, WHEN a frame's detection is an
// outlier the filter gates out, THEN the corner rows are those of a frame without a
// detection: the outlier's corners do not shape them.
TEST(Pipeline, GivenTheKalmanFilterAGatedOutlierDoesNotShapeTheCornerRows) {
  PipelineSettings s = ibvsSettings();
  s.control.controller = control::ControllerKind::kTcmpc;
  ASSERT_EQ(s.control.mpc.state_set, control::StateSet::kCorners);  // the default
  s.features.plane = features::PlaneKind::kParallel;
  s.use_kf = true;
  Pipeline with_outlier(s), without(s);
  const Observation o = seen(s, {0.55, 0.1, 1.5});
  for (int k = 0; k < 10; ++k) {
    with_outlier.step(o);
    without.step(o);
  }
  Observation bad = o;
  bad.pixels[1] += Eigen::Vector2d(60.0, -40.0);  // one corner displaced
  Observation none = o;
  none.detected = false;
  const StepRecord a = with_outlier.step(bad), b = without.step(none);
  ASSERT_TRUE(a.rejected);
  ASSERT_TRUE(a.servoing && b.servoing);
  const auto cornerRows = [](const Pipeline& p) {
    const auto& mpc = dynamic_cast<const control::MpcController&>(p.controller());
    qp::Problem qp;
    Eigen::VectorXd x;
    qp::Info info;
    EXPECT_TRUE(mpc.lastQp(&qp, &x, &info));
    const control::MpcRowLayout& l = mpc.rows();
    const int n = 4 * mpc.horizon(), rows = l.staged - l.corners;
    Eigen::MatrixXd out(rows, n + 1);
    out << qp.G.block(l.corners, 0, rows, n), qp.w.segment(l.corners, rows);
    return out;
  };
  const Eigen::MatrixXd ra = cornerRows(with_outlier), rb = cornerRows(without);
  EXPECT_GT(rb.cwiseAbs().maxCoeff(), 0.0);  // the rows are on
  EXPECT_LT((ra - rb).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Pipeline, APredictionWithoutAValidInteractionIsAFaultAndHovers) {
  // GIVEN the filter coasting under a gain so high (lambda ts = 3.3) that the predicted
  // error oscillates with growing amplitude, so the predicted a_n soon crosses zero,
  PipelineSettings s = ibvsSettings();
  s.use_kf = true;
  s.kf.max_coast_s = 10.0;
  s.control.ibvs.lambda = 100.0;
  s.limiter.max_speed = 1000.0;
  s.limiter.max_yaw_rate = 1000.0;
  Pipeline p(s);
  Observation o = seen(s, {0.0, 0.0, 2.0});
  for (int k = 0; k < 3; ++k) p.step(o);
  // WHEN the tag disappears and the prediction keeps moving, THEN every frame is either a
  // finite command or a hover with a fault, never an exception.
  Observation gone;
  bool faulted = false;
  for (int k = 0; k < 300; ++k) {
    StepRecord r;
    ASSERT_NO_THROW(r = p.step(gone));
    ASSERT_TRUE(r.u.allFinite());
    if (r.fault != Fault::kNone) {
      faulted = true;
      EXPECT_TRUE(r.hover);
      EXPECT_EQ(r.u, Eigen::Vector4d::Zero());
    }
  }
  EXPECT_TRUE(faulted);  // the predicted a_n did cross zero: the guarded path ran
}

// GIVEN the detector's slow error (kf.detector_error_std 0.5 px, 0.3 s) on a still tag
// WHEN the tag then appears shifted, once right after a detection and once after ten
// frames without one THEN the shift's NIS after the gap is less than half of it after one
// frame: the error decorrelates with the time since the last measurement,
// 1 - exp(-2 gap / T), 0.91 against 0.20 of its variance; without the slow error the two
// NIS agree within 10 % (only the tiny process noise grew).
TEST(Pipeline, GivenTheDetectorErrorThenTheShiftAfterAGapIsLessSurprising) {
  const auto nisOfShift = [](double detector_px, int gap_frames) {
    PipelineSettings s = ibvsSettings();
    s.use_kf = true;
    s.kf.model = estimation::KfModel::kRandomWalk;
    s.kf.process_noise_std = Eigen::Vector4d::Constant(1e-6);
    s.kf.velocity_noise_std.setZero();
    s.kf.pixel_noise_std = 0.05;
    s.kf.detector_error_std = detector_px;
    s.kf.detector_error_time_s = 0.3;
    s.kf.max_coast_s = 1.0;
    Pipeline p(s);
    Observation o = seen(s, {0.2, 0.1, 2.0});
    const Observation gone;
    double t = 0.0;
    for (int k = 0; k < 30; ++k, t += s.control.ts) {
      Observation f = k < 30 - gap_frames ? o : gone;
      f.t = t;
      p.step(f);
    }
    Observation shifted = seen(s, {0.2005, 0.1, 2.0});
    shifted.t = t;
    return p.step(shifted).nis;
  };
  const double slow_1 = nisOfShift(0.5, 0), slow_gap = nisOfShift(0.5, 10);
  const double white_1 = nisOfShift(0.0, 0), white_gap = nisOfShift(0.0, 10);
  ASSERT_GT(slow_1, 0.0);
  ASSERT_GT(white_1, 0.0);
  EXPECT_LT(slow_gap, 0.5 * slow_1);
  EXPECT_NEAR(white_gap / white_1, 1.0, 0.1);
}

TEST(Pipeline, FramesAreNumberedInOrder) {
  Pipeline p(ibvsSettings());
  Observation o;
  EXPECT_EQ(p.step(o).frame, 0);
  EXPECT_EQ(p.step(o).frame, 1);
}

}  // namespace
}  // namespace tcmpc::pipeline
