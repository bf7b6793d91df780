#include "tcmpc/estimation/kalman_filter.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "tcmpc/common/angles.h"

namespace tcmpc::estimation {

double gaussMarkovDrift(double std_dev, double time_s, double gap) {
  return -std_dev * std_dev * std::expm1(-2.0 * gap / time_s);
}
using common::wrapAngle;

namespace {

// Summed frame periods (e.g. 15 x 1/30 s) land within rounding of max_coast_s.
constexpr double kTimeTolerance = 1e-9;
// Two held measurements further apart than this (s) say nothing about a rate: a third is
// not extrapolated from them.
constexpr double kMaxCandidateGap = 0.2;
// The adaptive noise's bound on one normalised innovation squared (3 sigma): a chi-square(1)
// value exceeds it 0.27 % of the time, so its mean square is still 1 when S is right.
constexpr double kMaxScaleStep = 9.0;

Eigen::Matrix4d diagSquared(const Eigen::Vector4d& std_dev) {
  return std_dev.array().square().matrix().asDiagonal();
}

}  // namespace

const char* toString(KfStatus s) {
  switch (s) {
    case KfStatus::kNoMeasurement:
      return "no_measurement";
    case KfStatus::kAccepted:
      return "accepted";
    case KfStatus::kRejected:
      return "rejected";
    case KfStatus::kPending:
      return "pending";
    case KfStatus::kInitialized:
      return "initialized";
    case KfStatus::kReinitialized:
      return "reinitialized";
  }
  return "unknown";
}

KalmanFilter::KalmanFilter(const KfSettings& settings, double frame_period_s)
    : settings_(settings) {
  if (!(frame_period_s > 0.0) || !std::isfinite(frame_period_s))
    throw std::invalid_argument("Kalman filter frame period = " + std::to_string(frame_period_s) +
                                " s: must be > 0");
  const auto errors = common::validate(settings_, "kf");
  if (!errors.empty()) {
    std::string msg = "invalid Kalman filter settings:";
    for (const auto& e : errors) msg += "\n  " + e;
    throw std::invalid_argument(msg);
  }
  input_model_ = settings_.model == KfModel::kInput;
  rate_model_ = settings_.model == KfModel::kFeatureRate;
  rate_var_ = settings_.rate_std.array().square();
  R_ = diagSquared(settings_.measurement_noise_std);
  P0_ = diagSquared(settings_.initial_std);
  P_ = P0_;
  Qv_ = diagSquared(settings_.velocity_noise_std);
  Qw_ = diagSquared(settings_.process_noise_std);
  markov_ = input_model_ && settings_.tracking_error == TrackingError::kGaussMarkov;
  if (markov_) Pbb0_ = diagSquared(settings_.tracking_error_std);
  Pbb_ = Pbb0_;
  // The commands of the last latency_s, plus the one being integrated and a margin; per
  // frame, those of the oldest age covered and of the longest frame interval the pipeline
  // predicts over (ten periods).
  const double covered = settings_.latency == KfLatency::kPerFrame
                             ? std::max(settings_.latency_s, kMaxFrameAge) + 10.0 * frame_period_s
                             : settings_.latency_s;
  capacity_ = static_cast<size_t>(std::ceil(covered / frame_period_s)) + 4;
  history_.resize(capacity_);
  scale_gain_ = -std::expm1(-frame_period_s / std::max(settings_.adaptive_noise_time_s, 1e-9));
}

Eigen::Matrix4d KalmanFilter::processNoise(const Eigen::Matrix4d& L_u, double ts) const {
  const Eigen::Matrix4d Q = (ts * ts) * (L_u * Qv_ * L_u.transpose()) + ts * Qw_;
  return 0.5 * (Q + Q.transpose());
}

Eigen::Vector4d KalmanFilter::segmentIntegral(const Segment& s, double a, double b) const {
  // int_a^b v dt for v(t) = u + (v0 - u) exp(-(t - t0) / tau), per input.
  Eigen::Vector4d w;
  for (int i = 0; i < 4; ++i) {
    const double tau = settings_.velocity_lag_s[i];
    w[i] = s.u[i] * (b - a);
    if (tau > 0.0)
      w[i] +=
          (s.v0[i] - s.u[i]) * tau * (std::exp(-(a - s.t0) / tau) - std::exp(-(b - s.t0) / tau));
  }
  return s.L * w;
}

Eigen::Vector4d KalmanFilter::motion(double a, double b) const {
  Eigen::Vector4d dx = Eigen::Vector4d::Zero();
  if (!(b > a)) return dx;
  for (size_t n = 0; n < history_size_; ++n) {
    const Segment& s = history_[(history_next_ + capacity_ - 1 - n) % capacity_];
    const double lo = std::max(a, s.t0), hi = std::min(b, s.t0 + s.dt);
    if (hi > lo) dx += segmentIntegral(s, lo, hi);
    if (s.t0 <= a) break;  // older segments end before a
  }
  return dx;
}

Eigen::Vector4d KalmanFilter::commandEstimate() const {
  Eigen::Vector4d x = x_;
  if (input_model_ && settings_.latency_s > 0.0) x += motion(t_now_ - settings_.latency_s, t_now_);
  if (markov_ && history_size_ > 0)
    x += trackingGain(history_[(history_next_ + capacity_ - 1) % capacity_].L, settings_.latency_s) * b_;
  if (rate_model_) x += settings_.latency_s * rate_;
  x[3] = wrapAngle(x[3]);
  return x;
}

bool KalmanFilter::predict(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev,
                           double ts) {
  if (!std::isfinite(ts) || ts <= 0.0) return false;
  since_accept_s_ += ts;
  const bool finite = u_prev.allFinite() && L_u_prev.allFinite();
  Segment& seg = history_[history_next_];
  seg.t0 = t_now_;
  seg.dt = ts;
  seg.u = finite ? u_prev : Eigen::Vector4d::Zero();
  seg.v0 = v_model_;
  seg.L = finite ? L_u_prev : Eigen::Matrix4d::Zero();
  history_next_ = (history_next_ + 1) % capacity_;
  history_size_ = std::min(history_size_ + 1, capacity_);
  for (int i = 0; i < 4; ++i) {
    const double tau = settings_.velocity_lag_s[i];
    v_model_[i] = tau > 0.0 ? seg.u[i] + (v_model_[i] - seg.u[i]) * std::exp(-ts / tau) : seg.u[i];
  }
  const double t_prev = t_now_;
  t_now_ += ts;

  Eigen::Vector4d dx = Eigen::Vector4d::Zero();
  if (input_model_) {
    // The state is latency_s behind the clock; without latency the interval is exactly
    // the segment just recorded (no rounding from re-deriving its ends).
    dx = settings_.latency_s > 0.0
             ? motion(t_prev - settings_.latency_s, t_now_ - settings_.latency_s)
             : segmentIntegral(seg, seg.t0, seg.t0 + seg.dt);
  }
  Eigen::Matrix4d Q = processNoise(seg.L, ts);
  if (rate_model_) {
    // Constant rate: the features move on as they did; the rate's changes are the noise.
    dx = ts * rate_;
    Q = (ts * ts) * Eigen::Matrix4d(rate_var_.asDiagonal()) + ts * Qw_;
  }
  return applyMotion(dx, Q, ts, seg.L, seg.u - seg.v0);
}

Eigen::Matrix4d KalmanFilter::trackingGain(const Eigen::Matrix4d& L, double dt) const {
  if (!markov_ || !(dt > 0.0)) return Eigen::Matrix4d::Zero();
  // int_0^dt exp(-t / T) dt = T (1 - exp(-dt / T)) per input.
  Eigen::Vector4d w;
  for (int i = 0; i < 4; ++i) {
    const double T = settings_.tracking_error_time_s[i];
    w[i] = T * -std::expm1(-dt / T);
  }
  return L * w.asDiagonal();
}

void KalmanFilter::predictTrackingError(const Eigen::Matrix4d& G, double ts,
                                        const Eigen::Vector4d& lead) {
  // [q; b] <- [I G; 0 Phi] [q; b]; b's driving noise keeps its stationary variance.
  Eigen::Vector4d phi;
  for (int i = 0; i < 4; ++i) phi[i] = std::exp(-ts / settings_.tracking_error_time_s[i]);
  const auto Phi = phi.asDiagonal();
  if (initialized_) {
    const Eigen::Matrix4d GPbq = G * Pqb_.transpose();
    const Eigen::Matrix4d D = GPbq + GPbq.transpose() + G * Pbb_ * G.transpose();
    P_ += 0.5 * (D + D.transpose());  // G Pbb G' is symmetric only to rounding
    Pqb_ = (Pqb_ + G * Pbb_) * Phi;
  }
  b_ = Phi * b_;
  const Eigen::Vector4d level =
      Pbb0_.diagonal() + settings_.tracking_error_gain.cwiseProduct(lead).cwiseAbs2();
  const Eigen::Vector4d q_b = level.cwiseProduct(Eigen::Vector4d::Ones() - phi.cwiseAbs2());
  Pbb_ = Phi * Pbb_ * Phi;
  Pbb_ += q_b.asDiagonal();
}

bool KalmanFilter::applyMotion(const Eigen::Vector4d& dx_model, const Eigen::Matrix4d& Q,
                               double ts, const Eigen::Matrix4d& L,
                               const Eigen::Vector4d& lead) {
  // gauss_markov: the estimated tracking error moves q too (G b), and its uncertainty.
  const Eigen::Matrix4d G = trackingGain(L, ts);
  const Eigen::Vector4d dx = markov_ ? Eigen::Vector4d(dx_model + G * b_) : dx_model;
  // The predicted motion's own relative error (input model; 0 by default).
  const Eigen::Vector4d rel = input_model_ ? Eigen::Vector4d(settings_.motion_noise_fraction * dx)
                                           : Eigen::Vector4d::Zero();
  const Eigen::Matrix4d Qm = Q + Eigen::Matrix4d(rel.cwiseAbs2().asDiagonal());
  if (has_candidate_) {
    // The held measurement moves like the state would, so the next one can be compared.
    const Eigen::Matrix4d Qc = markov_ ? Eigen::Matrix4d(Qm + G * Pbb_ * G.transpose()) : Qm;
    candidate_ += dx;
    candidate_[3] = wrapAngle(candidate_[3]);
    candidate_P_ += Qc;
    since_candidate_s_ += ts;
    if (has_prev_candidate_) {
      prev_candidate_ += dx;
      prev_candidate_[3] = wrapAngle(prev_candidate_[3]);
      prev_candidate_P_ += Qc;
    }
  }
  if (markov_) predictTrackingError(G, ts, lead.allFinite() ? lead : Eigen::Vector4d::Zero());
  if (!initialized_) return false;
  x_ += dx;
  x_[3] = wrapAngle(x_[3]);
  P_ += Qm;
  // With latency the interval moved over holds older commands than this call's: the
  // state moved if that motion did.
  return dx != Eigen::Vector4d::Zero();
}

const KalmanFilter::Segment* KalmanFilter::segmentAt(double t) const {
  for (size_t n = 0; n < history_size_; ++n) {
    const Segment& s = history_[(history_next_ + capacity_ - 1 - n) % capacity_];
    if (s.t0 <= t) return &s;
  }
  return nullptr;
}

Eigen::Vector4d KalmanFilter::modelVelocityAt(double t) const {
  const Segment* s = segmentAt(t);
  if (!s) return v_model_;  // before the first command kept: the newest known velocity
  const double since = std::min(t, s->t0 + s->dt) - s->t0;
  Eigen::Vector4d v;
  for (int i = 0; i < 4; ++i) {
    const double tau = settings_.velocity_lag_s[i];
    v[i] = tau > 0.0 ? s->u[i] + (s->v0[i] - s->u[i]) * std::exp(-since / tau) : s->u[i];
  }
  return v;
}

void KalmanFilter::commandSent(const Eigen::Vector4d& u, const Eigen::Matrix4d& L_u,
                               double t_sent) {
  if (!std::isfinite(t_sent)) t_sent = t_now_;  // unknown: it left with its frame
  const bool finite = u.allFinite() && L_u.allFinite();
  Eigen::Vector4d v0 = v_model_;
  if (history_size_ > 0) {
    // The last command is flown until this one leaves: close its segment there.
    Segment& last = history_[(history_next_ + capacity_ - 1) % capacity_];
    t_sent = std::max(t_sent, last.t0);
    last.dt = t_sent - last.t0;
    v0 = modelVelocityAt(t_sent);
  }
  Segment& seg = history_[history_next_];
  seg.t0 = t_sent;
  seg.dt = std::numeric_limits<double>::infinity();
  seg.u = finite ? u : Eigen::Vector4d::Zero();
  seg.v0 = v0;
  seg.L = finite ? L_u : Eigen::Matrix4d::Zero();
  history_next_ = (history_next_ + 1) % capacity_;
  history_size_ = std::min(history_size_ + 1, capacity_);
  v_model_ = v0;  // the velocity when the newest command left
}

bool KalmanFilter::predictCapture(double ts) {
  if (!std::isfinite(ts) || ts <= 0.0) return false;
  since_accept_s_ += ts;
  const double t_prev = t_now_;
  t_now_ += ts;
  const Segment* newest =
      history_size_ > 0 ? &history_[(history_next_ + capacity_ - 1) % capacity_] : nullptr;
  Eigen::Vector4d dx = Eigen::Vector4d::Zero();
  if (input_model_) dx = motion(t_prev, t_now_);
  Eigen::Matrix4d Q = processNoise(newest ? newest->L : Eigen::Matrix4d::Zero(), ts);
  if (rate_model_) {
    dx = ts * rate_;
    Q = (ts * ts) * Eigen::Matrix4d(rate_var_.asDiagonal()) + ts * Qw_;
  }
  const Eigen::Vector4d lead = newest ? Eigen::Vector4d(newest->u - modelVelocityAt(t_prev))
                                      : Eigen::Vector4d::Zero();
  return applyMotion(dx, Q, ts, newest ? newest->L : Eigen::Matrix4d::Zero(), lead);
}

Eigen::Vector4d KalmanFilter::commandEstimateAt(double t) const {
  Eigen::Vector4d x = x_;
  if (!(t > t_now_)) return x;
  if (input_model_) x += motion(t_now_, t);
  if (markov_ && history_size_ > 0)
    x += trackingGain(history_[(history_next_ + capacity_ - 1) % capacity_].L, t - t_now_) * b_;
  if (rate_model_) x += (t - t_now_) * rate_;
  x[3] = wrapAngle(x[3]);
  return x;
}

void KalmanFilter::initialize(const Eigen::Vector4d& z, const Eigen::Matrix4d& P0) {
  x_ = z;
  x_[3] = wrapAngle(x_[3]);
  P_ = P0;
  Pqb_.setZero();  // q from a measurement alone says nothing about b (b is kept)
  initialized_ = true;
  since_accept_s_ = 0.0;
  has_candidate_ = false;
  has_prev_candidate_ = false;
}

bool KalmanFilter::lost() const {
  if (!initialized_) return true;
  return since_accept_s_ > 0.0 && since_accept_s_ + kTimeTolerance >= settings_.max_coast_s;
}

KfResult KalmanFilter::result(KfStatus status, double nis) const {
  KfResult r;
  r.status = status;
  r.nis = nis;
  r.trace_p = P_.trace();
  r.estimate = x_;
  r.coasting = coasting();
  r.lost = lost();
  return r;
}

bool KalmanFilter::agreesWithCandidate(const Eigen::Vector4d& z, const Eigen::Matrix4d& R) const {
  if (!has_candidate_) return false;
  const auto within = [&](Eigen::Vector4d d, const Eigen::Matrix4d& S) {
    d[3] = wrapAngle(d[3]);
    const Eigen::LLT<Eigen::Matrix4d> llt(S);
    return llt.info() == Eigen::Success && d.dot(llt.solve(d)) <= settings_.nis_gate;
  };
  if (within(z - candidate_, candidate_P_ + R)) return true;
  if (!has_prev_candidate_ || since_candidate_s_ > kMaxCandidateGap) return false;
  // On the line through the last two: c + w (c - c_prev), w = elapsed / their gap, with
  // covariance (1 + w)^2 P_c + w^2 P_prev + R (the two are independent measurements).
  const double w = since_candidate_s_ / candidate_gap_s_;
  Eigen::Vector4d step = candidate_ - prev_candidate_;
  step[3] = wrapAngle(step[3]);
  return within(z - (candidate_ + w * step),
                (1.0 + w) * (1.0 + w) * candidate_P_ + w * w * prev_candidate_P_ + R);
}

KfResult KalmanFilter::update(const std::optional<Eigen::Vector4d>& z) { return update(z, R_); }

KfResult KalmanFilter::update(const std::optional<Eigen::Vector4d>& z, const Eigen::Matrix4d& R) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!z) return result(KfStatus::kNoMeasurement, kNaN);
  if (!z->allFinite() || !R.allFinite()) return result(KfStatus::kRejected, kNaN);
  // The covariance a (re)start takes: the fixed model's P0, or this measurement's own R.
  const Eigen::Matrix4d& P0 = settings_.measurement_noise == MeasurementNoise::kFixed ? P0_ : R;

  const bool tracking = initialized_ && !lost();
  double nis = kNaN;
  Eigen::Vector4d innovation = Eigen::Vector4d::Constant(kNaN);
  const auto finished = [&](KfStatus status) {
    KfResult out = result(status, nis);
    out.innovation = innovation;
    return out;
  };
  if (tracking) {
    Eigen::Vector4d r = *z - x_;
    r[3] = wrapAngle(r[3]);
    const Eigen::Matrix4d Ra = adaptNoise(R);  // R itself unless adaptive_noise_time_s
    const Eigen::Matrix4d S = P_ + Ra;
    const Eigen::LLT<Eigen::Matrix4d> llt(S);
    // S = P + R with R > 0 is positive definite unless P was corrupted; refuse the update.
    if (llt.info() != Eigen::Success) return result(KfStatus::kRejected, kNaN);
    nis = r.dot(llt.solve(r));
    innovation = r.cwiseQuotient(S.diagonal().cwiseSqrt());
    if (nis <= settings_.nis_gate) {
      // K = P S^-1 = (S^-1 P)' since P and S are symmetric.
      const Eigen::Matrix4d K = llt.solve(P_).transpose();
      if (markov_) updateTrackingError(llt.solve(Pqb_), llt.solve(r), K, Ra);
      const Eigen::Matrix4d IK = Eigen::Matrix4d::Identity() - K;
      x_.noalias() += K * r;
      x_[3] = wrapAngle(x_[3]);
      const Eigen::Matrix4d P = IK * P_ * IK.transpose() + K * Ra * K.transpose();
      P_ = 0.5 * (P + P.transpose());
      since_accept_s_ = 0.0;
      has_candidate_ = false;
      learnRate(false);
      learnInnovation(innovation);
      return finished(KfStatus::kAccepted);
    }
  }
  // Not fused. Two consecutive unfused measurements that agree (re)start the filter; a
  // lone one is only held, so an outlier never starts or moves it.
  if (agreesWithCandidate(*z, R)) {
    // feature_rate: the candidate was moved at the rate held; what z still differs by over
    // that time is how wrong the rate was, give or take the two measurements' noise: the
    // rate's spread is at least that from now on.
    Eigen::Vector4d rate_spread = Eigen::Vector4d::Zero();
    if (rate_model_ && since_candidate_s_ > 0.0) {
      Eigen::Vector4d d = *z - candidate_;
      d[3] = wrapAngle(d[3]);
      rate_spread = (d.cwiseAbs2() + (R + candidate_P_).diagonal()) /
                    (since_candidate_s_ * since_candidate_s_);
    }
    initialize(*z, P0);
    learnRate(true);
    rate_var_ = rate_var_.cwiseMax(rate_spread);
    return finished(tracking ? KfStatus::kReinitialized : KfStatus::kInitialized);
  }
  has_prev_candidate_ =
      has_candidate_ && since_candidate_s_ > 0.0 && since_candidate_s_ <= kMaxCandidateGap;
  if (has_prev_candidate_) {
    prev_candidate_ = candidate_;
    prev_candidate_P_ = candidate_P_;
    candidate_gap_s_ = since_candidate_s_;
  }
  if (rate_model_ && tracking && since_accept_s_ > 0.0) {
    // Gated out: the rate changed more than its spread said. The spread learns that too.
    Eigen::Vector4d r = *z - x_;
    r[3] = wrapAngle(r[3]);
    const double a = 1.0 - std::exp(-since_accept_s_ / settings_.rate_time_s);
    rate_var_ = (1.0 - a) * rate_var_ + a * (r / since_accept_s_).cwiseAbs2();
  }
  has_candidate_ = true;
  candidate_ = *z;
  candidate_[3] = wrapAngle(candidate_[3]);
  candidate_P_ = R;
  since_candidate_s_ = 0.0;
  return finished(tracking ? KfStatus::kRejected : KfStatus::kPending);
}

