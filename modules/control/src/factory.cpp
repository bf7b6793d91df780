#include <stdexcept>

#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"
#include "tcmpc/control/mpc.h"

namespace tcmpc::control {

std::string availableControllers() { return "ibvs, mpc, mpc1, mpc2, tcmpc"; }

std::unique_ptr<Controller> makeController(const ControlSettings& settings) {
  const std::string& c = settings.controller;
  if (c == "ibvs") return std::make_unique<IbvsController>(settings.ibvs);
  if (c == "mpc")
    return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kUnconstrained);
  if (c == "mpc1")
    return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInput);
  if (c == "mpc2")
    return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kInputState);
  if (c == "tcmpc")
    return std::make_unique<MpcController>(settings.mpc, settings.ts, MpcVariant::kTerminal);
  throw std::invalid_argument("controller '" + c + "' is not available in this build; available: " +
                              availableControllers());
}

}  // namespace tcmpc::control
