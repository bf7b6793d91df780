// SIGINT / SIGTERM end a run cleanly (exit code 130, docs/cli.md): the handler only raises
// a flag; the run loop finishes the current frame, commands hover and flushes.
#pragma once

#include <atomic>

namespace tcmpc::runner {

/// Installs handlers for SIGINT and SIGTERM that set the returned flag. The handlers stay
/// installed: later signals during the orderly stop only set the flag again, so that a
/// second Ctrl-C cannot cut the zero-velocity hold or leave files half written (SIGKILL
/// still ends a stuck process). The flag is the process's only global: a signal handler
/// can reach nothing else.
const std::atomic<bool>& installStopHandlers();

}  // namespace tcmpc::runner
