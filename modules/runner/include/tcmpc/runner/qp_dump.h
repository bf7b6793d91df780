#pragma once

#include <fstream>
#include <string>

#include "tcmpc/qp/qp.h"

namespace tcmpc::runner {

/// `--dump-qp FILE`: one JSON object per line per QP solved,
/// {"step":k,"H":[[..]],"f":[..],"G":[[..]],"w":[..],"x":[..],"status":"Solved",
///  "objective":v} (dense, row-major; "A", "b" when equalities are used), so that anyone
/// can re-solve them with another solver.
class QpDumpWriter {
 public:
  /// @throws std::runtime_error naming the path when it cannot be created.
  explicit QpDumpWriter(const std::string& path);
  /// One QP: the problem, the solution x returned and the solver's info (status,
  /// objective).
  void write(int step, const qp::Problem& qp, const Eigen::VectorXd& x, const qp::Info& info);
  void close();

 private:
  std::ofstream out_;
  std::string path_;
};

}  // namespace tcmpc::runner
