#include "tcmpc/runner/stop.h"

#include <csignal>

namespace tcmpc::runner {
namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the stop flag must be signal-safe");

extern "C" void onStopSignal(int sig) {
  g_stop.store(true);
  std::signal(sig, SIG_DFL);  // a second signal ends the process the default way
}

}  // namespace

const std::atomic<bool>& installStopHandlers() {
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  return g_stop;
}

}  // namespace tcmpc::runner
