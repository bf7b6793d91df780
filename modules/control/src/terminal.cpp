#include "tcmpc/control/terminal.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace tcmpc::control {

bool solveDare(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
               const Eigen::Matrix4d& R, Eigen::Matrix4d* P, int* iterations, int max_iterations,
               double tolerance) {
  *P = Q;
  const Eigen::LLT<Eigen::Matrix4d> r_llt(R);
  if (r_llt.info() != Eigen::Success) return false;
  // SDA: A_k, G_k = B R^-1 B' (grows to the controllability Gramian), H_k -> P.
  Eigen::Matrix4d Ak = A;
  Eigen::Matrix4d Gk = B * r_llt.solve(B.transpose());
  Eigen::Matrix4d Hk = Q;
  const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
  for (int k = 1; k <= max_iterations; ++k) {
    const Eigen::PartialPivLU<Eigen::Matrix4d> W(I + Gk * Hk);
    const Eigen::Matrix4d WA = W.solve(Ak);  // (I + G H)^-1 A
    const Eigen::Matrix4d WG = W.solve(Gk);  // (I + G H)^-1 G
    const Eigen::Matrix4d H_next = Hk + Ak.transpose() * Hk * WA;
    Gk = Gk + Ak * WG * Ak.transpose();
    Ak = Ak * WA;
    const double change = (H_next - Hk).cwiseAbs().maxCoeff();
    Hk = 0.5 * (H_next + H_next.transpose());
    if (!Hk.allFinite()) return false;
    if (change <= tolerance * std::max(1.0, Hk.cwiseAbs().maxCoeff())) {
      *P = Hk;
      if (iterations) *iterations = k;
      return true;
    }
  }
  return false;
}

double dareResidual(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
                    const Eigen::Matrix4d& R, const Eigen::Matrix4d& P) {
  const Eigen::Matrix4d S = R + B.transpose() * P * B;
  const Eigen::Matrix4d K = S.ldlt().solve(B.transpose() * P * A);
  const Eigen::Matrix4d res = Q + A.transpose() * P * A - A.transpose() * P * B * K - P;
  return res.cwiseAbs().maxCoeff();
}

}  // namespace tcmpc::control
