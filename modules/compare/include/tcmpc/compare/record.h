// What a compare leaves in its output folder about itself (OUT/sweep.json): which sweep
// (a hash of the effective config), which shard of it, and which run folders it wrote.
// compare-merge checks its shards with it; the next compare into the same OUT removes what
// it lists before its own first run, so that a folder never shows two sweeps' runs.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "tcmpc/compare/config.h"
#include "tcmpc/compare/sweep.h"

namespace tcmpc::compare {

/// OUT/sweep.json.
struct SweepRecord {
  std::string config_hash;        // configHash() of the sweep
  int shard_index{1};             // --shard i/n (an unsharded sweep is 1/1)
  int shard_count{1};
  std::vector<std::string> runs;  // run folders this compare wrote (relative to OUT)
};

/// The record's file name in OUT.
inline constexpr const char* kSweepRecord = "sweep.json";

/// A deterministic hash of the effective sweep: the compare config as read, the expanded
/// job list (what --repeats and --scenario made of it: names, seeds, folders, envelope
/// starts) and --timing. Paths the config resolves are not in it, so shards run from
/// different checkouts of the same config agree. "fnv1a64:" and 16 hex digits.
std::string configHash(const CompareConfig& cfg, const std::vector<Job>& all_jobs, bool timing);

/// Writes OUT/sweep.json (write-then-rename).
void writeSweepRecord(const std::string& out, const SweepRecord& record);

/// Reads OUT/sweep.json. @return nullopt when there is none.
/// @throws CompareConfigError when it is not such a record (a run folder of the wrong
/// form counts: see isRunDir).
std::optional<SweepRecord> readSweepRecord(const std::string& out);

/// Before a sweep's first run: makes room for `dirs` (the run folders about to be
/// written) in `out`. Removes every folder that `out`'s previous sweep.json lists (when
/// `use_record`) or that is in `dirs`, but only when it is a real folder with the run
/// marker compare writes (kRunMarker); then the scenario and variant folders left empty,
/// and, when there was a previous record, the PNGs in OUT/plots and plot_log.txt.
/// Nothing is removed when a check fails.
/// @return the listed folders left in place because they have no marker.
/// @throws CompareConfigError when a folder of `dirs` exists without the marker (it is
/// not compare's: it is left alone and the sweep does not start) or a path under `out`
/// that compare would write through is a symbolic link.
std::vector<std::string> clearPreviousSweep(const std::string& out,
                                            const std::vector<std::string>& dirs,
                                            bool use_record = true);

}  // namespace tcmpc::compare
