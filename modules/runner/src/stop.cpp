#include "tcmpc/runner/stop.h"

#include <csignal>

namespace tcmpc::runner {
namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the stop flag must be signal-safe");

extern "C" void onStopSignal(int) {
  // The handler stays installed: a second or third Ctrl-C during the orderly stop (the
  // zero-velocity hold, the flush) must not cut it short.
  g_stop.store(true);
}

}  // namespace

const std::atomic<bool>& installStopHandlers() {
  std::signal(SIGINT, onStopSignal);
  std::signal(SIGTERM, onStopSignal);
  return g_stop;
}

}  // namespace tcmpc::runner
