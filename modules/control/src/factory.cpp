#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"
#include "tcmpc/control/mpc.h"

namespace tcmpc::control {

std::unique_ptr<Controller> makeController(const ControlSettings& settings,
                                           const ImageGeometry& geometry,
                                           const LimiterSettings& limiter,
                                           const VelocityLag& lag) {
  switch (settings.controller) {
    case ControllerKind::kIbvs:
      return std::make_unique<IbvsController>(settings.ibvs);
    case ControllerKind::kMpc:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kUnconstrained,
                                             geometry, limiter, lag);
    case ControllerKind::kMpc1:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInput,
                                             geometry, limiter, lag);
    case ControllerKind::kMpc2:
      return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInputState,
                                             geometry, limiter, lag);
    case ControllerKind::kTcmpc:
      break;
  }
  return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kTerminal, geometry,
                                         limiter, lag);
}

}  // namespace tcmpc::control
