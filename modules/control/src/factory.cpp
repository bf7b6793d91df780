#include <stdexcept>

#include "tcmpc/control/controller.h"
#include "tcmpc/control/ibvs.h"

namespace tcmpc::control {

std::string availableControllers() { return "ibvs"; }

std::unique_ptr<Controller> makeController(const ControlSettings& settings) {
  if (settings.controller == "ibvs") return std::make_unique<IbvsController>(settings.ibvs);
  throw std::invalid_argument("controller '" + settings.controller +
                              "' is not available in this build; available: " +
                              availableControllers());
}

}  // namespace tcmpc::control
