// End-to-end test helpers: run the built CLI as a user would and give each test its own
// folders (ctest runs the tests of one file in parallel processes).
#pragma once

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "tcmpc/testing/files.h"

namespace tcmpc::testing {

struct CliResult {
  int exit_code{-1};
  std::string output;  // stdout and stderr
};

/// "Suite_Test" of the running test, fit for a file name (a parameterised test's
/// "Prefix/Suite" and "Test/param" lose their slashes).
inline std::string currentTestName() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = std::string(info->test_suite_name()) + "_" + info->name();
  for (char& c : name)
    if (c == '/') c = '_';
  return name;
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

/// How to interrupt a run: once `wait_for` holds more than `min_bytes`, `sig` is sent at
/// each of `at_ms` (ms after that moment; the first is normally 0).
struct Interruption {
  std::filesystem::path wait_for;
  size_t min_bytes{0};
  int sig{SIGINT};
  std::vector<int> at_ms{0};
  bool children{false};  // send it to the process's children (compare's workers) instead
};

/// The pids of a process's children (Linux: /proc/PID/task/PID/children).
inline std::vector<pid_t> childrenOf(pid_t pid) {
  std::vector<pid_t> out;
  std::ifstream in("/proc/" + std::to_string(pid) + "/task/" + std::to_string(pid) + "/children");
  for (pid_t c = 0; in >> c;) out.push_back(c);
  return out;
}

/// Starts `cli args...` (no shell), interrupts it as `how` says and waits for its end.
/// Bounded: a run that never writes `wait_for` is killed after 120 s (exit_code -1).
/// A run that ends before the first signal is a test failure.
inline CliResult interruptCli(const std::string& cli, const std::vector<std::string>& args,
                              const Interruption& how) {
  const std::filesystem::path log =
      std::filesystem::path(::testing::TempDir()) / ("cli_output_" + currentTestName() + ".txt");
  std::vector<char*> argv{const_cast<char*>(cli.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* f = std::freopen(log.c_str(), "w", stdout);
    if (!f || dup2(fileno(stdout), STDERR_FILENO) < 0) _exit(127);
    execv(cli.c_str(), argv.data());
    _exit(127);
  }
  CliResult r;
  if (pid < 0) {
    ADD_FAILURE() << "fork failed";
    return r;
  }
  using Clock = std::chrono::steady_clock;
  const auto give_up = Clock::now() + std::chrono::seconds(120);
  int status = 0;
  bool ready = false;
  while (Clock::now() < give_up) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(how.wait_for, ec);
    if (!ec && size > how.min_bytes) {
      ready = true;
      break;
    }
    if (waitpid(pid, &status, WNOHANG) == pid) {
      ADD_FAILURE() << "the run ended before it was interrupted: " << slurp(log);
      r.output = slurp(log);
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!ready) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    ADD_FAILURE() << how.wait_for << " never grew past " << how.min_bytes << " bytes";
    r.output = slurp(log);
    return r;
  }
  const auto t0 = Clock::now();
  for (const int ms : how.at_ms) {
    std::this_thread::sleep_until(t0 + std::chrono::milliseconds(ms));
    if (how.children) {
      for (const pid_t c : childrenOf(pid)) kill(c, how.sig);
    } else {
      kill(pid, how.sig);  // after the end, the unreaped process ignores it
    }
  }
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1000 - WTERMSIG(status);
  r.output = slurp(log);
  return r;
}

/// A loopback UDP port nobody uses now (ctest runs tests in parallel processes).
inline int freeUdpPort() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

/// An empty folder of the running test: TempDir/<prefix>_<test>_<name> (removed first).
inline std::filesystem::path freshDir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::path(::testing::TempDir()) / (prefix + "_" + currentTestName() + "_" + name);
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace tcmpc::testing
