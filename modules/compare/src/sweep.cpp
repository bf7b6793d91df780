#include "tcmpc/compare/sweep.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>

#include "tcmpc/compare/worker.h"
#include "text.h"

extern char** environ;

namespace tcmpc::compare {
namespace fs = std::filesystem;
using detail::csvLine;
using detail::exact;

namespace {

/// An envelope's starts: drawn once per scenario (shared by every variant), in field order.
std::vector<EnvelopeStart> drawStarts(const Scenario& s, std::mt19937_64& rng) {
  std::vector<EnvelopeStart> starts;
  if (!s.envelope) return starts;
  const auto draw = [&](const double(&r)[2]) {
    return std::uniform_real_distribution<double>(r[0], r[1])(rng);
  };
  for (int k = 0; k < s.starts; ++k) {
    EnvelopeStart st;
    st.distance = draw(s.ranges.distance);
    st.lateral = draw(s.ranges.lateral);
    st.vertical = draw(s.ranges.vertical);
    st.yaw_deg = draw(s.ranges.yaw_deg);
    st.pixel_noise = draw(s.ranges.pixel_noise);
    st.dropout = draw(s.ranges.dropout);
    starts.push_back(st);
  }
  return starts;
}

/// The child's command line after the program name (without --out, which runSweep adds).
std::vector<std::string> jobArgs(const CompareConfig& cfg, const Scenario& s, const Variant& v,
                                 const Job& j, bool timing) {
  std::vector<std::string> a;
  if (s.replay.empty())
    a = {"simulate", "--camera-mode", cfg.camera_mode};
  else
    a = {"replay", "--input", s.replay};
  if (!s.config.empty()) a.insert(a.end(), {"--config", s.config});
  for (const auto& kv : s.sets) a.insert(a.end(), {"--set", kv});
  for (const auto& kv : v.sets) a.insert(a.end(), {"--set", kv});
  if (const auto& st = j.start) {
    a.insert(a.end(), {"--set",
                       "sim.start_offset=[" + exact(st->distance) + "," + exact(st->lateral) + "," +
                           exact(st->vertical) + "]",
                       "--set", "sim.start_yaw_deg=" + exact(st->yaw_deg), "--set",
                       "sim.pixel_noise=" + exact(st->pixel_noise), "--set",
                       "sim.loss.dropout_rate=" + exact(st->dropout)});
  }
  a.insert(a.end(), {"--controller", v.controller, v.kf ? "--kf" : "--no-kf"});
  if (s.replay.empty()) a.insert(a.end(), {"--seed", std::to_string(j.seed)});
  if (!timing) a.push_back("--no-timing");
  a.push_back("-q");
  return a;
}

}  // namespace

std::vector<Job> expand(const CompareConfig& cfg, bool timing) {
  std::vector<Job> jobs;
  std::mt19937_64 rng(cfg.envelope_seed);
  for (const Scenario& s : cfg.scenarios) {
    const std::vector<EnvelopeStart> starts = drawStarts(s, rng);
    // An envelope runs each start once, a replay once, a simulation once per seed.
    const int n =
        s.envelope ? s.starts : (s.replay.empty() ? static_cast<int>(cfg.seeds.size()) : 1);
    for (const Variant& v : cfg.variants) {
      for (int k = 0; k < n; ++k) {
        Job j;
        j.index = static_cast<int>(jobs.size());
        j.scenario = s.name;
        j.variant = v.name;
        j.seed = s.envelope ? k + 1 : (s.replay.empty() ? cfg.seeds[static_cast<size_t>(k)] : 0);
        j.dir = "runs/" + detail::slug(s.name) + "/" + detail::slug(v.name) + "/" +
                (s.envelope ? "start-" : "seed-") + std::to_string(j.seed);
        if (s.envelope) j.start = starts[static_cast<size_t>(k)];
        j.args = jobArgs(cfg, s, v, j, timing);
        jobs.push_back(j);
      }
    }
  }
  // Every job its own folder: two children writing one folder would mix their outputs.
  std::set<std::string> dirs;
  for (const Job& j : jobs)
    if (!dirs.insert(j.dir).second || !isRunDir(j.dir))
      throw CompareConfigError("compare: two runs or an unsafe name would write " + j.dir);
  return jobs;
}

namespace {

/// One name as slug() makes it: not empty, no path step, nothing but slug's characters.
bool plainComponent(const std::string& c) {
  return !c.empty() && c != "." && c != ".." && detail::slug(c) == c;
}

/// "seed-<n>" or "start-<n>", n a plain decimal number.
bool runLeaf(const std::string& c) {
  for (const char* prefix : {"seed-", "start-"}) {
    const std::string p = prefix;
    if (c.size() > p.size() && c.compare(0, p.size(), p) == 0 &&
        c.find_first_not_of("0123456789", p.size()) == std::string::npos)
      return true;
  }
  return false;
}

}  // namespace

bool isRunDir(const std::string& dir) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : dir) {
    if (c == '/') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts.size() == 4 && parts[0] == "runs" && plainComponent(parts[1]) &&
         plainComponent(parts[2]) && runLeaf(parts[3]);
}

