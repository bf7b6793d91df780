#pragma once

#include "tcmpc/control/controller.h"

namespace tcmpc::control {

/// Classical moment-based IBVS (paper eq. 11): u = -lambda L_u^{-1} e.
/// L_u is inverted with a column-pivoting QR; a (near-)singular L_u gives
/// ControlStatus::kSingularInteraction and u = 0 rather than a huge command (the limiter
/// would scale it, but its direction is meaningless).
class IbvsController final : public Controller {
 public:
  explicit IbvsController(const IbvsSettings& settings);
  ControlOutput update(const ControlInput& in) override;
  ControllerKind kind() const override { return ControllerKind::kIbvs; }
  /// The gain used for an error of norm |e| (constant or adaptive), 1/s.
  double gain(double error_norm) const;

 private:
  IbvsSettings settings_;
};

}  // namespace tcmpc::control
