#include "failure.h"

#include <filesystem>
#include <new>
#include <stdexcept>

#include "tcmpc/compare/compare.h"
#include "tcmpc/config/config.h"
#include "tcmpc/mavlink/udp.h"
#include "tcmpc/replay/source.h"

namespace tcmpc::cli {

namespace {

using common::ErrorKind;
using common::Exit;

Failure one(Exit exit, const std::string& prefix, const char* what) {
  return {exit, {prefix + what}};
}

Failure ofError(const common::Error& e) {
  switch (e.kind()) {
    case ErrorKind::kLink:
      return one(Exit::kLink, "error: autopilot link: ", e.what());
    case ErrorKind::kInternal:
      return one(Exit::kInternal, "internal error: ", e.what());
    default:
      return one(common::exitOf(e.kind()), "error: ", e.what());
  }
}

}  // namespace

Failure describe(std::exception_ptr error) {
  try {
    std::rethrow_exception(error);
  } catch (const common::Error& e) {
    return ofError(e);
  } catch (const config::ConfigError& e) {
    Failure f{Exit::kUsage, {}};
    for (const auto& m : e.messages()) f.lines.push_back("config error: " + m);
    return f;
  } catch (const compare::CompareConfigError& e) {
    return one(Exit::kUsage, "error: ", e.what());
  } catch (const mavlink::LinkError& e) {
    return one(Exit::kLink, "error: autopilot link: ", e.what());
  } catch (const replay::InputError& e) {
    return one(Exit::kInput, "error: ", e.what());
  } catch (const config::InputFileError& e) {
    return one(Exit::kInput, "error: ", e.what());
  } catch (const std::invalid_argument& e) {
    // Settings and flags that break a rule (the modules' constructors, URLs, sim:// keys).
    return one(Exit::kUsage, "error: ", e.what());
  } catch (const std::logic_error& e) {
    return one(Exit::kInternal, "internal error: ", e.what());
  } catch (const std::filesystem::filesystem_error& e) {
    return one(Exit::kInput, "error: ", e.what());
  } catch (const std::runtime_error& e) {
    // The run folder, the records, the QP dump, the rawlog and the renderer's EGL context:
    // a file, folder or device that cannot be opened, read or written, named in what().
    return one(Exit::kInput, "error: ", e.what());
  } catch (const std::bad_alloc&) {
    return one(Exit::kInput, "error: ", "out of memory");
  } catch (const std::exception& e) {
    return one(Exit::kInternal, "internal error: ", e.what());
  } catch (...) {
    return one(Exit::kInternal, "internal error: ", "an exception that is not a std::exception");
  }
}

int runGuarded(const std::function<int()>& command, std::ostream& err) {
  try {
    return command();
  } catch (...) {
    const Failure f = describe(std::current_exception());
    for (const auto& line : f.lines) err << line << "\n";
    return common::exitCode(f.exit);
  }
}

void requireNonEmpty(const std::string& flag, const std::string& value, bool given,
                     const char* what) {
  if (given && value.empty()) throw common::Error(ErrorKind::kUsage, flag + ": " + what);
}

std::string exitCodeHelp() {
  constexpr std::size_t kWidth = 92, kIndent = 7;  // "  130  " then the meaning
  std::string out = "Exit codes:\n";
  for (const common::ExitCode& row : common::kExitCodes) {
    const std::string code = std::to_string(row.code);
    std::string line = std::string(kIndent - 2 - code.size(), ' ') + code + "  " +
                       std::string(row.name) + ":";
    std::string word;
    const std::string text = std::string(row.meaning) + " ";
    for (const char c : text) {
      if (c != ' ') {
        word += c;
        continue;
      }
      if (line.size() + 1 + word.size() > kWidth) {  // wrap under the meaning's first word
        out += line + "\n";
        line = std::string(kIndent - 1, ' ');
      }
      line += " " + word;
      word.clear();
    }
    out += line + "\n";
  }
  return out;
}

}  // namespace tcmpc::cli
