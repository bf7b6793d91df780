// The exit-code table, the one mapping of what the commands throw to it, and the tables in
// docs/cli.md and README.md that must say the same.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <typeinfo>
#include <vector>

#include "failure.h"
#include "tcmpc/common/error.h"
#include "tcmpc/compare/compare.h"
#include "tcmpc/config/config.h"
#include "tcmpc/mavlink/udp.h"
#include "tcmpc/replay/source.h"

namespace {

using tcmpc::cli::describe;
using tcmpc::cli::Failure;
using tcmpc::cli::runGuarded;
using tcmpc::common::Error;
using tcmpc::common::ErrorKind;
using tcmpc::common::Exit;
using tcmpc::common::exitCode;
using tcmpc::common::kExitCodes;

template <class E>
Failure describeThrown(const E& e) {
  return describe(std::make_exception_ptr(e));
}

// What runGuarded prints and returns for a command that throws `e`.
template <class E>
std::pair<int, std::string> guarded(const E& e) {
  std::ostringstream err;
  const int code = runGuarded([&]() -> int { throw e; }, err);
  return {code, err.str()};
}

TEST(ExitCodes, TheTableHasOneRowPerExitWithDistinctCodesAndNames) {
  std::set<int> codes;
  std::set<std::string_view> names;
  for (const auto& row : kExitCodes) {
    EXPECT_TRUE(codes.insert(row.code).second) << row.code;
    EXPECT_TRUE(names.insert(row.name).second) << row.name;
    EXPECT_EQ(row.meaning.find('|'), std::string_view::npos) << row.name;  // markdown cells
    EXPECT_EQ(&tcmpc::common::exitCodeRow(row.exit), &row) << row.name;
  }
  // The values scripts and the docs rely on.
  EXPECT_EQ(exitCode(Exit::kOk), 0);
  EXPECT_EQ(exitCode(Exit::kUsage), 2);
  EXPECT_EQ(exitCode(Exit::kInput), 3);
  EXPECT_EQ(exitCode(Exit::kLink), 4);
  EXPECT_EQ(exitCode(Exit::kRegression), 5);
  EXPECT_EQ(exitCode(Exit::kInternal), 70);
  EXPECT_EQ(exitCode(Exit::kInterrupted), 130);
}

TEST(ExitCodes, EachErrorKindEndsWithItsDocumentedCodeAndName) {
  const std::vector<std::pair<ErrorKind, std::string>> kinds{{ErrorKind::kUsage, "usage"},
                                                             {ErrorKind::kInput, "input"},
                                                             {ErrorKind::kLink, "link"},
                                                             {ErrorKind::kRegression, "regression"},
                                                             {ErrorKind::kInternal, "internal"}};
  for (const auto& [kind, name] : kinds) {
    const auto [code, err] = guarded(Error(kind, "what happened"));
    EXPECT_EQ(tcmpc::common::exitCodeRow(tcmpc::common::exitOf(kind)).name, name);
    EXPECT_EQ(code, tcmpc::common::exitCodeRow(tcmpc::common::exitOf(kind)).code) << name;
    EXPECT_NE(err.find("what happened\n"), std::string::npos) << name << ": " << err;
  }
  EXPECT_EQ(guarded(Error(ErrorKind::kUsage, "--out: must name a folder")),
            std::make_pair(2, std::string("error: --out: must name a folder\n")));
  EXPECT_EQ(guarded(Error(ErrorKind::kLink, "silent for 1 s")),
            std::make_pair(4, std::string("error: autopilot link: silent for 1 s\n")));
  EXPECT_EQ(guarded(Error(ErrorKind::kInternal, "x")).second, "internal error: x\n");
}

TEST(ExitCodes, TheModulesExceptionsMapToTheirKind) {
  const Failure cfg = describeThrown(tcmpc::config::ConfigError({"sim.dt = -1: must be > 0",
                                                                 "kf.q = x: must be a number"}));
  EXPECT_EQ(cfg.exit, Exit::kUsage);
  EXPECT_EQ(cfg.lines, (std::vector<std::string>{"config error: sim.dt = -1: must be > 0",
                                                 "config error: kf.q = x: must be a number"}));
  EXPECT_EQ(describeThrown(tcmpc::compare::CompareConfigError("c.yaml: no variants")).exit,
            Exit::kUsage);
  EXPECT_EQ(describeThrown(std::invalid_argument("--px4 x: not a URL")).exit, Exit::kUsage);
  EXPECT_EQ(describeThrown(tcmpc::config::InputFileError("cam.xml: not XML")).exit, Exit::kInput);
  EXPECT_EQ(describeThrown(tcmpc::replay::InputError("d: no images")).exit, Exit::kInput);
  const Failure link = describeThrown(tcmpc::mavlink::LinkError("port 14540 taken"));
  EXPECT_EQ(link.exit, Exit::kLink);
  EXPECT_EQ(link.lines, std::vector<std::string>{"error: autopilot link: port 14540 taken"});
  // Files and folders that cannot be written: the modules' std::runtime_error and the
  // filesystem's own errors are input, named in the message.
  const Failure out = describeThrown(std::runtime_error("/dev/null: exists and is not a folder"));
  EXPECT_EQ(out.exit, Exit::kInput);
  EXPECT_EQ(out.lines, std::vector<std::string>{"error: /dev/null: exists and is not a folder"});
  EXPECT_EQ(describeThrown(std::filesystem::filesystem_error(
                               "cannot create", "runs/x",
                               std::make_error_code(std::errc::permission_denied)))
                .exit,
            Exit::kInput);
  EXPECT_EQ(describeThrown(std::bad_alloc()).exit, Exit::kInput);
}

TEST(ExitCodes, ALogicErrorIsAnInternalErrorExit70NeverBadInput) {
  const auto [code, err] = guarded(std::logic_error("RawlogWriter::write after close()"));
  EXPECT_EQ(code, 70);
  EXPECT_EQ(err, "internal error: RawlogWriter::write after close()\n");
  // Its other subclasses (a map's at(), a vector grown too far) and any other std::exception
  // too; std::invalid_argument is the one logic_error that is a usage error (settings rules).
  EXPECT_EQ(guarded(std::out_of_range("map::at")),
            std::make_pair(70, std::string("internal error: map::at\n")));
  EXPECT_EQ(guarded(std::length_error("vector::_M_default_append")).first, 70);
  const auto [bc, bad_cast] = guarded(std::bad_cast());
  EXPECT_EQ(bc, 70);
  EXPECT_EQ(bad_cast.rfind("internal error: ", 0), 0u) << bad_cast;
  const auto [nc, not_std] = guarded(42);
  EXPECT_EQ(nc, 70);
  EXPECT_EQ(not_std, "internal error: an exception that is not a std::exception\n");
}

TEST(ExitCodes, ACommandsOwnCodeIsReturnedAsItIs) {
  std::ostringstream err;
  EXPECT_EQ(runGuarded([] { return 130; }, err), 130);
  EXPECT_EQ(runGuarded([] { return 0; }, err), 0);
  EXPECT_EQ(err.str(), "");
}

TEST(ExitCodes, HelpTextListsEveryRowOfTheTable) {
  const std::string help = tcmpc::cli::exitCodeHelp();
  const std::string flat = std::regex_replace(help, std::regex("\\s+"), " ");
  for (const auto& row : kExitCodes) {
    const std::string line =
        std::to_string(row.code) + " " + std::string(row.name) + ": " + std::string(row.meaning);
    EXPECT_NE(flat.find(line), std::string::npos) << line << "\n" << help;
  }
  std::istringstream lines(help);
  for (std::string l; std::getline(lines, l);) EXPECT_LE(l.size(), 92u) << l;
}

// ---------------------------------------------------------------------------------------
// The documents' tables: rows `| code | name | meaning |`, the first row with code 0.

struct Row {
  int code{0};
  std::string name, meaning;
};

std::string normalised(std::string s) {
  s = std::regex_replace(s, std::regex("`"), "");
  s = std::regex_replace(s, std::regex("\\s+"), " ");
  return std::regex_replace(s, std::regex("^ | $"), "");
}

// The exit-code table of a markdown document: the run of `| N | ... |` rows that starts
// with code 0, wherever it is. Empty when there is none.
std::vector<Row> exitCodeTable(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  const std::regex row(R"(^\s*\|\s*(\d+)\s*\|\s*([^|]*?)\s*\|\s*(.*?)\s*\|\s*$)");
  std::vector<Row> rows;
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (std::regex_match(line, m, row) && (!rows.empty() || m[1] == "0")) {
      rows.push_back({std::stoi(m[1]), normalised(m[2]), normalised(m[3])});
    } else if (!rows.empty()) {
      break;  // the table ended
    }
  }
  return rows;
}

