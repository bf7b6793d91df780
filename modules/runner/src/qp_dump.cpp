#include "tcmpc/runner/qp_dump.h"

#include <nlohmann/json.hpp>
#include <stdexcept>

namespace tcmpc::runner {
namespace {

nlohmann::json matrix(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(std::move(row));
  }
  return rows;
}

nlohmann::json vector(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

}  // namespace

QpDumpWriter::QpDumpWriter(const std::string& path) : out_(path), path_(path) {
  if (!out_) throw std::runtime_error(path + ": cannot create the QP dump file");
}

void QpDumpWriter::write(int step, const qp::Problem& qp, const Eigen::VectorXd& x,
                         const qp::Info& info) {
  nlohmann::json j;
  j["step"] = step;
  j["H"] = matrix(qp.H);
  j["f"] = vector(qp.f);
  j["G"] = matrix(qp.G);
  j["w"] = vector(qp.w);
  if (qp.A.rows() > 0) {
    j["A"] = matrix(qp.A);
    j["b"] = vector(qp.b);
  }
  j["x"] = vector(x);
  j["status"] = qp::toString(info.status);
  j["objective"] = info.objective;
  out_ << j.dump() << '\n';
}

void QpDumpWriter::close() {
  out_.close();
  if (!out_) throw std::runtime_error(path_ + ": write failed");
}

}  // namespace tcmpc::runner
