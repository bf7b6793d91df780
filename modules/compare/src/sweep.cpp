#include "tcmpc/compare/sweep.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>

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

/// Starts one child writing into its run folder (stdout and stderr to log.txt there).
/// @return its pid, or nullopt when it could not be started.
std::optional<pid_t> spawnJob(const Job& j, const SweepOptions& o) {
  const fs::path dir = fs::path(o.out) / j.dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  std::vector<std::string> argv_s = {o.program};
  argv_s.insert(argv_s.end(), j.args.begin(), j.args.end());
  argv_s.insert(argv_s.end(), {"--out", dir.string()});
  // The marker first: a folder a child was started in is compare's, even if it fails.
  std::string marker = "tcmpc-ibvs compare run " + std::to_string(j.index) + " (jobs.csv):";
  for (const auto& a : argv_s) marker += " " + a;
  std::ofstream(dir / kRunMarker) << marker << "\n";
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  const std::string log = (dir / "log.txt").string();
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, o.program.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return std::nullopt;
  return pid;
}

/// The pool's bookkeeping: which child runs which job, and the codes so far.
struct Pool {
  const std::vector<Job>& jobs;
  const SweepOptions& o;
  std::map<int, int> codes{};
  std::map<pid_t, int> running{};  // pid -> job index
  int done{0}, failed{0};

  void finished(int index, int code) {
    codes[index] = code;
    failed += code != 0;
    ++done;
    if (o.progress) o.progress(done, static_cast<int>(jobs.size()), failed);
  }
  /// Waits for one child to end (blocking). @return false when there was none.
  bool reap() {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    if (pid <= 0) return false;
    const auto it = running.find(pid);
    if (it == running.end()) return true;  // not one of ours
    const int index = it->second;
    running.erase(it);
    finished(index, WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status));
    return true;
  }
};

}  // namespace

std::map<int, int> runSweep(const std::vector<Job>& jobs, const SweepOptions& o) {
  Pool pool{jobs, o};
  size_t next = 0;
  while (next < jobs.size() || !pool.running.empty()) {
    while (next < jobs.size() && static_cast<int>(pool.running.size()) < std::max(1, o.jobs) &&
           !(o.stop && *o.stop)) {
      const Job& j = jobs[next++];
      if (const auto pid = spawnJob(j, o))
        pool.running[*pid] = j.index;
      else
        pool.finished(j.index, 127);
    }
    if (pool.running.empty()) break;  // stopped
    pool.reap();
  }
  for (const Job& j : jobs)
    if (!pool.codes.count(j.index)) pool.codes[j.index] = -1;  // not run (interrupted)
  return pool.codes;
}

}  // namespace tcmpc::compare
