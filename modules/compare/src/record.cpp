#include "tcmpc/compare/record.h"

#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "text.h"

namespace tcmpc::compare {
namespace fs = std::filesystem;

namespace {

/// FNV-1a, 64 bits: stable across compilers and machines (std::hash is not).
struct Fnv1a64 {
  uint64_t h{14695981039346656037ull};
  /// Adds the bytes of s and a NUL, so that ("ab", "c") and ("a", "bc") differ.
  void add(const std::string& s) {
    for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
    h = (h ^ 0u) * 1099511628211ull;
  }
};

}  // namespace

std::string configHash(const CompareConfig& cfg, const std::vector<Job>& all_jobs, bool timing) {
  Fnv1a64 f;
  f.add(cfg.text);
  f.add(timing ? "timing" : "no-timing");
  for (const Job& j : all_jobs) {
    f.add(std::to_string(j.index));
    f.add(j.scenario);
    f.add(j.variant);
    f.add(std::to_string(j.seed));
    f.add(j.dir);
    for (double v : startValues(j)) f.add(detail::exact(v));
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016" PRIx64, f.h);
  return std::string("fnv1a64:") + hex;
}

void writeSweepRecord(const std::string& out, const SweepRecord& r) {
  const nlohmann::json j = {{"written_by", "tcmpc-ibvs compare"},
                            {"config_hash", r.config_hash},
                            {"shard", {{"index", r.shard_index}, {"count", r.shard_count}}},
                            {"runs", r.runs}};
  detail::writeFile(fs::path(out) / kSweepRecord, j.dump(2) + "\n");
}

std::optional<SweepRecord> readSweepRecord(const std::string& out) {
  const fs::path p = fs::path(out) / kSweepRecord;
  if (!fs::exists(p)) return std::nullopt;
  const auto bad = [&](const std::string& why) {
    return CompareConfigError(p.string() + ": " + why + " (not a record written by compare)");
  };
  std::string text;
  try {
    text = detail::readText(p);
  } catch (const std::runtime_error&) {
    throw bad("cannot read");
  }
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  SweepRecord r;
  try {
    r.config_hash = j.at("config_hash").get<std::string>();
    r.shard_index = j.at("shard").at("index").get<int>();
    r.shard_count = j.at("shard").at("count").get<int>();
    r.runs = j.at("runs").get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception&) {
    throw bad("needs config_hash, shard.index, shard.count and runs");
  }
  if (r.shard_count < 1 || r.shard_index < 1 || r.shard_index > r.shard_count)
    throw bad("shard " + std::to_string(r.shard_index) + "/" + std::to_string(r.shard_count));
  for (const std::string& d : r.runs)
    if (!isRunDir(d)) throw bad("not a run folder: " + d);
  return r;
}

namespace {

/// @throws CompareConfigError when a path from `out` down to `dir` is a symbolic link:
/// removing or writing through it would reach outside `out`.
void checkNoLink(const fs::path& out, const std::string& dir) {
  fs::path p = out;
  for (const auto& part : fs::path(dir)) {
    p /= part;
    if (fs::is_symlink(fs::symlink_status(p)))
      throw CompareConfigError(p.string() + ": a symbolic link; compare writes and removes " +
                               "only real folders under --out");
  }
}

bool isCompareRun(const fs::path& p) {
  return fs::is_directory(fs::symlink_status(p)) &&
         fs::is_regular_file(fs::symlink_status(p / kRunMarker));
}

/// The PNGs plot.py wrote into OUT/plots and its log (their names change with the
/// variants and scenarios, so the next sweep's plots would not replace them all).
void removePlots(const fs::path& out) {
  const fs::path plots = out / "plots";
  std::error_code ec;
  if (fs::is_directory(fs::symlink_status(plots))) {
    for (const auto& e : fs::directory_iterator(plots, ec))
      if (e.path().extension() == ".png" && fs::is_regular_file(e.symlink_status()))
        fs::remove(e.path(), ec);
    fs::remove(plots, ec);  // only when empty
  }
  if (fs::is_regular_file(fs::symlink_status(out / "plot_log.txt")))
    fs::remove(out / "plot_log.txt", ec);
}

}  // namespace

std::vector<std::string> clearPreviousSweep(const std::string& out,
                                            const std::vector<std::string>& dirs,
                                            bool use_record) {
  const fs::path o(out);
  const std::optional<SweepRecord> prev = use_record ? readSweepRecord(out) : std::nullopt;
  std::set<std::string> candidates(dirs.begin(), dirs.end());
  if (prev) candidates.insert(prev->runs.begin(), prev->runs.end());
  // Every check first: a refused sweep removes nothing.
  const std::set<std::string> needed(dirs.begin(), dirs.end());
  std::vector<std::string> remove, left;
  for (const std::string& d : candidates) {
    checkNoLink(o, d);
    if (!fs::exists(fs::symlink_status(o / d))) continue;
    if (isCompareRun(o / d))
      remove.push_back(d);
    else if (needed.count(d))
      throw CompareConfigError((o / d).string() + ": exists but has no " + kRunMarker +
                               " (not a run folder compare wrote); remove it or choose " +
                               "another --out");
    else
      left.push_back(d);
  }
  std::error_code ec;
  for (const std::string& d : remove) {
    fs::remove_all(o / d);
    // The variant's and the scenario's folders, when that was their last run.
    fs::remove(o / fs::path(d).parent_path(), ec);
    fs::remove(o / fs::path(d).parent_path().parent_path(), ec);
  }
  if (prev) removePlots(o);
  return left;
}

}  // namespace tcmpc::compare
