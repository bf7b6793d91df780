#include "tcmpc/control/mpc.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "tcmpc/control/terminal.h"

namespace tcmpc::control {
namespace {

constexpr double kSlackTol = 1e-9;  // a slack above this means a constraint was softened
// terminalSetOutOfReach: a row's least value over the input box must exceed its bound by
// this much, relative to the size of the terms summed, to count as out of reach (rounding
// cannot then make a feasible row look unreachable).
constexpr double kReachTol = 1e-9;

int slackCount(MpcVariant v) {
  return v == MpcVariant::kTerminal ? 8 : (v == MpcVariant::kInputState ? 4 : 0);
}

}  // namespace

VisibilityWindow VisibilityWindow::of(const ImageGeometry& g, const Eigen::Vector2d& margin_px) {
  VisibilityWindow w;
  w.x_lo = (margin_px.x() - g.u0) / g.px;
  w.x_hi = (g.width - margin_px.x() - g.u0) / g.px;
  w.y_lo = (margin_px.y() - g.v0) / g.py;
  w.y_hi = (g.height - margin_px.y() - g.v0) / g.py;
  w.half_extent = 0.5 * g.tag_side;
  return w;
}

SpeedPolytope SpeedPolytope::of(double max_speed) {
  if (!(max_speed > 0.0) || !std::isfinite(max_speed))
    throw std::invalid_argument("limiter.max_speed = " + std::to_string(max_speed) +
                                ": must be a finite number > 0 (it sizes the speed polytope "
                                "of control.mpc.input_set = speed_polytope)");
  // Unit normals (0, +-phi, +-1) / |.| and their cyclic permutations: the dodecahedron's
  // face centres are the vertices of its dual icosahedron.
  const double phi = 0.5 * (1.0 + std::sqrt(5.0));
  const double norm = std::sqrt(phi * phi + 1.0);
  SpeedPolytope p;
  int j = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (const double s1 : {1.0, -1.0})
      for (const double s2 : {1.0, -1.0}) {
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        n[(axis + 1) % 3] = s1 * phi / norm;
        n[(axis + 2) % 3] = s2 / norm;
        p.normals.row(j++) = n.transpose();
      }
  p.offsets.setConstant(kInradiusRatio * (1.0 - kRoundingMargin) * max_speed);
  return p;
}

MpcRowLayout MpcRowLayout::of(MpcVariant variant, int horizon, InputSet input_set, bool rate,
                              bool corners) {
  const int n = 4 * horizon;
  const bool input = variant != MpcVariant::kUnconstrained;
  const bool speed = input && input_set == InputSet::kSpeedPolytope;
  const bool state = variant == MpcVariant::kInputState || variant == MpcVariant::kTerminal;
  const bool terminal = variant == MpcVariant::kTerminal;
  MpcRowLayout l;
  l.input_upper = 0;
  l.input_lower = l.input_upper + (input ? n : 0);
  l.input_speed = l.input_lower + (input ? n : 0);
  l.speed_faces = speed ? SpeedPolytope::kFaces : 0;
  l.rate_upper = l.input_speed + horizon * l.speed_faces;
  l.rate_lower = l.rate_upper + (input && rate ? n : 0);
  l.state_upper = l.rate_lower + (input && rate ? n : 0);
  l.state_lower = l.state_upper + (state ? n : 0);
  l.corners = l.state_lower + (state ? n : 0);
  l.staged = l.corners + (state && corners ? 2 * n : 0);
  l.terminal_upper = l.staged;
  l.terminal_lower = l.terminal_upper + (terminal ? 4 : 0);
  l.rows = l.terminal_lower + (terminal ? 4 : 0);
  return l;
}

int MpcRowLayout::shiftedOneStage(int r) const {
  if (r >= staged) return r;
  // Every staged block is stage-major: 4 rows per stage (input, state), speed_faces (speed),
  // 8 (corners).
  const bool speed = r >= input_speed && r < rate_upper;
  const bool corner = r >= corners;
  const int width = speed ? speed_faces : corner ? 8 : 4;
  const int start = corner            ? corners
                    : speed           ? input_speed
                    : r < input_lower ? input_upper
                    : r < input_speed ? input_lower
                    : r < rate_lower  ? rate_upper
                    : r < state_upper ? rate_lower
                    : r < state_lower ? state_upper
                                      : state_lower;
  return r - start < width ? -1 : r - width;
}

MpcController::MpcController(const MpcSettings& settings, double ts, MpcVariant variant,
                             const ImageGeometry& geometry, const LimiterSettings& limiter,
                             const VelocityLag& lag)
    : s_(settings),
      ts_(ts),
      variant_(variant),
      N_(settings.horizon),
      n_(4 * settings.horizon),
      rows_(MpcRowLayout::of(variant, settings.horizon, settings.input_set,
                             settings.du_max.minCoeff() > 0.0,
                             settings.state_set == StateSet::kCorners)),
      m_(rows_.rows),
      ns_(slackCount(variant)) {
  const auto errors = common::validate(s_, "control.mpc");
  if (!errors.empty()) throw std::invalid_argument(errors.front());
  if (!(ts > 0.0)) throw std::invalid_argument("control.ts must be > 0");
  Q_ = s_.q.asDiagonal();
  R_ = s_.r.asDiagonal();
  Rd_ = s_.r_delta.asDiagonal();
  P_ = Q_;
  window_ = VisibilityWindow::of(geometry, s_.visibility_margin_px);
  corner_scale_ = {geometry.px, geometry.py};
  if (rows_.hasSpeed()) speed_ = SpeedPolytope::of(limiter.max_speed);
  setStateRows(geometry);
  H_.setZero(n_, n_);
  f_.setZero(n_);
  plan_.setZero(n_);
  Hx_.setZero(n_);
  llt_ = Eigen::LLT<Eigen::MatrixXd>(n_);
  if (m_ > 0) setConstantRows();
  if (ns_ > 0) setSoftProblem(geometry);
  if (s_.model == PredictionModel::kVelocityLag) setLagModel(lag);
}

void MpcController::setStateRows(const ImageGeometry& geometry) {
  // State rows C e <= h. Box: e <= e_max, -e <= -e_min.
  h_up_ = s_.e_max;
  h_lo_ = -s_.e_min;
  if (rows_.hasState() && s_.state_set != StateSet::kBox) {
    // With q = e + q*: c'q <= -S/2 becomes c'e <= -S/2 - c'q*, for
    //   x upper c = (1, 0, -x_hi, 0), x lower c = (-1, 0, x_lo, 0), y likewise.
    const VisibilityWindow& v = window_;
    C_up_.row(0) << 1.0, 0.0, -v.x_hi, 0.0;
    C_up_.row(1) << 0.0, 1.0, -v.y_hi, 0.0;
    C_lo_.row(0) << -1.0, 0.0, v.x_lo, 0.0;
    C_lo_.row(1) << 0.0, -1.0, v.y_lo, 0.0;
    for (int d = 0; d < 2; ++d) {
      h_up_[d] = -v.half_extent - C_up_.row(d).dot(geometry.q_star);
      h_lo_[d] = -v.half_extent - C_lo_.row(d).dot(geometry.q_star);
      // Rows in pixels (at a_n = 1 m): the slack s_d of a softened solve is then about
      // s_d / a_n px and soft_l1 a price per pixel. In x_n units (metres) the rows'
      // multipliers exceed soft_l1 = 1000 near the window edge (measured: a feasible hard
      // problem was "softened" by 0.002 m), so the penalty was no longer exact.
      const double scale = d == 0 ? geometry.px : geometry.py;
      C_up_.row(d) *= scale;
      C_lo_.row(d) *= scale;
      h_up_[d] *= scale;
      h_lo_[d] *= scale;
    }
    // The target itself must be visible, or the constraint would hold the vehicle off it.
    const Eigen::Vector4d zero = Eigen::Vector4d::Zero();
    if (!((C_up_ * zero - h_up_).maxCoeff() <= 0.0 && (C_lo_ * zero - h_lo_).maxCoeff() <= 0.0))
      throw std::invalid_argument(
          "control.mpc.visibility_margin_px = [" + std::to_string(s_.visibility_margin_px.x()) +
          ", " + std::to_string(s_.visibility_margin_px.y()) +
          "]: the desired view (target.*) puts the tag outside the visibility window; reduce "
          "the margin or use control.mpc.state_set = box");
    if (s_.state_set == StateSet::kCorners) {
      // The corner rows replace the x_n, y_n rows, which become 0 <= 1 (never active).
      C_up_.topRows<2>().setZero();
      C_lo_.topRows<2>().setZero();
      h_up_.head<2>().setOnes();
      h_lo_.head<2>().setOnes();
    }
  }
}

void MpcController::setConstantRows() {
  G_.setZero(m_, n_);
  w_.setZero(m_);
  // Input bounds are constant rows: u_i <= u_max and -u_i <= -u_min.
  for (int i = 0; i < n_; ++i) {
    G_(rows_.input_upper + i, i) = 1.0;
    G_(rows_.input_lower + i, i) = -1.0;
    w_[rows_.input_upper + i] = s_.u_max[i % 4];
    w_[rows_.input_lower + i] = -s_.u_min[i % 4];
  }
  // Speed rows, constant too: n_j' v(k+i) <= b_j for every stage i and face j.
  for (int i = 0; i < N_; ++i)
    for (int j = 0; j < rows_.speed_faces; ++j) {
      const int r = rows_.input_speed + rows_.speed_faces * i + j;
      G_.block<1, 3>(r, 4 * i) = speed_.normals.row(j);
      w_[r] = speed_.offsets[j];
    }
  // Rate rows: u(k+i) - u(k+i-1) within +-du_max; stage 0's bound moves with u(k-1)
  // (setRateBounds), the others are constant.
  for (int i = 0; rows_.hasRate() && i < n_; ++i) {
    G_(rows_.rate_upper + i, i) = 1.0;
    G_(rows_.rate_lower + i, i) = -1.0;
    if (i >= 4) {
      G_(rows_.rate_upper + i, i - 4) = -1.0;
      G_(rows_.rate_lower + i, i - 4) = 1.0;
    }
    w_[rows_.rate_upper + i] = s_.du_max[i % 4];
    w_[rows_.rate_lower + i] = s_.du_max[i % 4];
  }
  qp::Settings qs;
  qs.max_iterations = s_.max_iterations;
  hard_ = std::make_unique<qp::QpSolver>(n_, m_, 0, qs);
  warm_.setZero(m_ + ns_);
}

void MpcController::setSoftProblem(const ImageGeometry& geometry) {
  const int ms = m_ + ns_;
  Hs_.setZero(n_ + ns_, n_ + ns_);
  fs_.setZero(n_ + ns_);
  Gs_.setZero(ms, n_ + ns_);
  ws_.setZero(ms);
  // Slack columns: state rows of dimension d use s_d, terminal rows use s_{4+d}, each
  // in pixels at a_n = 1 m (row r <= w + s / c_j with c_j the focal length for rows in
  // feature units, 1 for the visibility rows, already in pixels). The penalty is exact
  // while the hard problem's multipliers, summed over a slack's rows and divided by c_j,
  // stay below soft_l1; in feature units the terminal rows' sums reach 3207 near the
  // terminal set, above soft_l1 = 1000 (the softened answer was then not the hard one).
  const Eigen::Vector4d unit(geometry.px, geometry.py, std::sqrt(geometry.px * geometry.py),
                             std::sqrt(geometry.px * geometry.py));
  const bool vis = rows_.hasState() && s_.state_set != StateSet::kBox;
  for (int j = 0; j < ns_; ++j)
    slack_unit_[j] = (j < 4 && vis && j < 2) ? 1.0 : unit[j % 4];
  for (int r = rows_.state_upper; r < rows_.corners; ++r) {
    const int j = (r - rows_.state_upper) % 4;
    Gs_(r, n_ + j) = -1.0 / slack_unit_[j];
  }
  // Corner rows, in pixels: x rows share s_0, y rows s_1.
  for (int r = rows_.corners; r < rows_.staged; ++r) Gs_(r, n_ + (r - rows_.corners) % 2) = -1.0;
  for (int r = rows_.terminal_upper; r < rows_.rows; ++r) {
    const int j = 4 + (r - rows_.terminal_upper) % 4;
    Gs_(r, n_ + j) = -1.0 / slack_unit_[j];
  }
  for (int j = 0; j < ns_; ++j) Gs_(m_ + j, n_ + j) = -1.0;  // s >= 0
  Hs_.bottomRightCorner(ns_, ns_).diagonal().setConstant(2.0 * s_.soft_l2);
  fs_.tail(ns_).setConstant(s_.soft_l1);
  qp::Settings qs;
  qs.max_iterations = s_.max_iterations;
  soft_ = std::make_unique<qp::QpSolver>(n_ + ns_, ms, 0, qs);
}

ControllerKind MpcController::kind() const {
  switch (variant_) {
    case MpcVariant::kUnconstrained:
      return ControllerKind::kMpc;
    case MpcVariant::kInput:
      return ControllerKind::kMpc1;
    case MpcVariant::kInputState:
      return ControllerKind::kMpc2;
    case MpcVariant::kTerminal:
      break;
  }
  return ControllerKind::kTcmpc;
}

void MpcController::reset() {
  have_warm_ = false;
  last_soft_ = false;
  last_softened_ = false;
  u_prev_.setZero();
  v0_.setZero();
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
  addRateCost();
}

void MpcController::addRateCost() {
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
  if (!rows_.hasState()) return;
  if (lagged_) {
    buildLagConstraints();
    return;
  }
  // e(k+i) = e + B sum_{j<i} u_j, i = 1..N, so C e(k+i) <= h is the row block
  // [CB .. CB 0 .. 0] (i blocks) U <= h - C e.
  const Eigen::Matrix4d CB_up = C_up_ * B, CB_lo = C_lo_ * B;
  const Eigen::Vector4d w_up = h_up_ - C_up_ * e, w_lo = h_lo_ - C_lo_ * e;
  for (int i = 1; i <= N_; ++i) {
    const int up = rows_.state_upper + 4 * (i - 1), lo = rows_.state_lower + 4 * (i - 1);
    for (int j = 0; j < i; ++j) {
      G_.block<4, 4>(up, 4 * j) = CB_up;
      G_.block<4, 4>(lo, 4 * j) = CB_lo;
    }
    w_.segment<4>(up) = w_up;
    w_.segment<4>(lo) = w_lo;
  }
  if (rows_.hasTerminal()) {
    const int up = rows_.terminal_upper, lo = rows_.terminal_lower;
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

void MpcController::setWarmStart(const qp::QpSolver& solver, int rows, bool shift,
                                 qp::QpSolver* target) {
  // Shifted: rows of stage i move to stage i-1 (stage 0 is consumed); terminal and slack
  // rows stay. Unshifted: every row stays where it is.
  const auto active = solver.activeSet();
  int count = 0;
  for (Eigen::Index a = 0; a < active.size(); ++a) {
    const int row = shift ? rows_.shiftedOneStage(active[a]) : active[a];
    if (row >= 0 && row < rows) warm_[count++] = row;
  }
  target->setWarmStart(warm_.head(count));
}

ControlOutput MpcController::update(const ControlInput& in) {
  ControlOutput out;
  const Eigen::Matrix4d B = ts_ * in.L_u;
  double constant = 0.0;
  if (lagged_) {
    setInitialVelocity(in);
    buildLagPrediction(in.L_u, in.e);
    setLagTerminalCost(in.L_u);
    constant = buildLagCost(in.L_u);
  } else {
    setTerminalCost(B);
    buildCost(B, in.e);
    constant = in.e.dot((static_cast<double>(N_) * Q_ + P_) * in.e) + u_prev_.dot(Rd_ * u_prev_);
  }
  last_has_qp_ = false;

  if (variant_ == MpcVariant::kUnconstrained) {
    llt_.compute(H_);
    plan_ = -f_;
    llt_.solveInPlace(plan_);
  } else {
    solveConstrained(B, in, &out);
    clampPlan(&out);
  }
  out.u = plan_.head<4>();
  Hx_.noalias() = H_ * plan_;
  out.objective = 0.5 * plan_.dot(Hx_) + f_.dot(plan_) + constant;
  u_prev_ = out.u;
  return out;
}

void MpcController::setTerminalCost(const Eigen::Matrix4d& B) {
  P_ = Q_;
  if (variant_ == MpcVariant::kTerminal) {
    if (s_.terminal_cost == TerminalCost::kDare) {
      if (!solveDare(Eigen::Matrix4d::Identity(), B, Q_, R_, &P_, nullptr, s_.dare_max_iterations,
                     s_.dare_tolerance))
        P_ = Q_;
    } else if (s_.terminal_cost == TerminalCost::kNone) {
      P_.setZero();
    }
  }
}

void MpcController::solveConstrained(const Eigen::Matrix4d& B, const ControlInput& in,
                                     ControlOutput* out_ptr) {
  ControlOutput& out = *out_ptr;
  buildHardConstraints(B, in.e);
  buildCornerRows(in);
  if (rows_.hasRate()) {
    // u(k) within du_max of the last command (feasible: u(k+i) = u(k-1) is in the box).
    w_.segment<4>(rows_.rate_upper) = s_.du_max + u_prev_;
    w_.segment<4>(rows_.rate_lower) = s_.du_max - u_prev_;
  }
  last_has_qp_ = true;
  out.has_qp = true;
  qp::Status st = qp::Status::kNotRun;
  const qp::WarmStart warm = have_warm_ ? qp::WarmStart::kActiveSet : qp::WarmStart::kCold;
  const qp::QpSolver* used = nullptr;
  // While the terminal set stays out of reach, the hard problem is infeasible step after
  // step: go straight to the softened one. It is exact: with slacks at zero its solution
  // is the hard one (the L1 penalty exceeds the multipliers), so "softened" is decided
  // by the slacks, exactly as by a failed hard solve.
  // A terminal set out of reach of the bounded inputs makes the hard problem infeasible
  // for certain: its attempt (tens of iterations before it proves that) is skipped, and
  // the softened solve is the very one that would have followed it.
  const bool out_of_reach = soft_ && !last_softened_ && terminalSetOutOfReach();
  if (soft_ && (last_softened_ || out_of_reach)) {
    buildSoftProblem();
    st = soft_->solve(Hs_, fs_, Gs_, ws_, warm);
    out.qp_iterations = soft_->info().iterations;
    out.qp_solve_us = soft_->info().solve_time_us;
    used = soft_.get();
    const bool slacks = soft_->x().tail(ns_).maxCoeff() > kSlackTol;
    // Out of reach, "softened" is what it was after a failed hard attempt.
    out.softened = out_of_reach ? st != qp::Status::kSolved || slacks
                                : st == qp::Status::kSolved && slacks;
  } else {
    st = hard_->solve(H_, f_, G_, w_, warm);
    out.qp_iterations = hard_->info().iterations;
    out.qp_solve_us = hard_->info().solve_time_us;
    used = hard_.get();
    if (st != qp::Status::kSolved && soft_) {
      buildSoftProblem();
      st = soft_->solve(Hs_, fs_, Gs_, ws_, warm);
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
  out.qp_status = st;
  plan_ = used->x().head(n_);
  // An iteration-capped solve is dual feasible and still a sensible command once
  // clamped; anything else has no usable solution.
  if (st != qp::Status::kSolved && st != qp::Status::kMaxIterations) {
    out.status = ControlStatus::kQpFailed;
    plan_.setZero();
  }
  if (st == qp::Status::kSolved) {
    // After a softened solve the active set is kept in place, not shifted: softened plans
    // are bang-bang over the whole horizon (the same box or rate row active at every
    // stage), so the shift would only lose the last stage's rows, which then re-enter
    // (docs/qp.md, "The warm start after a softened solve"). Either way the optimum is the
    // same; only the solver's path differs.
    const bool shift = used != soft_.get();
    setWarmStart(*used, m_, shift, hard_.get());
    if (soft_) setWarmStart(*used, m_ + ns_, shift, soft_.get());
    have_warm_ = true;
  } else {
    have_warm_ = false;
    if (!plan_.allFinite()) plan_.setZero();
  }
}

bool MpcController::terminalSetOutOfReach() const {
  if (!rows_.hasTerminal()) return false;
  for (int r = rows_.terminal_upper; r < rows_.rows; ++r) {
    // min over the box of g'U: each term at the bound that makes it smallest.
    double lowest = 0.0;
    double size = std::abs(w_[r]);
    for (int i = 0; i < n_; ++i) {
      const double g = G_(r, i);
      if (g == 0.0) continue;
      const int d = i % 4;
      double lo = s_.u_min[d], hi = s_.u_max[d];
      if (rows_.hasRate()) {
        const double reach = (i / 4 + 1) * s_.du_max[d];
        lo = std::max(lo, u_prev_[d] - reach);
        hi = std::min(hi, u_prev_[d] + reach);
      }
      const double term = g * (g > 0.0 ? lo : hi);
      lowest += term;
      size += std::abs(term);
    }
    if (lowest > w_[r] + kReachTol * (1.0 + size)) return true;
  }
  return false;
}

void MpcController::clampPlan(ControlOutput* out_ptr) {
  ControlOutput& out = *out_ptr;
  // Input bounds hold to solver tolerance; clamp so the command is inside them exactly.
  // (mpc, the unconstrained baseline, is left as it is: the limiter bounds it.)
  out.bound_excess = std::max(
      {(plan_.head<4>() - s_.u_max).maxCoeff(), (s_.u_min - plan_.head<4>()).maxCoeff(), 0.0});
  if (rows_.hasSpeed())
    out.bound_excess = std::max(out.bound_excess, speedExcess(plan_.head<3>()));
  for (int i = 0; i < n_; ++i) plan_[i] = std::clamp(plan_[i], s_.u_min[i % 4], s_.u_max[i % 4]);
  // Then onto the polytope by scaling v(k+i) towards zero (inside the box, which holds
  // zero): the largest k <= 1 with n_j' k v <= b_j for every face.
  for (int i = 0; rows_.hasSpeed() && i < N_; ++i) {
    const Eigen::Vector3d v = plan_.segment<3>(4 * i);
    double k = 1.0;
    for (int j = 0; j < SpeedPolytope::kFaces; ++j) {
      const double a = speed_.normals.row(j).dot(v);
      if (a > speed_.offsets[j]) k = std::min(k, speed_.offsets[j] / a);
    }
    plan_.segment<3>(4 * i) = k * v;
  }
}

double MpcController::speedExcess(const Eigen::Vector3d& v) const {
  return std::max(0.0, (speed_.normals * v - speed_.offsets).maxCoeff());
}

bool MpcController::lastQp(qp::Problem* problem, Eigen::VectorXd* x, qp::Info* info) const {
  if (!last_has_qp_) return false;
  const qp::QpSolver& solver = last_soft_ ? *soft_ : *hard_;
  problem->H = last_soft_ ? Hs_ : H_;
  problem->f = last_soft_ ? fs_ : f_;
  problem->G = last_soft_ ? Gs_ : G_;
  problem->w = last_soft_ ? ws_ : w_;
  problem->A.resize(0, problem->H.cols());
  problem->b.resize(0);
  *x = solver.x();
  *info = solver.info();
  return true;
}

}  // namespace tcmpc::control
