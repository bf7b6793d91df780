// How the program ends: one table of exit codes (code, name, meaning) that the CLI's
// main, its --help text and docs/cli.md all read, and one error type that carries the
// kind of failure it is. See docs/cli.md.
#pragma once

#include <array>
#include <stdexcept>
#include <string>
#include <string_view>

namespace tcmpc::common {

/// Every way a run of the program ends, in exit-code order.
enum class Exit { kOk, kUsage, kInput, kLink, kRegression, kInternal, kInterrupted };

/// One row of the exit-code table.
struct ExitCode {
  Exit exit;
  int code;                  // the process exit status
  std::string_view name;     // one word, as in docs/cli.md
  std::string_view meaning;  // one sentence for --help and the docs (plain text, no '|')
};

/// The exit-code table. docs/cli.md and README.md hold the same rows (a test compares).
inline constexpr std::array<ExitCode, 7> kExitCodes{{
    {Exit::kOk, 0, "ok", "done"},
    {Exit::kUsage, 2, "usage",
     "bad usage or config: a flag, a config key (the message names the key, the value and "
     "the rule), a value in the camera XML file that breaks a rule, or a simulation the "
     "configuration made diverge (stopped, with abort_reason in summary.json)"},
    {Exit::kInput, 3, "input",
     "bad input: an input file, dataset or camera that cannot be read (also a camera XML "
     "file that is missing or unreadable), a live camera lost (no frame for 3 s), no EGL "
     "display for the rendered camera, or an output that cannot be written"},
    {Exit::kLink, 4, "link",
     "autopilot link: not heard (no HEARTBEAT within 5 s), silent for 1 s during the run, "
     "OFFBOARD or arming refused or unanswered, or the local port taken"},
    {Exit::kRegression, 5, "regression",
     "compare --baseline found a regression (each one named on stderr)"},
    {Exit::kInternal, 70, "internal",
     "internal error: a bug in tcmpc-ibvs (the message says where); please report it"},
    {Exit::kInterrupted, 130, "interrupted",
     "interrupted by SIGINT or SIGTERM: the current frame finishes, its command becomes "
     "hover (zero velocity for px4.stop_hold_s on a link) and every file is flushed, "
     "summary.json marked interrupted"},
}};

/// The table's row of `e`.
constexpr const ExitCode& exitCodeRow(Exit e) {
  for (const ExitCode& row : kExitCodes)
    if (row.exit == e) return row;
  return kExitCodes[static_cast<std::size_t>(Exit::kInternal)];  // unreachable: every Exit has a row
}

/// The process exit status of `e`.
constexpr int exitCode(Exit e) { return exitCodeRow(e).code; }

/// What kind of failure an Error is: each ends the program with its Exit.
enum class ErrorKind { kUsage, kInput, kLink, kRegression, kInternal };

/// The exit a failure of `kind` ends the program with.
constexpr Exit exitOf(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kUsage:
      return Exit::kUsage;
    case ErrorKind::kInput:
      return Exit::kInput;
    case ErrorKind::kLink:
      return Exit::kLink;
    case ErrorKind::kRegression:
      return Exit::kRegression;
    case ErrorKind::kInternal:
      return Exit::kInternal;
  }
  return Exit::kInternal;
}

/// A failure with its kind; what() is the message a user can act on (it names the flag,
/// key or file). The CLI prints "error: <what>" and exits with exitCode(exitOf(kind())).
class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const { return kind_; }

 private:
  ErrorKind kind_;
};

}  // namespace tcmpc::common
