// The one place where what a command throws becomes a message and an exit code.
#pragma once

#include <exception>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

#include "tcmpc/common/error.h"

namespace tcmpc::cli {

/// What a failure prints on stderr and how the program ends.
struct Failure {
  common::Exit exit{common::Exit::kInternal};
  std::vector<std::string> lines;  // each printed followed by '\n'
};

/// The kind and message of `error`, by its type (docs/cli.md, "Exit codes"):
/// common::Error by its kind; config::ConfigError (one "config error: " line per message),
/// compare::CompareConfigError and std::invalid_argument are usage; config::InputFileError,
/// replay::InputError and the std::runtime_error the modules throw for a file, folder or
/// device that cannot be opened, read or written (std::filesystem errors included) are
/// input; mavlink::LinkError is link; any other std::logic_error, or anything else, is a
/// bug: internal, "internal error: <message>".
Failure describe(std::exception_ptr error);

/// Runs `command` and maps what it throws with describe(), printing the lines on `err`.
/// @return the command's exit code, or the failure's.
int runGuarded(const std::function<int()>& command, std::ostream& err);

/// Throws common::Error of kind usage when `value` is empty but the flag was given (an
/// unset shell variable, --config "$F", must not silently mean "no file").
void requireNonEmpty(const std::string& flag, const std::string& value, bool given,
                     const char* what = "must name a file");

/// The exit-code table as --help prints it: one line per code.
std::string exitCodeHelp();

}  // namespace tcmpc::cli
