// Test utility: seeded random matrices (CONVENTIONS: a local std::mt19937, never rand()
// or Eigen::Random, so every test run draws the same numbers).
#pragma once

#include <Eigen/Core>
#include <random>

namespace tcmpc::testing {

/// rows x cols matrix of independent standard normal draws, column by column.
inline Eigen::MatrixXd gaussian(std::mt19937& rng, int rows, int cols) {
  std::normal_distribution<double> nd(0.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (int j = 0; j < cols; ++j) {
    for (int i = 0; i < rows; ++i) m(i, j) = nd(rng);
  }
  return m;
}

}  // namespace tcmpc::testing
