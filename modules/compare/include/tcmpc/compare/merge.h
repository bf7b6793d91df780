// compare-merge: the shard folders of one sweep put together into one output folder.
#pragma once

#include <string>
#include <vector>

#include "tcmpc/compare/table.h"

namespace tcmpc::compare {

/// compare-merge: the union of shard folders' runs into `out`, then writeResults over the
/// whole sweep: the same bytes as the sweep run unsharded. Every folder must have the same
/// config hash (sweep.json) and jobs.csv, the same shard count, and every shard 1..n must
/// be there exactly once; all of it is checked before anything is written. `out`'s
/// previous sweep goes first (clearPreviousSweep), unless `out` is one of the shards.
/// @throws CompareConfigError naming the foreign, repeated or missing shard.
std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out);

}  // namespace tcmpc::compare
