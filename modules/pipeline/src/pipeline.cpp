#include "tcmpc/pipeline/pipeline.h"

#include <algorithm>
#include <cmath>

namespace tcmpc::pipeline {
namespace {

// The camera and target of the MPC's visibility rows: the intrinsics (the virtual camera
// shares them) and the desired view. S = Z* sqrt(a*) is the side, in x_n units, of the
// square whose normalised area is a (a_n = Z* sqrt(a*/a) = S / sqrt(a)).
control::ImageGeometry imageGeometry(const PipelineSettings& s) {
  control::ImageGeometry g;
  g.px = s.intrinsics.px;
  g.py = s.intrinsics.py;
  g.u0 = s.intrinsics.u0;
  g.v0 = s.intrinsics.v0;
  g.width = s.intrinsics.width;
  g.height = s.intrinsics.height;
  g.q_star = s.desired.q_star;
  g.tag_side = s.desired.z_star * std::sqrt(s.desired.a_star);
  return g;
}

/// kf_input none: the filter's model is the features' own rate.
estimation::KfSettings kfSettingsFor(const PipelineSettings& s) {
  estimation::KfSettings k = s.kf;
  if (s.kf_input == KfInput::kNone) k.model = estimation::KfModel::kFeatureRate;
  return k;
}

}  // namespace

Pipeline::Pipeline(const PipelineSettings& settings)
    : settings_(settings),
      model_(settings.features, settings.mount, settings.desired),
      // The MPC's velocity-lag model and the filter's vehicle model are one: kf.velocity_lag_s.
      controller_(control::makeController(settings.control, imageGeometry(settings),
                                          settings.limiter,
                                          control::VelocityLag{settings.kf.velocity_lag_s})),
      kf_(kfSettingsFor(settings), settings.control.ts),
      focal_px_(std::sqrt(settings.intrinsics.px * settings.intrinsics.py)) {}

void Pipeline::restart() {
  const int frame = frame_;  // the records keep counting frames
  *this = Pipeline(settings_);
  frame_ = frame;
}

void Pipeline::holdCorners(const features::Measurement& m) {
  corners_ = measured_corners_;
  corners_q_ = m.q;
}

void Pipeline::addCorners(const Eigen::Vector4d& q, const features::Plane& plane,
                          control::ControlInput* in) const {
  if (!(q(2) > 0.0) || !(corners_q_(2) > 0.0)) return;
  // The measured shape about its centroid (x_g = x_n / a_n), scaled by a_n / a_n(est) and
  // placed at the estimate's centroid: exact for a measurement, the held shape while the
  // filter predicts.
  const Eigen::Vector2d g_meas = corners_q_.head<2>() / corners_q_(2), g = q.head<2>() / q(2);
  const double scale = corners_q_(2) / q(2);
  features::Corners c;
  for (int i = 0; i < 4; ++i) c[i] = g + scale * (corners_[i] - g_meas);
  const auto ci = features::cornerInteraction(c, plane, settings_.mount, roll_, pitch_);
  if (!ci) return;
  in->has_corners = true;
  in->corners = ci->p;
  in->L_corners = ci->L_u;
  in->corner_tilt = ci->tilt;
}

StepRecord& Pipeline::command(StepRecord& r, const Eigen::Vector4d& q, const Eigen::Matrix4d& L,
                              const features::Plane& plane) {
  r.servoing = true;
  r.q = q;
  r.e = model_.error(q);
  r.e_norm = r.e.norm();
  control::ControlInput in{r.e, L};
  if (settings_.use_kf) {
    // The filter's vehicle model: the velocity the commands actually sent have built up
    // (after the limiter, hover and mission phases), which the controller cannot see.
    in.has_velocity = true;
    in.velocity = per_frame_ ? kf_.modelVelocityAt(t_send_) : kf_.modelVelocity();
  }
  if (settings_.control.mpc.state_set == control::StateSet::kCorners) addCorners(q, plane, &in);
  r.control = controller_->update(in);
  r.u_raw = r.control.u;
  if (r.control.status != control::ControlStatus::kOk) {
    forceHover(r, r.control.status == control::ControlStatus::kSingularInteraction
                      ? Fault::kSingularInteraction
                      : Fault::kQpFailed);
    return r;
  }
  const control::LimitedCommand lim = control::limitCommand(r.u_raw, settings_.limiter);
  r.u = lim.u;
  r.limited = lim.scaled;
  if (lim.fault) r.fault = Fault::kNonFiniteCommand;
  u_prev_ = r.u;
  L_prev_ = L;
  return r;
}

void Pipeline::forceHover(StepRecord& r, Fault why) {
  r.fault = why;
  r.limited = false;  // u_raw keeps what the controller asked for, for the log
  hover(r);
}

void Pipeline::commandSent(const Eigen::Vector4d& u) {
  if (u.allFinite()) u_prev_ = u;
}

void Pipeline::hover(StepRecord& r) {
  // Hover, and start the controller afresh when the target comes back: its warm start
  // belongs to a situation that no longer holds.
  r.hover = true;
  r.u.setZero();
  controller_->reset();
  u_prev_.setZero();
}

StepRecord Pipeline::step(const Observation& obs) {
  StepRecord r = decide(obs);
  // A recording's own commands are what moved its camera: the next prediction uses them.
  if (settings_.kf_input == KfInput::kFlown && obs.u_flown && obs.u_flown->allFinite())
    u_prev_ = *obs.u_flown;
  return r;
}

std::optional<features::Measurement> Pipeline::measure(const Observation& obs, StepRecord& r) {
  std::optional<features::Measurement> m;
  if (obs.detected) {
    features::Corners c = features::toNormalized(obs.pixels, settings_.intrinsics);
    if (settings_.features.virtual_camera && obs.have_attitude) {
      c = features::levelCorners(c, obs.roll, obs.pitch, settings_.mount);
      roll_ = obs.roll;  // the virtual camera's lever arm in L_u
      pitch_ = obs.pitch;
    }
    m = model_.measure(c);
    if (!m) r.fault = Fault::kDegenerateCorners;
    if (m) measured_corners_ = c;
    // The plane in the frame of the corners q is measured from (the virtual camera when
    // they were levelled), so that L_s and q describe the same camera.
    if (m) plane_ = model_.plane(c, *m, focal_px_);
  }
  if (m) {
    shape_ = m->shape;
    have_shape_ = true;
  }
  return m;
}

double Pipeline::frameDt(const Observation& obs) {
  double dt = settings_.control.ts;
  if (settings_.frame_times && have_t_prev_)
    dt = std::clamp(obs.t - t_prev_, 0.1 * settings_.control.ts, 10.0 * settings_.control.ts);
  t_prev_ = obs.t;
  have_t_prev_ = true;
  return dt;
}

void Pipeline::predictToFrame(const Observation& obs) {
  // Per frame once a frame says when its command leaves (then for the rest of the run: the
  // filter keeps one kind of command history); the other frames' age is kf.latency_s.
  per_frame_ = per_frame_ || (settings_.kf.latency == estimation::KfLatency::kPerFrame &&
                              obs.command_t && std::isfinite(*obs.command_t));
  const double dt = frameDt(obs);
  if (!per_frame_) {
    kf_.predict(u_prev_, L_prev_, dt);
    return;
  }
  // The last frame's command, after the mission and hover replaced it, left at t_send_.
  if (have_sent_) kf_.commandSent(u_prev_, L_prev_, t_send_);
  kf_.predictCapture(dt);
  double age = settings_.kf.latency_s;
  if (obs.command_t && std::isfinite(*obs.command_t)) age = *obs.command_t - obs.t;
  t_send_ = kf_.time() + std::clamp(age, 0.0, estimation::KalmanFilter::kMaxFrameAge);
  have_sent_ = true;
}

void Pipeline::measurementNoise(const Observation& obs, std::optional<features::Measurement>* m,
                                StepRecord& r) {
  if (*m && settings_.kf.measurement_noise == estimation::MeasurementNoise::kPixels) {
    // R = sigma^2 J J': the corner noise through this frame's feature Jacobian.
    const bool level = settings_.features.virtual_camera && obs.have_attitude;
    const auto J =
        model_.pixelJacobian(obs.pixels, settings_.intrinsics, level, obs.roll, obs.pitch);
    if (J) {
      // R = sigma^2 D J J' D: D the detector's per-feature factor (ones: independent
      // corner errors).
      const estimation::KfSettings& kf = settings_.kf;
      const Eigen::Matrix<double, 4, 8> DJ = kf.pixel_noise_scale.asDiagonal() * (*J);
      const Eigen::Matrix4d JJ = DJ * DJ.transpose();
      r.R.noalias() = (kf.pixel_noise_std * kf.pixel_noise_std) * JJ;
      if (kf.detector_error_std > 0.0) {
        // The slow error moved by what a Gauss-Markov process of its time decorrelates
        // over the gap since the last measurement (all of its variance after a long one).
        const double gap = kf_.time() - t_last_measurement_;
        kf_.addMeasurementDrift(
            estimation::gaussMarkovDrift(kf.detector_error_std, kf.detector_error_time_s, gap) *
            JJ);
      }
      t_last_measurement_ = kf_.time();
    } else {
      m->reset();  // at the edge of degeneracy: no covariance, so no measurement
      r.fault = Fault::kDegenerateCorners;
    }
  } else if (*m) {
    r.R = kf_.measurementNoise();
  }
}

StepRecord Pipeline::decide(const Observation& obs) {
  StepRecord r;
  r.t = obs.t;
  r.frame = frame_++;

  std::optional<features::Measurement> m = measure(obs, r);

  if (!settings_.use_kf) {
    if (!m) {
      hover(r);  // nothing measured: q and e stay 0 in the record (servoing false)
      return r;
    }
    r.detected = true;
    r.z = m->q;
    holdCorners(*m);
    return commandOrHover(r, *m, plane_);
  }

  // Kalman filter: predict with the command sent at the last frame, then fuse this
  // frame's measurement if it passes the gate (paper Sec. 2.3, docs/filter.md).
  // The time since the last frame: control.ts (simulate and replay step at exactly that
  // rate), or with frame_times the observations' own stamps, so that a frame a live camera
  // dropped is predicted over (bounded: a stamp going back or a long stall).
  predictToFrame(obs);
  measurementNoise(obs, &m, r);
  const estimation::KfResult k = m ? kf_.update(m->q, r.R) : kf_.update(std::nullopt);
  r.kf_status = k.status;
  r.kf_trace = k.trace_p;
  r.nis = std::isfinite(k.nis) ? k.nis : 0.0;
  r.innovation = k.innovation;
  r.rejected = k.status == estimation::KfStatus::kRejected;
  // Only a fused measurement's corners shape the corner rows: an outlier's are gated out
  // with it.
  if (m && estimation::fusedMeasurement(k.status)) holdCorners(*m);
  r.detected = m.has_value();
  if (m) r.z = m->q;
  if (k.lost || !have_shape_) {
    // Not yet acquired (or a first detection waiting for confirmation), or coasted past
    // kf.max_coast_s: hover. "lost" only once the target had been acquired. The record
    // keeps what was measured, for the log; the controller did not run (servoing false).
    r.lost = kf_.initialized();
    if (m) {
      r.q = m->q;
      r.e = model_.error(m->q);
      r.e_norm = r.e.norm();
    }
    hover(r);
    return r;
  }
  r.predicted = k.status == estimation::KfStatus::kNoMeasurement ||
                k.status == estimation::KfStatus::kRejected;
  features::Measurement est;
  // The features when this command leaves (kf.latency_s, or this frame's age).
  est.q = per_frame_ ? kf_.commandEstimateAt(t_send_) : kf_.commandEstimate();
  est.shape = shape_;
  // The tag plane held from the last measurement; the fallback is the parallel plane at
  // the estimate's own a_n, as it is for a measurement.
  features::PlaneEstimate plane = plane_;
  if (plane.source != features::PlaneSource::kTag) {
    plane.source = features::PlaneSource::kParallel;
    plane.plane = features::Plane{0.0, 0.0, 1.0 / est.q(2)};
  }
  return commandOrHover(r, est, plane);
}

StepRecord& Pipeline::commandOrHover(StepRecord& r, const features::Measurement& m,
                                     const features::PlaneEstimate& plane) {
  // An interaction matrix cannot be formed for a_n <= 0 (a prediction can drift there):
  // that is a fault of this frame, answered with hover.
  const features::Interaction L = model_.inputInteraction(m, plane.plane, roll_, pitch_);
  switch (L.status) {
    case features::InteractionStatus::kOk:
      command(r, m.q, L.L_u, plane.plane);
      if (r.servoing && !r.hover) r.plane = plane.source;
      return r;
    case features::InteractionStatus::kNoDepth:
      forceHover(r, Fault::kNoInteraction);
      return r;
    case features::InteractionStatus::kNonFinite:
      break;
  }
  forceHover(r, Fault::kNonFiniteInteraction);
  return r;
}

}  // namespace tcmpc::pipeline
