#include "tcmpc/control/ibvs.h"

#include <Eigen/QR>
#include <cmath>

namespace tcmpc::control {

IbvsController::IbvsController(const IbvsSettings& settings) : settings_(settings) {}

double IbvsController::gain(double error_norm) const {
  if (!settings_.adaptive) return settings_.lambda;
  const double span = settings_.lambda_0 - settings_.lambda_inf;
  return span * std::exp(-settings_.lambda_slope * error_norm / span) + settings_.lambda_inf;
}

ControlOutput IbvsController::update(const ControlInput& in) {
  ControlOutput out;
  const Eigen::ColPivHouseholderQR<Eigen::Matrix4d> qr(in.L_u);
  if (qr.rank() < 4) {
    out.status = ControlStatus::kSingularInteraction;
    return out;
  }
  out.u = -gain(in.e.norm()) * qr.solve(in.e);
  return out;
}

}  // namespace tcmpc::control
