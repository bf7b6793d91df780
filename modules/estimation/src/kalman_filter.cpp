#include "tcmpc/estimation/kalman_filter.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <stdexcept>

#include "tcmpc/common/angles.h"

namespace tcmpc::estimation {
using common::wrapAngle;

namespace {

// Summed frame periods (e.g. 15 x 1/30 s) land within rounding of max_coast_s.
constexpr double kTimeTolerance = 1e-9;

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

KalmanFilter::KalmanFilter(const KfSettings& settings) : settings_(settings) {
  const auto errors = common::validate(settings_, "kf");
  if (!errors.empty()) {
    std::string msg = "invalid Kalman filter settings:";
    for (const auto& e : errors) msg += "\n  " + e;
    throw std::invalid_argument(msg);
  }
  input_model_ = settings_.model == KfModel::kInput;
  R_ = diagSquared(settings_.measurement_noise_std);
  P0_ = diagSquared(settings_.initial_std);
  P_ = P0_;
}

Eigen::Matrix4d KalmanFilter::processNoise(const Eigen::Vector4d& u, double ts) const {
  const double speed = u.head<3>().norm();
  const double yaw_rate = std::abs(u[3]);
  Eigen::Vector4d s = settings_.process_noise_std;
  s.head<3>() *= 1.0 + settings_.speed_noise_gain * speed;
  s[3] *= 1.0 + settings_.yaw_rate_noise_gain * yaw_rate;
  return diagSquared(s) * ts;
}

bool KalmanFilter::predict(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev,
                           double ts) {
  if (!std::isfinite(ts) || ts <= 0.0) return false;
  since_accept_s_ += ts;
  const bool finite = u_prev.allFinite() && L_u_prev.allFinite();
  const bool moves = input_model_ && finite;
  const Eigen::Matrix4d Q = processNoise(finite ? u_prev : Eigen::Vector4d::Zero(), ts);
  const Eigen::Vector4d dx =
      moves ? Eigen::Vector4d(ts * (L_u_prev * u_prev)) : Eigen::Vector4d::Zero();
  if (has_candidate_) {
    // The held measurement moves like the state would, so the next one can be compared.
    candidate_ += dx;
    candidate_[3] = wrapAngle(candidate_[3]);
    candidate_P_ += Q;
  }
  if (!initialized_) return false;
  x_ += dx;
  x_[3] = wrapAngle(x_[3]);
  P_ += Q;
  return moves;
}

void KalmanFilter::initialize(const Eigen::Vector4d& z) {
  x_ = z;
  x_[3] = wrapAngle(x_[3]);
  P_ = P0_;
  initialized_ = true;
  since_accept_s_ = 0.0;
  has_candidate_ = false;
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

bool KalmanFilter::agreesWithCandidate(const Eigen::Vector4d& z) const {
  if (!has_candidate_) return false;
  Eigen::Vector4d d = z - candidate_;
  d[3] = wrapAngle(d[3]);
  const Eigen::LLT<Eigen::Matrix4d> llt(candidate_P_ + R_);
  return llt.info() == Eigen::Success && d.dot(llt.solve(d)) <= settings_.nis_gate;
}

KfResult KalmanFilter::update(const std::optional<Eigen::Vector4d>& z) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!z) return result(KfStatus::kNoMeasurement, kNaN);
  if (!z->allFinite()) return result(KfStatus::kRejected, kNaN);

  const bool tracking = initialized_ && !lost();
  double nis = kNaN;
  if (tracking) {
    Eigen::Vector4d r = *z - x_;
    r[3] = wrapAngle(r[3]);
    const Eigen::LLT<Eigen::Matrix4d> llt(P_ + R_);
    // S = P + R with R > 0 is positive definite unless P was corrupted; refuse the update.
    if (llt.info() != Eigen::Success) return result(KfStatus::kRejected, kNaN);
    nis = r.dot(llt.solve(r));
    if (nis <= settings_.nis_gate) {
      // K = P S^-1 = (S^-1 P)' since P and S are symmetric.
      const Eigen::Matrix4d K = llt.solve(P_).transpose();
      const Eigen::Matrix4d IK = Eigen::Matrix4d::Identity() - K;
      x_.noalias() += K * r;
      x_[3] = wrapAngle(x_[3]);
      const Eigen::Matrix4d P = IK * P_ * IK.transpose() + K * R_ * K.transpose();
      P_ = 0.5 * (P + P.transpose());
      since_accept_s_ = 0.0;
      has_candidate_ = false;
      return result(KfStatus::kAccepted, nis);
    }
  }
  // Not fused. Two consecutive unfused measurements that agree (re)start the filter; a
  // lone one is only held, so an outlier never starts or moves it.
  if (agreesWithCandidate(*z)) {
    initialize(*z);
    return result(tracking ? KfStatus::kReinitialized : KfStatus::kInitialized, nis);
  }
  has_candidate_ = true;
  candidate_ = *z;
  candidate_[3] = wrapAngle(candidate_[3]);
  candidate_P_ = R_;
  return result(tracking ? KfStatus::kRejected : KfStatus::kPending, nis);
}

KfResult KalmanFilter::step(const Eigen::Vector4d& u_prev, const Eigen::Matrix4d& L_u_prev,
                            double ts, const std::optional<Eigen::Vector4d>& z) {
  predict(u_prev, L_u_prev, ts);
  return update(z);
}

void KalmanFilter::reset() {
  x_.setZero();
  P_ = P0_;
  initialized_ = false;
  has_candidate_ = false;
  since_accept_s_ = 0.0;
}

}  // namespace tcmpc::estimation
