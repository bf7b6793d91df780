// SIGINT / SIGTERM end a run cleanly (exit code 130, docs/cli.md): the handler only raises
// a flag; the run loop finishes the current frame, commands hover and flushes.
#pragma once

#include <atomic>

namespace tcmpc::runner {

/// Installs handlers for SIGINT and SIGTERM that set the returned flag. Later signals
/// during the orderly stop are counted and ignored, so that a second Ctrl-C cannot cut
/// the zero-velocity hold or leave files half written (SIGKILL still ends a stuck
/// process). The flag and the count are the process's only globals: a signal handler can
/// reach nothing else.
const std::atomic<bool>& installStopHandlers();

/// SIGINT/SIGTERM received since installStopHandlers().
int stopSignalCount();

}  // namespace tcmpc::runner
