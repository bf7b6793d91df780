#include "tcmpc/control/mpc.h"

#include <algorithm>
#include <stdexcept>

#include "tcmpc/control/terminal.h"

namespace tcmpc::control {
namespace {

constexpr double kSlackTol = 1e-9;  // a slack above this means a constraint was softened

bool hasStateRows(MpcVariant v) {
  return v == MpcVariant::kInputState || v == MpcVariant::kTerminal;
}

int hardRows(MpcVariant v, int N) {
  switch (v) {
    case MpcVariant::kUnconstrained:
      return 0;
    case MpcVariant::kInput:
      return 8 * N;
    case MpcVariant::kInputState:
      return 16 * N;
    case MpcVariant::kTerminal:
      return 16 * N + 8;
  }
  return 0;
}

int slackCount(MpcVariant v) {
  return v == MpcVariant::kTerminal ? 8 : (v == MpcVariant::kInputState ? 4 : 0);
}

}  // namespace

MpcController::MpcController(const MpcSettings& settings, double ts, MpcVariant variant)
    : s_(settings),
      ts_(ts),
      variant_(variant),
      N_(settings.horizon),
      n_(4 * settings.horizon),
      m_(hardRows(variant, settings.horizon)),
      ns_(slackCount(variant)) {
  const auto errors = common::validate(s_, "control.mpc");
  if (!errors.empty()) throw std::invalid_argument(errors.front());
  if (!(ts > 0.0)) throw std::invalid_argument("control.ts must be > 0");
  Q_ = s_.q.asDiagonal();
  R_ = s_.r.asDiagonal();
  Rd_ = s_.r_delta.asDiagonal();
  P_ = Q_;
  H_.setZero(n_, n_);
  f_.setZero(n_);
  plan_.setZero(n_);
  Hx_.setZero(n_);
  llt_ = Eigen::LLT<Eigen::MatrixXd>(n_);
  if (m_ > 0) {
    G_.setZero(m_, n_);
    w_.setZero(m_);
    // Input bounds are constant rows: u_i <= u_max and -u_i <= -u_min.
    for (int i = 0; i < n_; ++i) {
      G_(i, i) = 1.0;
      G_(n_ + i, i) = -1.0;
      w_[i] = s_.u_max[i % 4];
      w_[n_ + i] = -s_.u_min[i % 4];
    }
    qp::Settings qs;
    qs.max_iterations = s_.max_iterations;
    hard_ = std::make_unique<qp::QpSolver>(n_, m_, 0, qs);
    warm_.setZero(m_ + ns_);
  }
  if (ns_ > 0) {
    const int ms = m_ + ns_;
    Hs_.setZero(n_ + ns_, n_ + ns_);
    fs_.setZero(n_ + ns_);
    Gs_.setZero(ms, n_ + ns_);
    ws_.setZero(ms);
    // Slack columns: state rows of dimension d use s_d, terminal rows use s_{4+d}.
    for (int r = 2 * n_; r < 4 * n_; ++r) Gs_(r, n_ + (r % 4)) = -1.0;
    if (variant_ == MpcVariant::kTerminal)
      for (int r = 4 * n_; r < m_; ++r) Gs_(r, n_ + 4 + (r % 4)) = -1.0;
    for (int j = 0; j < ns_; ++j) Gs_(m_ + j, n_ + j) = -1.0;  // s >= 0
    Hs_.bottomRightCorner(ns_, ns_).diagonal().setConstant(2.0 * s_.soft_l2);
    fs_.tail(ns_).setConstant(s_.soft_l1);
    qp::Settings qs;
    qs.max_iterations = s_.max_iterations;
    soft_ = std::make_unique<qp::QpSolver>(n_ + ns_, ms, 0, qs);
  }
}

std::string MpcController::name() const {
  switch (variant_) {
    case MpcVariant::kUnconstrained:
      return "mpc";
    case MpcVariant::kInput:
      return "mpc1";
    case MpcVariant::kInputState:
      return "mpc2";
    case MpcVariant::kTerminal:
      return "tcmpc";
  }
  return "mpc";
}

void MpcController::reset() {
  have_warm_ = false;
  last_soft_ = false;
  last_softened_ = false;
  u_prev_.setZero();
  if (hard_) hard_->resetWarmStart();
  if (soft_) soft_->resetWarmStart();
}

void MpcController::buildCost(const Eigen::Matrix4d& B, const Eigen::Vector4d& e) {
  // u_j moves e(k+j+1) .. e(k+N): its weight is S_j = (N-1-j) Q + P.
  const Eigen::Matrix4d BtQB = B.transpose() * Q_ * B;
  const Eigen::Matrix4d BtPB = B.transpose() * P_ * B;
  const Eigen::Vector4d BtQe = B.transpose() * (Q_ * e);
  const Eigen::Vector4d BtPe = B.transpose() * (P_ * e);
  for (int j = 0; j < N_; ++j) {
    for (int k = 0; k <= j; ++k) {
      const double c = static_cast<double>(N_ - 1 - j);  // max(j, k) = j
      const Eigen::Matrix4d blk = 2.0 * (c * BtQB + BtPB);
      H_.block<4, 4>(4 * j, 4 * k) = blk;
      if (k != j) H_.block<4, 4>(4 * k, 4 * j) = blk.transpose();
    }
    H_.block<4, 4>(4 * j, 4 * j) += 2.0 * R_;
    f_.segment<4>(4 * j) = 2.0 * (static_cast<double>(N_ - 1 - j) * BtQe + BtPe);
  }
  if (s_.r_delta.any()) {
    // sum_i (u_i - u_{i-1})' Rd (u_i - u_{i-1}) with u_{-1} the last command sent.
    for (int j = 0; j < N_; ++j) {
      H_.block<4, 4>(4 * j, 4 * j) += (j + 1 < N_ ? 4.0 : 2.0) * Rd_;
      if (j + 1 < N_) {
        H_.block<4, 4>(4 * j, 4 * (j + 1)) -= 2.0 * Rd_;
        H_.block<4, 4>(4 * (j + 1), 4 * j) -= 2.0 * Rd_;
      }
    }
    f_.head<4>() -= 2.0 * (Rd_ * u_prev_);
  }
}

void MpcController::buildHardConstraints(const Eigen::Matrix4d& B, const Eigen::Vector4d& e) {
  if (!hasStateRows(variant_)) return;
  // e(k+i) = e + B sum_{j<i} u_j, i = 1..N: rows [B .. B 0 .. 0] (i blocks of B).
  for (int i = 1; i <= N_; ++i) {
    const int up = 2 * n_ + 4 * (i - 1), lo = 3 * n_ + 4 * (i - 1);
    for (int j = 0; j < i; ++j) {
      G_.block<4, 4>(up, 4 * j) = B;
      G_.block<4, 4>(lo, 4 * j) = -B;
    }
    w_.segment<4>(up) = s_.e_max - e;
    w_.segment<4>(lo) = e - s_.e_min;
  }
  if (variant_ == MpcVariant::kTerminal) {
    const int up = 4 * n_, lo = 4 * n_ + 4;
    for (int j = 0; j < N_; ++j) {
      G_.block<4, 4>(up, 4 * j) = B;
      G_.block<4, 4>(lo, 4 * j) = -B;
    }
    w_.segment<4>(up) = s_.eps_term - e;
    w_.segment<4>(lo) = s_.eps_term + e;
  }
}

void MpcController::buildSoftProblem() {
  Hs_.topLeftCorner(n_, n_) = H_;
  fs_.head(n_) = f_;
  Gs_.topLeftCorner(m_, n_) = G_;
  ws_.head(m_) = w_;
}

void MpcController::shiftWarmStart(const qp::QpSolver& solver, int block_rows,
                                   qp::QpSolver* target) {
  // Rows of stage i move to stage i-1 (stage 0 is consumed); terminal and slack rows stay.
  const auto active = solver.activeSet();
  int count = 0;
  const int staged = hasStateRows(variant_) ? 4 * n_ : 2 * n_;
  for (Eigen::Index a = 0; a < active.size(); ++a) {
    const int r = active[a];
    int shifted = r;
    if (r < staged) {
      const int block = r / n_, idx = r % n_;
      if (idx < 4) continue;
      shifted = block * n_ + idx - 4;
    }
    if (shifted < block_rows) warm_[count++] = shifted;
  }
  target->setWarmStart(warm_.head(count));
}

ControlOutput MpcController::update(const ControlInput& in) {
  ControlOutput out;
  const Eigen::Matrix4d B = ts_ * in.L_u;
  P_ = Q_;
  if (variant_ == MpcVariant::kTerminal && s_.terminal_cost == "dare") {
    if (!solveDare(Eigen::Matrix4d::Identity(), B, Q_, R_, &P_)) P_ = Q_;
  }
  buildCost(B, in.e);
  const double constant =
      in.e.dot((static_cast<double>(N_) * Q_ + P_) * in.e) + u_prev_.dot(Rd_ * u_prev_);
  last_has_qp_ = false;

  if (variant_ == MpcVariant::kUnconstrained) {
    llt_.compute(H_);
    plan_ = -f_;
    llt_.solveInPlace(plan_);
  } else {
    buildHardConstraints(B, in.e);
    last_has_qp_ = true;
    out.has_qp = true;
    qp::Status st = qp::Status::kInvalid;
    const qp::QpSolver* used = nullptr;
    // While the terminal set stays out of reach, the hard problem is infeasible step after
    // step: go straight to the softened one. It is exact: with slacks at zero its solution
    // is the hard one (the L1 penalty exceeds the multipliers), so "softened" is decided
    // by the slacks, exactly as by a failed hard solve.
    if (soft_ && last_softened_) {
      buildSoftProblem();
      st = soft_->solve(Hs_, fs_, Gs_, ws_,
                        have_warm_ ? qp::WarmStart::kActiveSet : qp::WarmStart::kCold);
      out.qp_iterations = soft_->info().iterations;
      out.qp_solve_us = soft_->info().solve_time_us;
      used = soft_.get();
      out.softened = st == qp::Status::kSolved && soft_->x().tail(ns_).maxCoeff() > kSlackTol;
    } else {
      st = hard_->solve(H_, f_, G_, w_,
                        have_warm_ ? qp::WarmStart::kActiveSet : qp::WarmStart::kCold);
      out.qp_iterations = hard_->info().iterations;
      out.qp_solve_us = hard_->info().solve_time_us;
      used = hard_.get();
      if (st != qp::Status::kSolved && soft_) {
        buildSoftProblem();
        st = soft_->solve(Hs_, fs_, Gs_, ws_,
                          have_warm_ ? qp::WarmStart::kActiveSet : qp::WarmStart::kCold);
        out.qp_iterations += soft_->info().iterations;
        out.qp_solve_us += soft_->info().solve_time_us;
        used = soft_.get();
        // Softened when the slacks are active; a hard solve that only hit the iteration
        // cap can still have a zero-slack (hard-feasible) answer here.
        out.softened = st != qp::Status::kSolved || soft_->x().tail(ns_).maxCoeff() > kSlackTol;
      }
    }
    last_soft_ = used == soft_.get();
    last_softened_ = out.softened;
    out.qp_status = qp::toString(st);
    plan_ = used->x().head(n_);
    if (st == qp::Status::kSolved) {
      shiftWarmStart(*used, m_, hard_.get());
      if (soft_) shiftWarmStart(*used, m_ + ns_, soft_.get());
      have_warm_ = true;
    } else {
      have_warm_ = false;
      if (!plan_.allFinite()) plan_.setZero();
    }
  }
  // Input bounds hold to solver tolerance; clamp so the command is inside them exactly.
  // (mpc, the unconstrained baseline, is left as it is: the limiter bounds it.)
  if (variant_ != MpcVariant::kUnconstrained) {
    out.bound_excess = std::max(
        {(plan_.head<4>() - s_.u_max).maxCoeff(), (s_.u_min - plan_.head<4>()).maxCoeff(), 0.0});
    for (int i = 0; i < n_; ++i) plan_[i] = std::clamp(plan_[i], s_.u_min[i % 4], s_.u_max[i % 4]);
  }
  out.u = plan_.head<4>();
  Hx_.noalias() = H_ * plan_;
  out.objective = 0.5 * plan_.dot(Hx_) + f_.dot(plan_) + constant;
  u_prev_ = out.u;
  return out;
}

bool MpcController::lastQp(QpRecord* out) const {
  if (!last_has_qp_) return false;
  const qp::QpSolver& solver = last_soft_ ? *soft_ : *hard_;
  out->H = last_soft_ ? Hs_ : H_;
  out->f = last_soft_ ? fs_ : f_;
  out->G = last_soft_ ? Gs_ : G_;
  out->w = last_soft_ ? ws_ : w_;
  out->A.resize(0, out->H.cols());
  out->b.resize(0);
  out->x = solver.x();
  out->status = qp::toString(solver.info().status);
  out->objective = solver.info().objective;
  return true;
}

}  // namespace tcmpc::control
