// Many command lines through one tcmpc-ibvs process: the CLI tests that check a list of bad
// inputs (each an exit code and a message) run them as compare's sweep runs its runs, in a
// `tcmpc-ibvs compare-worker` that runs each command line through the same entry point as
// `main` (cli.h: runCommandLine) with fds 1 and 2 on the job's own output file. A process
// of the program costs about 0.26 s of CPU before main (it loads some 300 shared libraries);
// a job in a running worker costs what the job does.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "tcmpc/compare/worker.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace tcmpc::testing {

/// The words /bin/sh makes of `args` (quotes, escapes), as runCli's shell would pass them.
inline std::vector<std::string> shellWords(const std::string& args) {
  const std::filesystem::path out =
      std::filesystem::path(::testing::TempDir()) / ("cli_words_" + currentTestName() + ".bin");
  const std::string cmd = "printf '%s\\0' " + args + " >" + out.string();
  EXPECT_EQ(std::system(cmd.c_str()), 0) << "the shell could not split: " << args;
  const std::string bytes = slurp(out);
  std::vector<std::string> words;
  for (size_t start = 0, end; (end = bytes.find('\0', start)) != std::string::npos; start = end + 1)
    words.push_back(bytes.substr(start, end - start));
  return words;
}

/// Runs `cli` once per entry of `arg_lines` (shell words, as runCli takes them), all in one
/// worker process, one after another. The worker's protocol has no empty argument (an empty
/// field ends a job): a line with '' needs runCli. `launcher` (e.g. "timeout -s KILL 60")
/// runs the worker. @return each line's exit code and output, in order; a job the worker
/// never answered has exit_code -1 (and fails the test).
inline std::vector<CliResult> runEachInOneProcess(const std::string& cli,
                                                  const std::vector<std::string>& arg_lines,
                                                  const std::string& launcher = "") {
  namespace fs = std::filesystem;
  std::string input;
  std::vector<fs::path> logs;
  for (size_t i = 0; i < arg_lines.size(); ++i) {
    compare::WorkerRequest job;
    job.index = static_cast<int>(i);
    logs.push_back(fs::path(::testing::TempDir()) /
                   ("cli_job_" + currentTestName() + "_" + std::to_string(i) + ".txt"));
    job.log = logs.back().string();
    job.argv = shellWords(arg_lines[i]);
    job.argv.insert(job.argv.begin(), cli);
    input += compare::encodeRequest(job);
  }
  const fs::path in = fs::path(::testing::TempDir()) / ("cli_jobs_" + currentTestName() + ".in");
  const fs::path answers =
      fs::path(::testing::TempDir()) / ("cli_jobs_" + currentTestName() + ".out");
  {
    std::FILE* f = std::fopen(in.c_str(), "wb");
    EXPECT_TRUE(f != nullptr && std::fwrite(input.data(), 1, input.size(), f) == input.size());
    if (f) std::fclose(f);
  }
  const std::string cmd = (launcher.empty() ? "" : launcher + " ") + cli + " " +
                          compare::kWorkerCommand + " <" + in.string() + " >" + answers.string();
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "the worker ended with status " << status;
  std::string text = slurp(answers);
  std::map<int, int> codes;
  for (const auto& [index, code] : compare::takeResults(text)) codes[index] = code;
  std::vector<CliResult> out(arg_lines.size());
  for (size_t i = 0; i < arg_lines.size(); ++i) {
    const auto it = codes.find(static_cast<int>(i));
    EXPECT_TRUE(it != codes.end()) << "no answer for: " << arg_lines[i];
    if (it != codes.end()) out[i].exit_code = it->second;
    out[i].output = slurp(logs[i]);
  }
  return out;
}

}  // namespace tcmpc::testing
