#include "tcmpc/compare/merge.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>

#include "text.h"

namespace tcmpc::compare {
namespace fs = std::filesystem;

namespace {

/// Copies the runs that one shard folder's runs.csv lists into `out` and records their
/// exit codes. @throws CompareConfigError for a run that is unknown or in two shards.
void takeShardRuns(const std::string& d, const std::vector<Job>& jobs, const std::string& out,
                   std::map<int, int>& codes) {
  std::ifstream rin(fs::path(d) / "runs.csv");
  if (!rin) throw CompareConfigError(d + ": no runs.csv");
  std::string line;
  std::getline(rin, line);
  while (std::getline(rin, line)) {
    const auto f = detail::csvSplit(line);
    if (f.size() < 6) continue;
    const auto it =
        std::find_if(jobs.begin(), jobs.end(), [&](const Job& j) { return j.dir == f[3]; });
    if (it == jobs.end()) throw CompareConfigError(d + ": runs.csv names an unknown run " + f[3]);
    if (codes.count(it->index)) throw CompareConfigError(d + ": run " + f[3] + " is in two shards");
    try {
      codes[it->index] = std::stoi(f[5]);
    } catch (const std::logic_error&) {
      throw CompareConfigError(d + ": runs.csv: exit code '" + f[5] + "' of " + f[3]);
    }
    const fs::path from = fs::path(d) / it->dir, to = fs::path(out) / it->dir;
    if (fs::weakly_canonical(from) != fs::weakly_canonical(to)) {
      fs::create_directories(to.parent_path());
      fs::remove_all(to);
      fs::copy(from, to, fs::copy_options::recursive);
    }
  }
}

}  // namespace

std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out) {
  if (dirs.empty()) throw CompareConfigError("compare-merge: give the shard folders");
  std::string jobs_text;
  std::vector<Job> jobs;
  std::map<int, int> codes;
  for (const std::string& d : dirs) {
    const fs::path jp = fs::path(d) / "jobs.csv";
    std::string text;
    try {
      text = detail::readText(jp);
    } catch (const std::runtime_error&) {
      throw CompareConfigError(d + ": no jobs.csv (not a compare output folder)");
    }
    if (jobs_text.empty()) {
      jobs_text = text;
      jobs = readJobs(jp.string());
    } else if (text != jobs_text) {
      throw CompareConfigError(d + ": its jobs.csv differs from " + dirs.front() +
                               "'s: not shards of the same sweep");
    }
    takeShardRuns(d, jobs, out, codes);
  }
  fs::create_directories(out);
  detail::writeFile(fs::path(out) / "jobs.csv", jobs_text);
  const std::string cfg = (fs::path(dirs.front()) / "compare.yaml").string();
  if (fs::exists(cfg) &&
      fs::weakly_canonical(cfg) != fs::weakly_canonical(fs::path(out) / "compare.yaml"))
    fs::copy_file(cfg, fs::path(out) / "compare.yaml", fs::copy_options::overwrite_existing);
  return writeResults(out, jobs, codes);
}

}  // namespace tcmpc::compare
