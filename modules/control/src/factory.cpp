#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"
#include "tcmpc/control/mpc.h"

namespace tcmpc::control {

std::unique_ptr<Controller> makeController(const ControlSettings& settings,
                                           const ImageGeometry& geometry) {
  switch (settings.controller) {
    case ControllerKind::kIbvs:
      return std::make_unique<IbvsController>(settings.ibvs);
    case ControllerKind::kMpc:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kUnconstrained);
    case ControllerKind::kMpc1:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInput);
    case ControllerKind::kMpc2:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInputState,
                                             geometry);
    case ControllerKind::kTcmpc:
      break;
  }
  return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kTerminal,
                                         geometry);
}

}  // namespace tcmpc::control
