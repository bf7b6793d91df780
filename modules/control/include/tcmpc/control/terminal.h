#pragma once

#include <Eigen/Core>

namespace tcmpc::control {

/// Discrete algebraic Riccati solution P for e(k+1) = A e(k) + B u(k) with stage cost
/// e'Qe + u'Ru:  P = Q + A'PA - A'PB (R + B'PB)^{-1} B'PA. The TC-MPC terminal cost
/// (paper eq. 16, docs/control.md) with A = I, B = Ts L_u. Solved by the structure-
/// preserving doubling algorithm (quadratic convergence), until the largest change of P is
/// at most `tolerance` times max(1, max|P|).
/// @param iterations if non-null, receives the number of doubling steps.
/// @return false if (A, B) is not stabilisable enough for the iteration to converge in
///         `max_iterations` steps, or R is not positive definite; *P is then left as Q.
bool solveDare(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
               const Eigen::Matrix4d& R, Eigen::Matrix4d* P, int* iterations = nullptr,
               int max_iterations = 60, double tolerance = 1e-14);

/// Residual max|Q + A'PA - A'PB (R + B'PB)^{-1} B'PA - P| (tests, diagnostics).
double dareResidual(const Eigen::Matrix4d& A, const Eigen::Matrix4d& B, const Eigen::Matrix4d& Q,
                    const Eigen::Matrix4d& R, const Eigen::Matrix4d& P);

/// The augmented state x = (e, v) of control.mpc.model = velocity_lag: 8 states, 4 inputs.
using Matrix8d = Eigen::Matrix<double, 8, 8>;
using Matrix84d = Eigen::Matrix<double, 8, 4>;

/// solveDare for the augmented model (A 8 x 8, B 8 x 4, Q 8 x 8 positive semidefinite),
/// the same algorithm and stopping rule.
bool solveDare(const Matrix8d& A, const Matrix84d& B, const Matrix8d& Q, const Eigen::Matrix4d& R,
               Matrix8d* P, int* iterations = nullptr, int max_iterations = 60,
               double tolerance = 1e-14);

/// dareResidual for the augmented model.
double dareResidual(const Matrix8d& A, const Matrix84d& B, const Matrix8d& Q,
                    const Eigen::Matrix4d& R, const Matrix8d& P);

}  // namespace tcmpc::control
