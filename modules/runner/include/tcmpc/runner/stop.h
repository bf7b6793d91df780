// SIGINT / SIGTERM end a run cleanly (DESIGN section 10, exit code 130): the handler only
// raises a flag; the run loop finishes the current frame, commands hover and flushes.
#pragma once

#include <atomic>

namespace tcmpc::runner {

/// Installs handlers for SIGINT and SIGTERM that set the returned flag. After the first
/// signal the default action is restored, so a second Ctrl-C kills a stuck process.
/// The flag is the process's only global: a signal handler can reach nothing else.
const std::atomic<bool>& installStopHandlers();

}  // namespace tcmpc::runner
