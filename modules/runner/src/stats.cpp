#include "tcmpc/runner/stats.h"

#include <algorithm>
#include <cmath>

namespace tcmpc::runner {
namespace {
constexpr double kTol = 1e-9;    // bounds, on exact values
constexpr double kQpTol = 1e-6;  // a QP solution's own bound excess, before clamping

std::optional<double> finiteOrNone(double v) {
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}
}  // namespace

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  // Nearest rank ceil(p n), at least 1: p = 0 is the smallest value (without the floor,
  // rank 0 wrapped the size_t index round to the largest).
  const size_t rank = std::max<size_t>(1, static_cast<size_t>(std::ceil(p * v.size())));
  return v[std::min(v.size(), rank) - 1];
}

RunStats::RunStats(const control::MpcSettings& bounds, const metrics::MetricsSettings& metrics,
                   int expected_frames)
    : bounds_(bounds), metrics_(metrics) {
  if (expected_frames > 0) {
    samples_.reserve(static_cast<size_t>(expected_frames));
    solve_us_.reserve(static_cast<size_t>(expected_frames));
  }
}

void RunStats::add(const pipeline::StepRecord& r, const std::optional<Eigen::Vector4d>& e_score,
                   const DetectionRow& det, const TruthRow* truth) {
  ++frames_;
  detected_ += r.detected;
  softened_ += r.control.softened;
  const bool interrupt = r.fault == pipeline::Fault::kInterrupted;
  interrupted_ = interrupted_ || interrupt;
  faults_ += r.fault != pipeline::Fault::kNone && !interrupt;
  // Once the mission is done the command is hover whatever the filter does (the tag
  // leaves the view as the vehicle stops before it): its coasting no longer counts.
  const bool flying = r.phase != pipeline::Phase::kDone;
  const bool coasting = r.predicted && flying;
  coasted_ += coasting;
  rejected_ += r.rejected && flying;
  target_lost_ = target_lost_ || (r.lost && flying);
  coast_run_ = coasting ? coast_run_ + 1 : 0;
  max_coast_run_ = std::max(max_coast_run_, coast_run_);
  const bool mission_servo =
      r.phase == pipeline::Phase::kAcquire || r.phase == pipeline::Phase::kServo;
  servoing_phase_ = (servoing_phase_ || r.servoing) && mission_servo;
  const bool fused_update = flying && r.kf_status == estimation::KfStatus::kAccepted;
  if (fused_update) {
    ++kf_updates_;
    nis_sum_ += r.nis;
  }
  addInnovation(fused_update && r.innovation.allFinite() ? &r.innovation : nullptr);
  if (truth && truth->valid && flying && r.detected) {
    const bool fused = estimation::fusedMeasurement(r.kf_status);
    if (truth->outlier) {
      ++outliers_planted_;
      outliers_fused_ += fused;
    } else {
      // Counted where the controller flies on the filter's output (acquire and servo);
      // the traverse flies a fixed command, its onset a pitch transient the filter's
      // prediction does not model.
      clean_rejected_ += r.rejected && mission_servo;
      if (std::isfinite(truth->meas_nees)) meas_nees_.push_back(truth->meas_nees);
    }
  }
  // The detector's accuracy where the scoring is: the traverse flies the tag out of the
  // image edge and through the gate posts' shadow on purpose.
  if (truth && truth->corner_error_valid && mission_servo) {
    corner_sq_ += truth->corner_error.squaredNorm();
    corner_n_ += 8;
    if (have_prev_corner_) {
      const Eigen::Matrix<double, 2, 4> d = truth->corner_error - prev_corner_;
      for (int i = 0; i < 8; ++i) jitter_abs_.push_back(std::abs(d(i)));
    }
    prev_corner_ = truth->corner_error;
  }
  have_prev_corner_ = truth && truth->corner_error_valid && mission_servo;
  if (r.phase == pipeline::Phase::kServo) {
    ++servo_frames_;
    servo_detected_ += r.detected;
    out_of_view_ += truth && truth->valid && !truth->tag_in_fov;
  }
  if (det.ran) detect_us_.push_back(det.detect_us);
  roi_detections_ += det.source == detection::Source::kRoi;
  full_frame_detections_ += det.source == detection::Source::kFullFrame;
  servoing_frames_ += r.servoing;
  if (r.servoing && mission_servo) {
    // Controllers with bounds: how far the QP's solution left them (the clamp after it
    // would hide that). Others: their raw output against the same physical bounds.
    limited_ += r.limited;
    const bool out_of_bounds = r.control.has_qp
                                   ? r.control.bound_excess > kQpTol
                                   : (((r.u_raw - bounds_.u_max).array() > kTol).any() ||
                                      ((bounds_.u_min - r.u_raw).array() > kTol).any());
    input_violations_ += out_of_bounds;
  }
  if (servoing_phase_ && e_score) {
    if (((*e_score - bounds_.e_max).array() > kTol).any() ||
        ((bounds_.e_min - *e_score).array() > kTol).any())
      ++state_violations_;
    final_error_ = e_score->norm();
  }
  if (r.control.has_qp) solve_us_.push_back(r.control.qp_solve_us);
  samples_.push_back({r.t, e_score.value_or(Eigen::Vector4d::Zero()), r.u,
                      servoing_phase_ && e_score.has_value(), r.u_raw});
}