void KalmanFilter::addMeasurementDrift(const Eigen::Matrix4d& Q) {
  if (!Q.allFinite()) return;
  const Eigen::Matrix4d Qs = 0.5 * (Q + Q.transpose());
  if (initialized_) P_ += Qs;
  if (has_candidate_) candidate_P_ += Qs;
  if (has_prev_candidate_) prev_candidate_P_ += Qs;
}

KfResult KalmanFilter::step(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev,
                            double ts, const std::optional<Eigen::Vector4d>& z) {
  predict(u_prev, L_u_prev, ts);
  return update(z);
}

void KalmanFilter::learnRate(bool restarted) {
  if (!rate_model_) return;
  const double gap = t_now_ - t_anchor_;
  if (!restarted && have_anchor_ && gap > 0.0 && gap <= settings_.max_coast_s + kTimeTolerance) {
    Eigen::Vector4d d = x_ - x_anchor_;
    d[3] = wrapAngle(d[3]);
    const Eigen::Vector4d change = d / gap - rate_;
    const double a = 1.0 - std::exp(-gap / settings_.rate_time_s);
    rate_var_ = (1.0 - a) * rate_var_ + a * change.array().square().matrix();
    rate_ += a * change;
  }
  x_anchor_ = x_;
  t_anchor_ = t_now_;
  have_anchor_ = true;
}

