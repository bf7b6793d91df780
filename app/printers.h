// What the run commands print on stdout: each reads the RunSummary's fields.
#pragma once

#include <optional>
#include <string>

#include "tcmpc/runner/summary.h"

namespace tcmpc::cli {

/// `v` with printf's `format`, or "n/a" when the run does not define it.
std::string fmt(const std::optional<double>& v, const char* format);

/// simulate's summary; `out` the run folder, `images` whether run_Images/ was written.
void printSummary(const runner::RunSummary& s, const std::string& out, bool images);

/// The link lines of a run that talked to an autopilot (live, replay --px4); nothing
/// when it did not.
void printLink(const runner::LinkSummary& l);

/// replay's summary of `input`, written to the run folder `out`.
void printReplaySummary(const runner::RunSummary& s, const std::string& input,
                        const std::string& out);

/// live's summary of `device`; `files` the run folder's files, as printed ("{a,b}").
void printLiveSummary(const runner::RunSummary& s, const std::string& device,
                      const std::string& out, const std::string& files);

}  // namespace tcmpc::cli
