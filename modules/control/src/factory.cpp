#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"
#include "tcmpc/control/mpc.h"

namespace tcmpc::control {

std::unique_ptr<Controller> makeController(const ControlSettings& settings,
                                           const ImageGeometry& geometry,
                                           const LimiterSettings& limiter) {
  switch (settings.controller) {
    case ControllerKind::kIbvs:
      return std::make_unique<IbvsController>(settings.ibvs);
    case ControllerKind::kMpc:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kUnconstrained);
    case ControllerKind::kMpc1:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInput,
                                             geometry, limiter);
    case ControllerKind::kMpc2:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInputState,
                                             geometry, limiter);
    case ControllerKind::kTcmpc:
      break;
  }
  return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kTerminal, geometry,
                                         limiter);
}

}  // namespace tcmpc::control