void KalmanFilter::updateTrackingError(const Eigen::Matrix4d& S_inv_Pqb,
                                       const Eigen::Vector4d& S_inv_r, const Eigen::Matrix4d& K,
                                       const Eigen::Matrix4d& R) {
  // Joseph form of the joint covariance with H = [I 0] and gains K (q) and Kb = Pbq S^-1
  // (b); the q block is the 4-state update's, done by the caller. Called before it, on
  // the prior P_.
  const Eigen::Matrix4d Kb = S_inv_Pqb.transpose();
  const Eigen::Matrix4d IK = Eigen::Matrix4d::Identity() - K;
  const Eigen::Matrix4d Pqb = IK * (Pqb_ - P_ * Kb.transpose()) + K * R * Kb.transpose();
  const Eigen::Matrix4d KbPqb = Kb * Pqb_;
  const Eigen::Matrix4d Pbb =
      Pbb_ - KbPqb - KbPqb.transpose() + Kb * (P_ + R) * Kb.transpose();
  b_.noalias() += Pqb_.transpose() * S_inv_r;
  Pqb_ = Pqb;
  Pbb_ = 0.5 * (Pbb + Pbb.transpose());
}

Eigen::Matrix4d KalmanFilter::adaptNoise(const Eigen::Matrix4d& R) {
  if (!(settings_.adaptive_noise_time_s > 0.0)) return R;
  // lambda_i > 1: S_ii = lambda_i (P_ii + R_ii), the difference process noise the model
  // lacked (a manoeuvre), added to P_ii. lambda_i < 1: the detector's error is smaller
  // than R says (the hover's near-still image), R scaled by D = diag(sqrt(lambda)) on
  // both sides, so that it stays positive definite.
  const Eigen::Array4d lambda = noiseScale().array();
  const Eigen::Vector4d S = P_.diagonal() + R.diagonal();
  const Eigen::Vector4d added = (lambda - 1.0).max(0.0).matrix().cwiseProduct(S);
  P_ += Eigen::Matrix4d(added.asDiagonal());
  const Eigen::Vector4d d = lambda.min(1.0).sqrt().matrix();
  return d.asDiagonal() * R * d.asDiagonal();
}

void KalmanFilter::learnInnovation(const Eigen::Vector4d& nu) {
  if (!(settings_.adaptive_noise_time_s > 0.0)) return;
  // Stochastic approximation of E[nu_i^2] = 1: up when the innovations are wider than S,
  // down when narrower, within [adaptive_noise_min, adaptive_noise_max].
  const Eigen::Vector4d step = nu.cwiseAbs2().cwiseMin(kMaxScaleStep) - Eigen::Vector4d::Ones();
  log_scale_ = (log_scale_ + scale_gain_ * step)
                   .cwiseMax(std::log(settings_.adaptive_noise_min))
                   .cwiseMin(std::log(settings_.adaptive_noise_max));
}

void KalmanFilter::reset() {
  log_scale_.setZero();
  b_.setZero();
  Pqb_.setZero();
  Pbb_ = Pbb0_;
  x_.setZero();
  P_ = P0_;
  initialized_ = false;
  has_candidate_ = false;
  have_anchor_ = false;
  since_accept_s_ = 0.0;
}

}  // namespace tcmpc::estimation
