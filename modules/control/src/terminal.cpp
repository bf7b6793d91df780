#include "tcmpc/control/terminal.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace tcmpc::control {
namespace {

// One implementation for the 4-state integrator and the 8-state lag model (fixed sizes:
// no heap in the control loop).
template <int Nx>
bool solveDareSda(const Eigen::Matrix<double, Nx, Nx>& A, const Eigen::Matrix<double, Nx, 4>& B,
                  const Eigen::Matrix<double, Nx, Nx>& Q, const Eigen::Matrix4d& R,
                  Eigen::Matrix<double, Nx, Nx>* P, int* iterations, int max_iterations,
                  double tolerance) {
  using MatX = Eigen::Matrix<double, Nx, Nx>;
  *P = Q;
  const Eigen::LLT<Eigen::Matrix4d> r_llt(R);
  if (r_llt.info() != Eigen::Success) return false;
  // SDA: A_k, G_k = B R^-1 B' (grows to the controllability Gramian), H_k -> P.
  MatX Ak = A;
  MatX Gk = B * r_llt.solve(B.transpose());
  MatX Hk = Q;
  const MatX I = MatX::Identity();
  for (int k = 1; k <= max_iterations; ++k) {
    const Eigen::PartialPivLU<MatX> W(I + Gk * Hk);
    const MatX WA = W.solve(Ak);  // (I + G H)^-1 A
    const MatX WG = W.solve(Gk);  // (I + G H)^-1 G
    const MatX H_next = Hk + Ak.transpose() * Hk * WA;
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

template <int Nx>
double dareResidualOf(const Eigen::Matrix<double, Nx, Nx>& A,
                      const Eigen::Matrix<double, Nx, 4>& B,
                      const Eigen::Matrix<double, Nx, Nx>& Q, const Eigen::Matrix4d& R,
                      const Eigen::Matrix<double, Nx, Nx>& P) {
  using MatX = Eigen::Matrix<double, Nx, Nx>;
  const Eigen::Matrix4d S = R + B.transpose() * P * B;
  const Eigen::Matrix<double, 4, Nx> K = S.ldlt().solve(B.transpose() * P * A);
  const MatX res = Q + A.transpose() * P * A - A.transpose() * P * B * K - P;
  return res.cwiseAbs().maxCoeff();
}

}  // namespace

bool solveDare(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
               const Eigen::Matrix4d& R, Eigen::Matrix4d* P, int* iterations, int max_iterations,
               double tolerance) {
  return solveDareSda<4>(A, B, Q, R, P, iterations, max_iterations, tolerance);
}

bool solveDare(const Matrix8d& A, const Matrix84d& B, const Matrix8d& Q, const Eigen::Matrix4d& R,
               Matrix8d* P, int* iterations, int max_iterations, double tolerance) {
  return solveDareSda<8>(A, B, Q, R, P, iterations, max_iterations, tolerance);
}

double dareResidual(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
                    const Eigen::Matrix4d& R, const Eigen::Matrix4d& P) {
  return dareResidualOf<4>(A, B, Q, R, P);
}

double dareResidual(const Matrix8d& A, const Matrix84d& B, const Matrix8d& Q,
                    const Eigen::Matrix4d& R, const Matrix8d& P) {
  return dareResidualOf<8>(A, B, Q, R, P);
}

}  // namespace tcmpc::control
