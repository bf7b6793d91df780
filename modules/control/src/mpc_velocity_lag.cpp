// control.mpc.model = velocity_lag: the MPC's prediction with the vehicle's first-order
// velocity lag (docs/control.md, "The velocity-lag model"). The decision variables stay
// the commands U; the velocity v(k) now is a known parameter of each update.
#include <cmath>
#include <stdexcept>
#include <string>

#include "tcmpc/control/mpc.h"
#include "tcmpc/control/terminal.h"

namespace tcmpc::control {

void MpcController::setLagModel(const VelocityLag& lag) {
  for (int d = 0; d < 4; ++d) {
    const double tau = lag.tau_s[d];
    if (!(tau >= 0.0 && tau <= 10.0))
      throw std::invalid_argument(
          "kf.velocity_lag_s[" + std::to_string(d) + "] = " + std::to_string(tau) +
          ": must be in [0, 10] s (control.mpc.model = velocity_lag predicts with it)");
  }
  lagged_ = true;
  lag_tau_ = lag.tau_s;
  Eigen::Vector4d one_minus_a;  // 1 - a, from expm1: exact also for tau >> Ts
  for (int d = 0; d < 4; ++d) {
    const double tau = lag_tau_[d];
    lag_a_[d] = tau > 0.0 ? std::exp(-ts_ / tau) : 0.0;
    one_minus_a[d] = tau > 0.0 ? -std::expm1(-ts_ / tau) : 1.0;
  }
  lag_D_.resize(4, N_);
  lag_W_.resize(4, N_);
  lag_F_.resize(4, N_ + 1);
  Eigen::Vector4d am = Eigen::Vector4d::Ones();  // a^m
  for (int m = 0; m <= N_; ++m) {
    lag_F_.col(m) = lag_tau_.cwiseProduct(Eigen::Vector4d::Ones() - am);
    if (m < N_) {
      lag_W_.col(m) = one_minus_a.cwiseProduct(am);
      lag_D_.col(m) = Eigen::Vector4d::Constant(ts_) - lag_tau_.cwiseProduct(lag_W_.col(m));
    }
    am = am.cwiseProduct(lag_a_);
  }
  lag_aN_ = lag_a_.array().pow(static_cast<double>(N_)).matrix();
  LD_.setZero(4, n_);
  ef_.setZero(4, N_ + 1);
  lag_g_.setZero(4, N_ + 1);
  CLD_up_.setZero(4, n_);
  CLD_lo_.setZero(4, n_);
  PGx_.setZero(8, n_);
}

void MpcController::setInitialVelocity(const ControlInput& in) {
  // Without a measured velocity, the lag run on the last command: the vehicle's velocity
  // now if it flew this controller's commands (after reset(): at rest).
  v0_ = lag_a_.cwiseProduct(v0_) + (Eigen::Vector4d::Ones() - lag_a_).cwiseProduct(u_prev_);
  if (in.has_velocity && in.velocity.allFinite()) v0_ = in.velocity;
}

void MpcController::buildLagPrediction(const Eigen::Matrix4d& L, const Eigen::Vector4d& e) {
  // e(k+i) = e + L diag(F_i) v0 + sum_{l<i} L D_{i-1-l} u(k+l).
  for (int m = 0; m < N_; ++m) LD_.block<4, 4>(0, 4 * m).noalias() = L * lag_D_.col(m).asDiagonal();
  for (int i = 0; i <= N_; ++i) ef_.col(i) = e + L * lag_F_.col(i).cwiseProduct(v0_);
}

void MpcController::setLagTerminalCost(const Eigen::Matrix4d& L) {
  P8_.setZero();
  P8_.topLeftCorner<4, 4>() = Q_;  // diag(Q, 0): the stage cost of x = (e, v)
  if (variant_ == MpcVariant::kTerminal) {
    if (s_.terminal_cost == TerminalCost::kDare) {
      // x(k+1) = A x(k) + B u(k), A = [I, L T_v; 0, diag(a)], B = [L D_0; diag(1 - a)].
      Matrix8d A = Matrix8d::Identity();
      A.topRightCorner<4, 4>().noalias() = L * lag_F_.col(1).asDiagonal();  // T_v = tau (1 - a)
      A.bottomRightCorner<4, 4>() = lag_a_.asDiagonal();
      Matrix84d B;
      B.topRows<4>() = LD_.leftCols<4>();
      B.bottomRows<4>() = lag_W_.col(0).asDiagonal();
      const Matrix8d Q8 = P8_;
      if (!solveDare(A, B, Q8, R_, &P8_, nullptr, s_.dare_max_iterations, s_.dare_tolerance))
        P8_ = Q8;
    } else if (s_.terminal_cost == TerminalCost::kNone) {
      P8_.setZero();
    }
  }
  P_ = P8_.topLeftCorner<4, 4>();
}

double MpcController::buildLagCost(const Eigen::Matrix4d& L) {
  // x(N) = x_free + sum_l Gx_l u(k+l), Gx_l = [L D_{N-1-l}; diag(W_{N-1-l})].
  for (int l = 0; l < N_; ++l) {
    const int m = N_ - 1 - l;
    PGx_.block<8, 4>(0, 4 * l).noalias() = P8_.leftCols<4>() * LD_.block<4, 4>(0, 4 * m);
    PGx_.block<8, 4>(0, 4 * l).noalias() += P8_.rightCols<4>() * lag_W_.col(m).asDiagonal();
  }
  // Stage terms: u(k+j) and u(k+l), j >= l, meet in e(k+i), i = j+1..N-1, as
  // D_{i-1-j} M D_{i-1-l} = M o (D_{i-1-j} D_{i-1-l}'), M = L'QL; along each diagonal
  // delta = j - l the sum grows by one term per step back from the last stage.
  const Eigen::Matrix4d M = L.transpose() * Q_ * L;
  for (int delta = 0; delta < N_; ++delta) {
    Eigen::Matrix4d acc = Eigen::Matrix4d::Zero();
    for (int j = N_ - 1; j >= delta; --j) {
      const int l = j - delta, mj = N_ - 1 - j;
      if (j <= N_ - 2) acc.noalias() += lag_D_.col(N_ - 2 - j) * lag_D_.col(N_ - 2 - l).transpose();
      Eigen::Matrix4d blk = M.cwiseProduct(acc);
      blk.noalias() += LD_.block<4, 4>(0, 4 * mj).transpose() * PGx_.block<4, 4>(0, 4 * l);
      blk.noalias() += lag_W_.col(mj).asDiagonal() * PGx_.block<4, 4>(4, 4 * l);
      H_.block<4, 4>(4 * j, 4 * l) = 2.0 * blk;
      if (delta != 0) H_.block<4, 4>(4 * l, 4 * j) = 2.0 * blk.transpose();
    }
  }
  for (int j = 0; j < N_; ++j) H_.block<4, 4>(4 * j, 4 * j) += 2.0 * R_;
  // Linear term from the free response: f_j = 2 (sum_i D_{i-1-j} o L'Q e_free(i) + Gx_j' P8
  // x_free).
  Eigen::Matrix<double, 8, 1> x_free;
  x_free << ef_.col(N_), lag_aN_.cwiseProduct(v0_);
  const Eigen::Matrix<double, 8, 1> p = P8_ * x_free;
  double constant = x_free.dot(p) + u_prev_.dot(Rd_ * u_prev_);
  for (int i = 0; i < N_; ++i) {
    const Eigen::Vector4d Qe = Q_ * ef_.col(i);
    constant += ef_.col(i).dot(Qe);
    lag_g_.col(i).noalias() = L.transpose() * Qe;
  }
  for (int j = 0; j < N_; ++j) {
    const int mj = N_ - 1 - j;
    Eigen::Vector4d fj = LD_.block<4, 4>(0, 4 * mj).transpose() * p.head<4>() +
                         lag_W_.col(mj).cwiseProduct(p.tail<4>());
    for (int i = j + 1; i < N_; ++i) fj += lag_D_.col(i - 1 - j).cwiseProduct(lag_g_.col(i));
    f_.segment<4>(4 * j) = 2.0 * fj;
  }
  addRateCost();
  return constant;
}

void MpcController::buildLagConstraints() {
  // C e(k+i) <= h with e(k+i) = e_free(i) + sum_{l<i} L D_{i-1-l} u(k+l): row block i has
  // C L D_{i-1-l} in column block l.
  for (int m = 0; m < N_; ++m) {
    CLD_up_.block<4, 4>(0, 4 * m).noalias() = C_up_ * LD_.block<4, 4>(0, 4 * m);
    CLD_lo_.block<4, 4>(0, 4 * m).noalias() = C_lo_ * LD_.block<4, 4>(0, 4 * m);
  }
  for (int i = 1; i <= N_; ++i) {
    const int up = rows_.state_upper + 4 * (i - 1), lo = rows_.state_lower + 4 * (i - 1);
    for (int l = 0; l < i; ++l) {
      G_.block<4, 4>(up, 4 * l) = CLD_up_.block<4, 4>(0, 4 * (i - 1 - l));
      G_.block<4, 4>(lo, 4 * l) = CLD_lo_.block<4, 4>(0, 4 * (i - 1 - l));
    }
    w_.segment<4>(up) = h_up_ - C_up_ * ef_.col(i);
    w_.segment<4>(lo) = h_lo_ - C_lo_ * ef_.col(i);
  }
  if (rows_.hasTerminal()) {
    const int up = rows_.terminal_upper, lo = rows_.terminal_lower;
    for (int l = 0; l < N_; ++l) {
      G_.block<4, 4>(up, 4 * l) = LD_.block<4, 4>(0, 4 * (N_ - 1 - l));
      G_.block<4, 4>(lo, 4 * l) = -LD_.block<4, 4>(0, 4 * (N_ - 1 - l));
    }
    w_.segment<4>(up) = s_.eps_term - ef_.col(N_);
    w_.segment<4>(lo) = s_.eps_term + ef_.col(N_);
  }
}

}  // namespace tcmpc::control
