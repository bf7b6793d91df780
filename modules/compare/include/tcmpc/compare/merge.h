// compare-merge: the shard folders of one sweep put together into one output folder.
#pragma once

#include <string>
#include <vector>

#include "tcmpc/compare/table.h"

namespace tcmpc::compare {

/// compare-merge: the union of shard folders' runs into `out` (the jobs.csv of every
/// folder must be the same), then writeResults over the whole sweep: the same bytes as
/// the sweep run unsharded.
/// @throws CompareConfigError when the folders are not shards of one sweep.
std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out);

}  // namespace tcmpc::compare
