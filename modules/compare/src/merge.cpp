#include "tcmpc/compare/merge.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>

#include "tcmpc/compare/record.h"
#include "text.h"

namespace tcmpc::compare {
namespace fs = std::filesystem;

namespace {

/// What compare-merge reads from one shard folder, all of it before anything is written.
struct Shard {
  std::string dir;
  SweepRecord record;
  std::string jobs_text;                           // jobs.csv, the same in every shard
  std::vector<std::pair<std::string, int>> runs;  // runs.csv: run folder, exit code
};

std::string shardName(const SweepRecord& r) {
  return std::to_string(r.shard_index) + "/" + std::to_string(r.shard_count);
}

/// The runs one shard folder's runs.csv lists with their exit codes.
std::vector<std::pair<std::string, int>> shardRuns(const std::string& d) {
  std::ifstream rin(fs::path(d) / "runs.csv");
  if (!rin) throw CompareConfigError(d + ": no runs.csv");
  std::vector<std::pair<std::string, int>> runs;
  std::string line;
  std::getline(rin, line);
  while (std::getline(rin, line)) {
    const auto f = detail::csvSplit(line);
    if (f.size() < 6) continue;
    try {
      runs.emplace_back(f[3], std::stoi(f[5]));
    } catch (const std::logic_error&) {
      throw CompareConfigError(d + ": runs.csv: exit code '" + f[5] + "' of " + f[3]);
    }
  }
  return runs;
}

Shard readShard(const std::string& d) {
  Shard s;
  s.dir = d;
  try {
    s.jobs_text = detail::readText(fs::path(d) / "jobs.csv");
  } catch (const std::runtime_error&) {
    throw CompareConfigError(d + ": no jobs.csv (not a compare output folder)");
  }
  const auto record = readSweepRecord(d);
  if (!record)
    throw CompareConfigError(d + ": no " + kSweepRecord +
                             " (not a compare output folder, or one from before compare "
                             "recorded its sweep: run that shard again)");
  s.record = *record;
  s.runs = shardRuns(d);
  return s;
}

/// The shards are of one sweep (config hash, jobs.csv), of one split (shard count), and
/// every shard of it is there exactly once.
/// @throws CompareConfigError naming the foreign, repeated or missing shard.
void checkShards(const std::vector<Shard>& shards) {
  const Shard& first = shards.front();
  std::map<int, const Shard*> by_index;
  for (const Shard& s : shards) {
    if (s.record.config_hash != first.record.config_hash || s.jobs_text != first.jobs_text)
      throw CompareConfigError(s.dir + ": a shard of another sweep (config hash " +
                               s.record.config_hash + ", " + first.dir + " has " +
                               first.record.config_hash + "): not shards of the same sweep");
    if (s.record.shard_count != first.record.shard_count)
      throw CompareConfigError(s.dir + ": shard " + shardName(s.record) + ", but " + first.dir +
                               " is shard " + shardName(first.record) +
                               ": not shards of one split");
    const auto [it, fresh] = by_index.emplace(s.record.shard_index, &s);
    if (!fresh)
      throw CompareConfigError(s.dir + ": shard " + shardName(s.record) + " again (also " +
                               it->second->dir + ")");
  }
  for (int i = 1; i <= first.record.shard_count; ++i)
    if (!by_index.count(i))
      throw CompareConfigError("compare-merge: shard " + std::to_string(i) + "/" +
                               std::to_string(first.record.shard_count) +
                               " is missing (give the folder of compare --shard " +
                               std::to_string(i) + "/" +
                               std::to_string(first.record.shard_count) + ")");
}

/// A run: its folder under OUT and the shard folder it comes from.
using Source = std::pair<std::string, std::string>;

/// The exit code of each job the shards ran, and where it is (by job index).
/// @throws CompareConfigError for a run that is unknown or in two shards.
std::map<int, int> takeRuns(const std::vector<Shard>& shards, const std::vector<Job>& jobs,
                            std::map<int, Source>& from) {
  std::map<std::string, int> index_of;
  for (const Job& j : jobs) index_of[j.dir] = j.index;
  std::map<int, int> codes;
  for (const Shard& s : shards)
    for (const auto& [dir, code] : s.runs) {
      const auto it = index_of.find(dir);
      if (it == index_of.end())
        throw CompareConfigError(s.dir + ": runs.csv names an unknown run " + dir);
      if (codes.count(it->second))
        throw CompareConfigError(s.dir + ": run " + dir + " is in two shards");
      codes[it->second] = code;
      from[it->second] = {dir, s.dir};
    }
  return codes;
}

bool sameFolder(const fs::path& a, const fs::path& b) {
  return fs::weakly_canonical(a) == fs::weakly_canonical(b);
}

/// Copies the runs into `out` after clearing room for them (clearPreviousSweep). When
/// `out` is one of the shard folders its own runs stay where they are and its record is
/// not a previous sweep to remove.
void copyRuns(const std::map<int, Source>& from, const std::string& out) {
  const auto is_out = [&](const std::string& d) { return sameFolder(d, out); };
  std::vector<std::string> arriving;
  bool out_is_shard = false;
  for (const auto& [index, source] : from) {
    out_is_shard = out_is_shard || is_out(source.second);
    if (!is_out(source.second)) arriving.push_back(source.first);
  }
  clearPreviousSweep(out, arriving, /*use_record=*/!out_is_shard);
  for (const auto& [index, source] : from) {
    const auto& [dir, d] = source;
    if (is_out(d)) continue;
    fs::create_directories((fs::path(out) / dir).parent_path());
    fs::copy(fs::path(d) / dir, fs::path(out) / dir, fs::copy_options::recursive);
  }
}

}  // namespace

std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out) {
  if (dirs.empty()) throw CompareConfigError("compare-merge: give the shard folders");
  std::vector<Shard> shards;
  for (const std::string& d : dirs) shards.push_back(readShard(d));
  checkShards(shards);
  const std::vector<Job> jobs = readJobs((fs::path(dirs.front()) / "jobs.csv").string());
  std::map<int, Source> from;
  const std::map<int, int> codes = takeRuns(shards, jobs, from);
  fs::create_directories(out);
  copyRuns(from, out);
  detail::writeFile(fs::path(out) / "jobs.csv", shards.front().jobs_text);
  const std::string cfg = (fs::path(dirs.front()) / "compare.yaml").string();
  if (fs::exists(cfg) && !sameFolder(dirs.front(), out))
    fs::copy_file(cfg, fs::path(out) / "compare.yaml", fs::copy_options::overwrite_existing);
  SweepRecord merged{shards.front().record.config_hash, 1, 1, {}};
  for (const auto& [index, source] : from) merged.runs.push_back(source.first);
  writeSweepRecord(out, merged);
  return writeResults(out, jobs, codes);
}

}  // namespace tcmpc::compare