void RunStats::addInnovation(const Eigen::Vector4d* nu) {
  if (!nu) {
    have_nu_prev_ = false;  // the next update's predecessor was not an update
    return;
  }
  nu_sq_ += nu->cwiseAbs2();
  if (have_nu_prev_) {
    nu_lag_ += nu->cwiseProduct(nu_prev_);
    nu_prev_sq_ += nu_prev_.cwiseAbs2();
    nu_next_sq_ += nu->cwiseAbs2();
  }
  nu_prev_ = *nu;
  have_nu_prev_ = true;
}

void RunStats::fill(RunSummary* s, double ts, bool record_timing) const {
  const metrics::RunMetrics m = metrics::computeRunMetrics(samples_, metrics_);
  s->frames = frames_;
  s->duration_s = frames_ * ts;
  s->detected_frames = detected_;
  s->servoing_frames = servoing_frames_;
  s->convergence_time_s = m.convergence_time_s;
  s->settling_time_s = m.settling_time_s;
  s->limited_steps = limited_;
  s->rmse_error = finiteOrNone(m.rmse_error);
  s->rmse_joint = finiteOrNone(m.rmse_joint);
  s->rmse_joint_generated = finiteOrNone(m.rmse_joint_generated);
  s->max_speed = finiteOrNone(m.max_speed);
  s->final_error_norm = final_error_;
  s->oscillation_hz = m.oscillation_hz;
  s->input_violations = input_violations_;
  s->state_violations = state_violations_;
  s->softened_steps = softened_;
  s->servo_frames = servo_frames_;
  s->servo_detected_frames = servo_detected_;
  s->tag_out_of_view_frames = out_of_view_;
  s->detect_us_median = record_timing ? percentile(detect_us_, 0.5) : 0.0;
  s->detect_us_p99 = record_timing ? percentile(detect_us_, 0.99) : 0.0;
  s->roi_detections = roi_detections_;
  s->full_frame_detections = full_frame_detections_;
  s->qp_solves = solve_us_.size();
  s->qp_solve_us_median = record_timing ? percentile(solve_us_, 0.5) : 0.0;
  s->qp_solve_us_p99 = record_timing ? percentile(solve_us_, 0.99) : 0.0;
  s->faults = faults_;
  s->frames_coasted = coasted_;
  s->max_coast_s = max_coast_run_ * ts;
  s->rejected_measurements = rejected_;
  s->kf_updates = kf_updates_;
  if (kf_updates_ > 0) s->nis_mean = nis_sum_ / kf_updates_;
  if (kf_updates_ > 0) s->innovation_var = nu_sq_ / kf_updates_;
  for (int i = 0; i < 4; ++i) {
    const double den = std::sqrt(nu_prev_sq_[i] * nu_next_sq_[i]);
    s->innovation_lag1[i] = den > 0.0 ? nu_lag_[i] / den : 0.0;
  }
  s->outliers_planted = outliers_planted_;
  s->outliers_fused = outliers_fused_;
  s->clean_rejected = clean_rejected_;
  if (!meas_nees_.empty()) s->meas_nees_median = percentile(meas_nees_, 0.5);
  if (corner_n_ > 0) s->corner_error_px_rms = std::sqrt(corner_sq_ / corner_n_);
  // A change between two frames has twice the variance of the white part of each; the
  // median absolute change (x 1.4826 for a normal std) ignores the detector's rare gross
  // errors (a wrong quad at the image edge), which the rms above shows.
  if (!jitter_abs_.empty())
    s->corner_jitter_px = 1.4826 * percentile(jitter_abs_, 0.5) / std::sqrt(2.0);
  s->target_lost = target_lost_;
  s->interrupted = s->interrupted || interrupted_;  // a front end may have set it
}

}  // namespace tcmpc::runner
