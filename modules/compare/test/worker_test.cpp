// The worker protocol between compare and its compare-worker processes, byte by byte,
// and the pool against stand-in workers (small shell scripts) instead of real runs.
#include "tcmpc/compare/worker.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "tcmpc/compare/compare.h"

namespace tcmpc::compare {
namespace {

namespace fs = std::filesystem;
using Results = std::vector<std::pair<int, int>>;

/// A read end from which `bytes` come, then the end of input.
int pipeOf(const std::string& bytes) {
  int p[2];
  if (::pipe(p) != 0) throw std::runtime_error("pipe");
  // Small enough for the pipe's buffer: the write does not block.
  if (::write(p[1], bytes.data(), bytes.size()) != static_cast<ssize_t>(bytes.size()))
    throw std::runtime_error("write");
  ::close(p[1]);
  return p[0];
}

/// readRequest on `bytes`, the descriptor closed afterwards.
std::optional<WorkerRequest> readFrom(const std::string& bytes) {
  const int fd = pipeOf(bytes);
  try {
    std::optional<WorkerRequest> r = readRequest(fd);
    ::close(fd);
    return r;
  } catch (...) {
    ::close(fd);
    throw;
  }
}

std::string bytes(const char* s, size_t n) { return std::string(s, n); }

TEST(WorkerProtocol, ARequestReadsBackAsEncodedAndTheInputsEndAfterItIsNullopt) {
  const WorkerRequest a{7, "/out/runs/a/b/seed-1/log.txt", {"/bin/tcmpc-ibvs", "simulate", "-q"}};
  const WorkerRequest b{8, "log2.txt", {"prog", "with space", "--set", "x=[1,2]"}};
  const int fd = pipeOf(encodeRequest(a) + encodeRequest(b));
  const std::optional<WorkerRequest> ra = readRequest(fd);
  const std::optional<WorkerRequest> rb = readRequest(fd);
  const std::optional<WorkerRequest> end = readRequest(fd);
  ::close(fd);
  ASSERT_TRUE(ra && rb);
  EXPECT_EQ(ra->index, 7);
  EXPECT_EQ(ra->log, a.log);
  EXPECT_EQ(ra->argv, a.argv);
  EXPECT_EQ(rb->index, 8);
  EXPECT_EQ(rb->log, b.log);
  EXPECT_EQ(rb->argv, b.argv);
  EXPECT_FALSE(end.has_value());
}

TEST(WorkerProtocol, ARequestIsItsFieldsNulTerminatedThenAnEmptyField) {
  EXPECT_EQ(encodeRequest({3, "l", {"p", "a"}}), bytes("3\0l\0p\0a\0\0", 9));
}

TEST(WorkerProtocol, EncodingRefusesAnArgumentHoldingANulOrAnEmptyArgument) {
  EXPECT_THROW(encodeRequest({1, "log", {"prog", bytes("a\0b", 3)}}), CompareConfigError);
  EXPECT_THROW(encodeRequest({1, bytes("lo\0g", 4), {"prog"}}), CompareConfigError);
  // An empty argument would read back as the end of the request.
  EXPECT_THROW(encodeRequest({1, "log", {"prog", ""}}), CompareConfigError);
}

TEST(WorkerProtocol, InputEndingBeforeTheTerminatingEmptyFieldIsRefused) {
  EXPECT_THROW(readFrom(bytes("3\0log\0prog\0", 11)), std::runtime_error);
  EXPECT_THROW(readFrom(bytes("3\0log\0pro", 9)), std::runtime_error);
}

TEST(WorkerProtocol, ARequestWithoutAnIndexLogAndCommandIsRefused) {
  EXPECT_THROW(readFrom(bytes("3\0log\0\0", 7)), std::runtime_error);
}

TEST(WorkerProtocol, AnIndexWithTrailingCharactersIsRefused) {
  EXPECT_THROW(readFrom(bytes("3x\0log\0prog\0\0", 13)), std::runtime_error);
  EXPECT_THROW(readFrom(bytes("x\0log\0prog\0\0", 12)), std::runtime_error);
}

TEST(WorkerResults, CompleteLinesAreTakenAndRemovedAndAnIncompleteLastLineStays) {
  std::string buffer = encodeResult(4, 0) + encodeResult(5, 130) + "6 1";
  EXPECT_EQ(takeResults(buffer), (Results{{4, 0}, {5, 130}}));
  EXPECT_EQ(buffer, "6 1");
  buffer += "37\n";
  EXPECT_EQ(takeResults(buffer), (Results{{6, 137}}));
  EXPECT_EQ(buffer, "");
  EXPECT_TRUE(takeResults(buffer).empty());
}

TEST(WorkerResults, ALineThatIsNotIndexSpaceCodeIsRefused) {
  for (const char* line : {"4\n", "4 0x\n", "x 0\n", "4  \n", "\n"}) {
    std::string buffer = line;
    EXPECT_THROW(takeResults(buffer), std::runtime_error) << line;
  }
}

// --- the pool, with stand-in workers -------------------------------------------------

/// An executable shell script at `path`.
std::string script(const fs::path& path, const std::string& body) {
  std::ofstream(path) << "#!/bin/bash\n" << body;
  fs::permissions(path, fs::perms::owner_all);
  return path.string();
}

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("tcmpc_worker_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<Job> someJobs(int n) {
  std::vector<Job> jobs;
  for (int i = 0; i < n; ++i) {
    Job j;
    j.index = i;
    j.scenario = "s";
    j.variant = "v";
    j.seed = i + 1;
    j.dir = "runs/s/v/seed-" + std::to_string(i + 1);
    j.args = {"simulate", "--seed", std::to_string(i + 1)};
    jobs.push_back(j);
  }
  return jobs;
}

// A worker that answers each request with its index and, as the run's exit code, the
// number of arguments after the program: every job gets the code its worker answered.
TEST(WorkerPool, EachJobGetsTheCodeItsWorkerAnswered) {
  const fs::path d = freshDir("answers");
  SweepOptions o;
  o.out = (d / "out").string();
  o.jobs = 2;
  o.program = script(d / "worker.sh", R"sh(
while IFS= read -r -d '' index; do
  IFS= read -r -d '' log
  n=-1
  while IFS= read -r -d '' a && [ -n "$a" ]; do n=$((n + 1)); done
  echo "$index $((n + index))"
done
)sh");
  std::vector<Job> jobs = someJobs(5);
  const std::map<int, int> codes = runSweep(jobs, o);
  // After the program: simulate --seed N and the --out DIR the pool adds, 5 arguments.
  const std::map<int, int> expected = {{0, 5}, {1, 6}, {2, 7}, {3, 8}, {4, 9}};
  EXPECT_EQ(codes, expected);
}

// A worker that exits without answering has lost its job to a bug (70), even when it
// exits 0; the next job gets a new worker.
TEST(WorkerPool, AWorkerEndingWithoutAnAnswerFailsItsJobWith70AndIsReplaced) {
  const fs::path d = freshDir("silent");
  SweepOptions o;
  o.out = (d / "out").string();
  o.jobs = 1;
  o.program = script(d / "worker.sh", "IFS= read -r -d '' index\nexit 0\n");
  const std::map<int, int> codes = runSweep(someJobs(3), o);
  const std::map<int, int> expected = {{0, 70}, {1, 70}, {2, 70}};
  EXPECT_EQ(codes, expected);
}

}  // namespace
}  // namespace tcmpc::compare