std::pair<int, int> parseShard(const std::string& text) {
  int i = 0, n = 0;
  char slash = 0;
  std::istringstream is(text);
  if (!(is >> i >> slash >> n) || slash != '/' || !is.eof() || n < 1 || i < 1 || i > n)
    throw CompareConfigError("--shard " + text + ": expected i/n with 1 <= i <= n, e.g. 2/4");
  return {i, n};
}

std::vector<Job> shard(const std::vector<Job>& jobs, int i, int n) {
  std::vector<Job> out;
  for (const Job& j : jobs)
    if (j.index % n == i - 1) out.push_back(j);
  return out;
}

std::array<double, 6> startValues(const Job& j) {
  if (j.start) return j.start->values();
  std::array<double, 6> none;
  none.fill(std::numeric_limits<double>::quiet_NaN());
  return none;
}

void writeJobs(const std::string& path, const std::vector<Job>& jobs) {
  std::string s = csvLine({"index", "scenario", "variant", "envelope", "seed", "dir", "distance_m",
                           "lateral_m", "vertical_m", "yaw_deg", "pixel_noise_px", "dropout_rate"});
  for (const Job& j : jobs) {
    std::vector<std::string> f = {
        std::to_string(j.index), j.scenario, j.variant, j.start ? "1" : "0",
        std::to_string(j.seed),  j.dir};
    for (double v : startValues(j)) f.push_back(exact(v));
    s += csvLine(f);
  }
  detail::writeFile(path, s);
}

std::vector<Job> readJobs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CompareConfigError(path + ": missing (not a compare output folder)");
  std::string line;
  std::getline(in, line);
  std::vector<Job> jobs;
  std::set<std::string> dirs;
  while (std::getline(in, line)) {
    const auto f = detail::csvSplit(line);
    if (f.size() < 12) throw CompareConfigError(path + ": malformed line: " + line);
    Job j;
    try {
      j.index = std::stoi(f[0]);
      j.seed = std::stoi(f[4]);
      if (f[3] == "1")
        j.start = EnvelopeStart{std::stod(f[6]), std::stod(f[7]),  std::stod(f[8]),
                                std::stod(f[9]), std::stod(f[10]), std::stod(f[11])};
    } catch (const std::logic_error&) {  // stoi / stod: not a number, out of range
      throw CompareConfigError(path + ": malformed line: " + line);
    }
    j.scenario = f[1];
    j.variant = f[2];
    j.dir = f[5];
    // compare-merge copies into and removes OUT/<dir>: a folder of any other form could
    // reach outside OUT.
    if (!isRunDir(j.dir)) throw CompareConfigError(path + ": not a run folder: " + j.dir);
    if (!dirs.insert(j.dir).second)
      throw CompareConfigError(path + ": run folder named twice: " + j.dir);
    jobs.push_back(j);
  }
  return jobs;
}

namespace {

/// Writes the marker into the job's run folder (created): a folder a run was started in is
/// compare's, even if the run fails. @return the run's command line (argv[0] the program).
std::vector<std::string> prepareJob(const Job& j, const SweepOptions& o) {
  const fs::path dir = fs::path(o.out) / j.dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  std::vector<std::string> argv = {o.program};
  argv.insert(argv.end(), j.args.begin(), j.args.end());
  argv.insert(argv.end(), {"--out", dir.string()});
  std::string marker = "tcmpc-ibvs compare run " + std::to_string(j.index) + " (jobs.csv):";
  for (const auto& a : argv) marker += " " + a;
  std::ofstream(dir / kRunMarker) << marker << "\n";
  return argv;
}

/// One worker process: its pid, the pipe ends to its stdin and from its stdout, the job it
/// runs (-1: idle) and what it has answered of a line so far.
struct Worker {
  pid_t pid{-1};
  int to{-1}, from{-1};
  int job{-1};
  std::string answer{};
};

/// Starts `program compare-worker` with pipes on its stdin and stdout (stderr shared).
/// SIGPIPE is back at its default in the worker (the sweep ignores it). @return nullopt
/// when it could not be started.
std::optional<Worker> startWorker(const std::string& program) {
  int in[2], out[2];
  if (::pipe2(in, O_CLOEXEC) != 0) return std::nullopt;
  if (::pipe2(out, O_CLOEXEC) != 0) {
    ::close(in[0]);
    ::close(in[1]);
    return std::nullopt;
  }
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, in[0], 0);
  posix_spawn_file_actions_adddup2(&fa, out[1], 1);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t dflt;
  sigemptyset(&dflt);
  sigaddset(&dflt, SIGPIPE);
  posix_spawnattr_setsigdefault(&attr, &dflt);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
  std::string cmd = kWorkerCommand, prog = program;
  char* argv[] = {prog.data(), cmd.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, program.c_str(), &fa, &attr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&attr);
  ::close(in[0]);
  ::close(out[1]);
  if (rc != 0) {
    ::close(in[1]);
    ::close(out[0]);
    return std::nullopt;
  }
  Worker w;
  w.pid = pid;
  w.to = in[1];
  w.from = out[0];
  return w;
}

