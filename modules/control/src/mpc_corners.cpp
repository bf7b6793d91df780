// control.mpc.state_set = corners: the visibility rows on each of the tag's four corners
// (docs/control.md, "Visibility of the corners"), and with tilt_prediction the shift of the
// real image by the tilt the planned acceleration needs.
#include <algorithm>
#include <array>

#include "tcmpc/control/mpc.h"

namespace tcmpc::control {
namespace {

constexpr double kGravity = 9.80665;  // m/s^2

// +1 for the two corners with the larger coordinate c (they face the window's upper edge),
// -1 for the other two; ties go by corner order, so each side gets exactly two.
std::array<double, 8> facingSides(const Eigen::Matrix<double, 8, 1>& p) {
  std::array<double, 8> side{};
  for (int c = 0; c < 2; ++c) {
    std::array<int, 4> order{0, 1, 2, 3};
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return p[2 * a + c] < p[2 * b + c]; });
    for (int k = 0; k < 4; ++k) side[2 * order[k] + c] = k < 2 ? -1.0 : 1.0;
  }
  return side;
}

}  // namespace

void MpcController::buildCornerRows(const ControlInput& in) {
  if (!rows_.hasCorners()) return;
  const int base = rows_.corners;
  if (!in.has_corners || !in.corners.allFinite() || !in.L_corners.allFinite()) {
    // Nothing to constrain with: the rows are 0 <= 1 this step.
    G_.middleRows(base, 8 * N_).setZero();
    w_.segment(base, 8 * N_).setOnes();
    return;
  }
  const bool tilt = lagged_ && s_.tilt_prediction;
  // The image shift per unit of level-frame acceleration (a_x, a_y): roll = a_y / g,
  // pitch = -a_x / g.
  Eigen::Matrix<double, 8, 2> shift = Eigen::Matrix<double, 8, 2>::Zero();
  if (tilt) {
    shift.col(0) = -in.corner_tilt.col(1) / kGravity;
    shift.col(1) = in.corner_tilt.col(0) / kGravity;
  }
  const std::array<double, 8> side = facingSides(in.corners);
  const double lo[2] = {window_.x_lo, window_.y_lo}, hi[2] = {window_.x_hi, window_.y_hi};
  for (int r = 0; r < 8; ++r) {
    const int c = r % 2;
    // side * (p + L disp + shift a) <= side * bound, times px (x) or py (y): pixels at a_n
    // = 1 m like the moment rows, so one slack price serves both.
    const double k = side[r] * corner_scale_[c];
    const Eigen::Matrix<double, 1, 4> L = k * in.L_corners.row(r);
    const Eigen::Matrix<double, 1, 2> T = k * shift.row(r);
    const double room = k * ((side[r] > 0 ? hi[c] : lo[c]) - in.corners[r]);
    Eigen::Vector4d a_prev = Eigen::Vector4d::Ones(), a_i = lag_a_;  // a^(i-1), a^i
    for (int i = 1; i <= N_; ++i) {
      const int row = base + 8 * (i - 1) + r;
      double w = room;
      if (lagged_) w -= L.dot(lag_F_.col(i).cwiseProduct(v0_));
      if (tilt) {
        // The mean acceleration over step i: (v(k+i) - v(k+i-1)) / Ts.
        w -= T.dot((a_i - a_prev).cwiseProduct(v0_).head<2>()) / ts_;
        a_prev = a_i;
        a_i = a_i.cwiseProduct(lag_a_);
      }
      w_[row] = w;
      for (int l = 0; l < i; ++l) {
        const int m = i - 1 - l;  // u(k+l) acts on stage i through its (m+1)-th step
        Eigen::Matrix<double, 1, 4> g =
            lagged_ ? Eigen::Matrix<double, 1, 4>(L.cwiseProduct(lag_D_.col(m).transpose()))
                    : Eigen::Matrix<double, 1, 4>(ts_ * L);
        if (tilt) {
          const Eigen::Vector4d dW =
              m == 0 ? Eigen::Vector4d(lag_W_.col(0)) : Eigen::Vector4d(lag_W_.col(m) - lag_W_.col(m - 1));
          g.head<2>() += T.cwiseProduct(dW.head<2>().transpose()) / ts_;
        }
        G_.block<1, 4>(row, 4 * l) = g;
      }
      for (int l = i; l < N_; ++l) G_.block<1, 4>(row, 4 * l).setZero();
    }
  }
}

}  // namespace tcmpc::control
