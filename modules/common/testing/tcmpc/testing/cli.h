// End-to-end test helpers: run the built CLI as a user would and give each test its own
// folders (ctest runs the tests of one file in parallel processes).
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "tcmpc/testing/files.h"

namespace tcmpc::testing {

struct CliResult {
  int exit_code{-1};
  std::string output;  // stdout and stderr
};

/// "Suite_Test" of the running test.
inline std::string currentTestName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return std::string(info->test_suite_name()) + "_" + info->name();
}

/// Runs `cli args` through the shell, output captured in a file named after the test.
inline CliResult runCli(const std::string& cli, const std::string& args) {
  const std::filesystem::path log =
      std::filesystem::path(::testing::TempDir()) / ("cli_output_" + currentTestName() + ".txt");
  const std::string cmd = cli + " " + args + " >" + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.output = slurp(log);
  return r;
}

/// An empty folder of the running test: TempDir/<prefix>_<test>_<name> (removed first).
inline std::filesystem::path freshDir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::path(::testing::TempDir()) / (prefix + "_" + currentTestName() + "_" + name);
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace tcmpc::testing