/// Writes all of `bytes` to fd. @return false when the reader is gone.
bool writeAll(int fd, const std::string& bytes) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<size_t>(n);
  }
  return true;
}

/// The exit code of a process that ended: its status, or 128 + the signal that ended it.
int endCode(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return 127;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// The pool: up to o.jobs workers, each fed one job at a time; a worker that dies is
/// replaced while jobs remain and its job counts failed with the worker's end code.
class Pool {
 public:
  Pool(const std::vector<Job>& jobs, const SweepOptions& o) : jobs_(jobs), o_(o) {}
  ~Pool() {
    for (Worker& w : workers_)
      if (w.pid > 0) release(w);
  }

  std::map<int, int> run() {
    while (true) {
      const bool stopping = o_.stop && *o_.stop;
      if (stopping) forwardStop();
      if (!stopping) feed();
      if (busy() == 0) break;
      wait();
    }
    for (const Job& j : jobs_)
      if (!codes_.count(j.index)) codes_[j.index] = -1;  // not run (interrupted)
    return codes_;
  }

 private:
  int busy() const {
    int n = 0;
    for (const Worker& w : workers_) n += w.job >= 0;
    return n;
  }
  void finished(int index, int code) {
    codes_[index] = code;
    failed_ += code != 0;
    ++done_;
    if (o_.progress) o_.progress(done_, static_cast<int>(jobs_.size()), failed_);
  }
  /// Hands the next jobs to idle workers, starting workers up to o.jobs.
  void feed() {
    const size_t limit = static_cast<size_t>(std::max(1, o_.jobs));
    while (next_ < jobs_.size()) {
      Worker* idle = nullptr;
      for (Worker& w : workers_)
        if (w.job < 0) idle = &w;
      if (!idle && workers_.size() < limit) {
        if (const auto w = startWorker(o_.program)) {
          workers_.push_back(*w);
          idle = &workers_.back();
        } else if (workers_.empty()) {
          finished(jobs_[next_++].index, 127);  // no worker can start: every job fails
          continue;
        }
      }
      if (!idle) return;
      const Job& j = jobs_[next_++];
      const WorkerRequest r{j.index, (fs::path(o_.out) / j.dir / "log.txt").string(),
                            prepareJob(j, o_)};
      idle->job = j.index;
      if (!writeAll(idle->to, encodeRequest(r))) {
        died(*idle);
        dropDead();
      }
    }
  }
  /// Waits (at most 0.2 s, so that a stop is seen) for answers and reads them.
  void wait() {
    std::vector<pollfd> fds;
    for (const Worker& w : workers_)
      if (w.job >= 0) fds.push_back({w.from, POLLIN, 0});
    if (::poll(fds.data(), fds.size(), 200) <= 0) return;  // timeout, or a signal
    for (const pollfd& p : fds) {
      if (!(p.revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const auto it = std::find_if(workers_.begin(), workers_.end(),
                                   [&](const Worker& w) { return w.from == p.fd; });
      char buf[256];
      const ssize_t n = ::read(p.fd, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        died(*it);
        continue;
      }
      it->answer.append(buf, static_cast<size_t>(n));
      for (const auto& [index, code] : takeResults(it->answer)) {
        if (index == it->job) it->job = -1;
        finished(index, code);
      }
    }
    dropDead();
  }
  void dropDead() {
    workers_.erase(std::remove_if(workers_.begin(), workers_.end(),
                                  [](const Worker& w) { return w.pid < 0; }),
                   workers_.end());
  }
  /// A worker's output ended: it is gone, and so is the job it was running.
  void died(Worker& w) {
    const int job = w.job;
    const int code = release(w);
    if (job >= 0) finished(job, code == 0 ? 70 : code);  // ended without answering: a bug
  }
  /// Ctrl-C reaches the workers from the terminal; a signal sent to compare alone is passed
  /// on, so that every run ends after its current frame.
  void forwardStop() {
    if (stop_forwarded_) return;
    stop_forwarded_ = true;
    for (const Worker& w : workers_)
      if (w.pid > 0) ::kill(w.pid, SIGINT);
  }
  /// Closes a worker's pipes (an idle one exits at the end of its input), reaps it and
  /// marks it gone (pid -1). @return its end code.
  static int release(Worker& w) {
    ::close(w.to);
    ::close(w.from);
    const int code = endCode(w.pid);
    w = Worker{};
    return code;
  }

  const std::vector<Job>& jobs_;
  const SweepOptions& o_;
  std::vector<Worker> workers_{};
  std::map<int, int> codes_{};
  size_t next_{0};
  int done_{0}, failed_{0};
  bool stop_forwarded_{false};
};

}  // namespace

std::map<int, int> runSweep(const std::vector<Job>& jobs, const SweepOptions& o) {
  // A worker that dies while its request is written must not end compare with SIGPIPE.
  struct sigaction ignore {}, previous{};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  ::sigaction(SIGPIPE, &ignore, &previous);
  std::map<int, int> codes;
  {
    Pool pool(jobs, o);
    codes = pool.run();
  }
  ::sigaction(SIGPIPE, &previous, nullptr);
  return codes;
}

}  // namespace tcmpc::compare
