// The sweep's worker protocol: compare starts `tcmpc-ibvs compare-worker` processes and
// feeds each one job at a time over its stdin; the worker runs the job's command line in
// its own process (keeping the detector and the renderer's context across jobs,
// runner/resources.h) and answers on its stdout. A worker that dies loses only the job it
// was running.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace tcmpc::compare {

/// The subcommand a worker process is started with (hidden from --help).
inline constexpr const char* kWorkerCommand = "compare-worker";

/// One job for a worker: run `argv` (argv[0] the program) with stdout and stderr going to
/// `log`, and answer with `index`.
struct WorkerRequest {
  int index{0};
  std::string log;
  std::vector<std::string> argv;
};

/// Encodes a request: its fields NUL-terminated (index, log, the arguments), then an
/// empty field. @throws CompareConfigError for a field holding a NUL character.
std::string encodeRequest(const WorkerRequest& request);

/// Reads one request from fd (blocking). @return nullopt at end of input, the request
/// otherwise. @throws std::runtime_error for input that is not a request (and stops).
std::optional<WorkerRequest> readRequest(int fd);

/// A worker's answer, one line: "<index> <exit code>\n".
std::string encodeResult(int index, int code);

/// Parses the complete lines at the front of `buffer` (removing them) into (index, code)
/// pairs; an incomplete last line stays. @throws std::runtime_error for a malformed line.
std::vector<std::pair<int, int>> takeResults(std::string& buffer);

}  // namespace tcmpc::compare
