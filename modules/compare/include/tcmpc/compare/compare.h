// `tcmpc-ibvs compare` (docs/compare.md): a sweep of controller variants over scenarios
// and seeds, each run a `simulate` (or `replay`) child process in its own run folder,
// aggregated into the paper's Table 1 form (table.csv, table.md) with a per-run index
// (runs.csv). Sharding (--shard i/n, compare-merge) and --jobs never change the table: it
// depends only on the runs' summaries, which --no-timing makes exact.
//
// The pieces, in the order a sweep uses them:
//   config.h        the compare YAML (variants, scenarios, seeds), checked
//   sweep.h         the jobs, their shards, jobs.csv and the process pool
//   summary.h       what compare reads from a run's summary.json (one reader)
//   metric_table.h  every table column: source, decimals, direction, unit, meaning
//   table.h         runs.csv, table.csv and table.md from the run folders
//   gate.h          the regression gate (baseline table.csv + tolerances)
//   record.h        OUT/sweep.json: the sweep's hash, its shard, the run folders written
//   merge.h         compare-merge of shard folders
#pragma once

#include "tcmpc/compare/config.h"
#include "tcmpc/compare/gate.h"
#include "tcmpc/compare/merge.h"
#include "tcmpc/compare/metric_table.h"
#include "tcmpc/compare/record.h"
#include "tcmpc/compare/summary.h"
#include "tcmpc/compare/sweep.h"
#include "tcmpc/compare/table.h"