// The table as it should read in markdown, for the failure message.
std::string expectedMarkdown() {
  std::string s = "| code | name | meaning |\n|---|---|---|\n";
  for (const auto& r : kExitCodes)
    s += "| " + std::to_string(r.code) + " | " + std::string(r.name) + " | " +
         std::string(r.meaning) + " |\n";
  return s;
}

void expectSameAsTheCode(const std::string& path) {
  const std::vector<Row> doc = exitCodeTable(path);
  ASSERT_EQ(doc.size(), kExitCodes.size())
      << path << ": no exit-code table with the code's rows; it should read:\n"
      << expectedMarkdown();
  for (size_t i = 0; i < doc.size(); ++i) {
    EXPECT_EQ(doc[i].code, kExitCodes[i].code) << path << " row " << i;
    EXPECT_EQ(doc[i].name, kExitCodes[i].name) << path << " row " << i;
    EXPECT_EQ(doc[i].meaning, normalised(std::string(kExitCodes[i].meaning)))
        << path << " row " << i << "; the table should read:\n"
        << expectedMarkdown();
  }
}

TEST(ExitCodes, DocsCliMdTableIsTheCodesTable) {
  expectSameAsTheCode(std::string(TCMPC_SOURCE_DIR) + "/docs/cli.md");
}

TEST(ExitCodes, ReadmeTableIsTheCodesTable) {
  expectSameAsTheCode(std::string(TCMPC_SOURCE_DIR) + "/README.md");
}

}  // namespace
