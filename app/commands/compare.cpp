// tcmpc-ibvs compare and compare-merge: sweeps of simulate (or replay) child processes,
// their table and the regression gate.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <utility>

#include "../cli.h"
#include "../commands.h"
#include "../printers.h"
#include "tcmpc/common/error.h"
#include "tcmpc/compare/compare.h"
#include "tcmpc/compare/worker.h"
#include "tcmpc/config/config.h"
#include "tcmpc/runner/run_folder.h"
#include "tcmpc/runner/stop.h"

namespace tcmpc::cli {

namespace {

using common::ErrorKind;
using common::Exit;
namespace cmp = tcmpc::compare;

struct CompareArgs {
  std::string config_file;
  int repeats{0};
  int jobs{0};
  std::string shard;
  std::string baseline;
  std::string tolerance;
  std::string out{"runs/compare"};
  bool timing{false};
  bool no_plots{false};
  bool check{false};
  bool quiet{false};
  std::vector<std::string> merge_dirs;
  std::vector<std::string> scenarios;
};

/// This executable (the sweep runs it for each run); argv[0] when /proc has no link.
std::string selfPath(const std::string& argv0) {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? argv0 : p.string();
}

/// Plots with scripts/plot.py (python3-matplotlib); a missing plotter is a warning.
void plotCompare(const std::string& out, bool quiet) {
  const std::string script = std::string(TCMPC_SCRIPTS_DIR) + "/plot.py";
  if (!std::filesystem::exists(script)) {
    std::cerr << "warning: no plots: " << script << " not found\n";
    return;
  }
  // Run directly: its #! is Debian's /usr/bin/python3, which has python3-matplotlib (a
  // python3 earlier on PATH may not).
  const std::string cmd = "'" + script + "' compare '" + out + "' >'" + out + "/plot_log.txt' 2>&1";
  if (std::system(cmd.c_str()) != 0)
    std::cerr << "warning: plotting failed (" << out << "/plot_log.txt)\n";
  else if (!quiet)
    std::cout << "  plots in " << out << "/plots/\n";
}

/// The regression gate's inputs, read before any run so that a bad file fails at once.
struct Gate {
  std::optional<cmp::Baseline> baseline;
  std::map<std::string, cmp::Tolerance> tolerances;
};
Gate loadGate(const CompareArgs& a) {
  Gate g;
  if (a.baseline.empty()) return g;
  g.baseline = cmp::loadBaseline(a.baseline);
  g.tolerances = cmp::loadTolerances(a.tolerance);
  return g;
}

/// The regression gate over a finished table. @return the exit code.
int gate(const std::vector<cmp::Row>& rows, const CompareArgs& a, const Gate& g) {
  if (!g.baseline) return common::exitCode(Exit::kOk);
  const auto problems = cmp::regressions(rows, *g.baseline, g.tolerances);
  for (const auto& p : problems) std::cerr << "regression: " << p << "\n";
  if (!problems.empty()) return common::exitCode(Exit::kRegression);
  if (!a.quiet) std::cout << "  no regression against " << a.baseline << "\n";
  return common::exitCode(Exit::kOk);
}

/// --scenario: only these scenarios of the config, in the config's order.
void selectScenarios(cmp::CompareConfig& cfg, const CompareArgs& a) {
  if (a.scenarios.empty()) return;
  for (const auto& name : a.scenarios) {
    const auto it = std::find_if(cfg.scenarios.begin(), cfg.scenarios.end(),
                                 [&](const cmp::Scenario& s) { return s.name == name; });
    if (it == cfg.scenarios.end())
      throw common::Error(ErrorKind::kUsage, "--scenario " + name + ": not in " + a.config_file);
  }
  std::vector<cmp::Scenario> keep;
  for (const auto& s : cfg.scenarios)
    if (std::find(a.scenarios.begin(), a.scenarios.end(), s.name) != a.scenarios.end())
      keep.push_back(s);
  cfg.scenarios = keep;
}

/// Every (scenario, variant) must make a valid configuration before anything runs.
/// @throws config::ConfigError whose messages name the variant and the scenario.
void checkEveryVariant(const cmp::CompareConfig& cfg) {
  for (const auto& s : cfg.scenarios)
    for (const auto& v : cfg.variants) {
      std::vector<std::string> sets = s.sets;
      sets.insert(sets.end(), v.sets.begin(), v.sets.end());
      sets.push_back("control.controller=" + v.controller);
      try {
        (void)config::loadConfig(s.config, sets);
      } catch (const config::ConfigError& e) {
        std::vector<std::string> named;
        for (const auto& m : e.messages())
          named.push_back("variant " + v.name + " on " + s.name + ": " + m);
        throw config::ConfigError(named);
      }
    }
}

/// The sweep's options: this program, --jobs, Ctrl-C and progress on a terminal.
cmp::SweepOptions sweepOptions(const CompareArgs& a, const std::string& program,
                               std::chrono::steady_clock::time_point t0) {
  cmp::SweepOptions o;
  o.program = program;
  o.out = a.out;
  o.jobs =
      a.jobs > 0 ? a.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  o.stop = &runner::installStopHandlers();
  if (!a.quiet && isatty(fileno(stderr))) {
    o.progress = [t0](int done, int total, int failed) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double eta = done > 0 ? el / done * (total - done) : 0.0;
      std::fprintf(stderr, "\r\033[K  compare: %d/%d runs (%d failed), %.0f s elapsed, ETA %.0f s",
                   done, total, failed, el, eta);
    };
  }
  return o;
}

/// What a finished sweep prints: the counts and table.md on stdout, each failed run on stderr.
void reportSweep(const CompareArgs& a, const std::vector<cmp::Job>& all,
                 const std::vector<cmp::Job>& mine, const std::map<int, int>& codes, int jobs,
                 double elapsed_s) {
  int failed = 0, not_run = 0;
  for (const auto& [i, c] : codes) {
    failed += c != 0 && c != -1;
    not_run += c == -1;
  }
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs compare: " << codes.size() << " runs";
    if (!a.shard.empty()) std::cout << " (shard " << a.shard << " of " << all.size() << ")";
    std::cout << " in " << fmt(elapsed_s, "%.1f") << " s with " << jobs << " workers, " << failed
              << " failed";
    if (not_run > 0) std::cout << ", " << not_run << " not run (interrupted)";
    std::cout << "\n  wrote " << a.out
              << "/{table.md,table.csv,runs.csv,jobs.csv,compare.yaml,runs/}\n";
    std::ifstream md(std::filesystem::path(a.out) / "table.md");
    std::cout << md.rdbuf();
  }
  for (const auto& j : mine)
    if (codes.at(j.index) != 0 && codes.at(j.index) != -1)
      std::cerr << "failed: " << j.dir << " (exit " << codes.at(j.index) << "; see " << a.out << "/"
                << j.dir << "/log.txt)\n";
}

/// Before the first run: what a previous compare left in --out goes (record.h,
/// clearPreviousSweep: only run folders with compare's marker), then this sweep's
/// compare.yaml, jobs.csv and sweep.json, which lists the folders it is about to write.
void prepareOut(const CompareArgs& a, const cmp::CompareConfig& cfg,
                const std::vector<cmp::Job>& all, const std::vector<cmp::Job>& mine,
                std::pair<int, int> shard) {
  std::filesystem::create_directories(a.out);
  cmp::SweepRecord record{cmp::configHash(cfg, all, a.timing), shard.first, shard.second, {}};
  for (const auto& j : mine) record.runs.push_back(j.dir);
  for (const auto& d : cmp::clearPreviousSweep(a.out, record.runs))
    std::cerr << "warning: left " << a.out << "/" << d << " of the previous sweep (no "
              << cmp::kRunMarker << ")\n";
  {
    std::ofstream f(std::filesystem::path(a.out) / "compare.yaml", std::ios::binary);
    f << cfg.text;
  }
  cmp::writeJobs((std::filesystem::path(a.out) / "jobs.csv").string(), all);
  cmp::writeSweepRecord(a.out, record);
}

int runCompareCommand(const CompareArgs& a, const std::string& program) {
  // Inputs are never outputs: compare writes table.csv and compare.yaml into --out.
  runner::checkNotAnInput(a.out, {a.config_file, a.baseline, a.tolerance}, "--out");
  cmp::CompareConfig cfg = cmp::loadCompareConfig(a.config_file, a.repeats);
  const Gate g = loadGate(a);
  selectScenarios(cfg, a);
  checkEveryVariant(cfg);
  const std::vector<cmp::Job> all = cmp::expand(cfg, a.timing);
  const std::pair<int, int> shard = a.shard.empty() ? std::pair{1, 1} : cmp::parseShard(a.shard);
  const std::vector<cmp::Job> mine = cmp::shard(all, shard.first, shard.second);
  // Everything up to here is the up-front check; --check stops before --out is touched.
  if (a.check) {
    if (!a.quiet)
      std::cout << "tcmpc-ibvs compare: " << a.config_file << ": " << cfg.variants.size()
                << " variants x " << cfg.scenarios.size() << " scenarios, " << mine.size()
                << " runs, every configuration valid (nothing run)\n";
    return common::exitCode(Exit::kOk);
  }
  prepareOut(a, cfg, all, mine, shard);
  const auto t0 = std::chrono::steady_clock::now();
  const cmp::SweepOptions o = sweepOptions(a, program, t0);
  const std::map<int, int> codes = cmp::runSweep(mine, o);
  if (o.progress) std::fprintf(stderr, "\r\033[K");
  const auto rows = cmp::writeResults(a.out, all, codes);
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  reportSweep(a, all, mine, codes, o.jobs, el);
  if (o.stop->load()) {
    std::cerr << "interrupted: wrote the table of the runs that finished\n";
    return common::exitCode(Exit::kInterrupted);
  }
  if (!a.no_plots && a.shard.empty()) plotCompare(a.out, a.quiet);
  return gate(rows, a, g);
}

int runMergeCommand(const CompareArgs& a) {
  runner::checkNotAnInput(a.out, {a.baseline, a.tolerance}, "--out");
  const Gate g = loadGate(a);
  const auto rows = cmp::merge(a.merge_dirs, a.out);
  if (!a.quiet) {
    std::cout << "tcmpc-ibvs compare-merge: " << a.merge_dirs.size() << " folders into " << a.out
              << "\n";
    std::ifstream md(std::filesystem::path(a.out) / "table.md");
    std::cout << md.rdbuf();
  }
  if (!a.no_plots) plotCompare(a.out, a.quiet);
  return gate(rows, a, g);
}
/// --baseline and --tolerance, which need each other.
void addGateFlags(CLI::App& cmd, CompareArgs& a, const char* baseline_help,
                  const char* tolerance_help) {
  CLI::Option* baseline = cmd.add_option("--baseline", a.baseline, baseline_help);
  CLI::Option* tolerance = cmd.add_option("--tolerance", a.tolerance, tolerance_help);
  baseline->needs(tolerance);
  tolerance->needs(baseline);
}

}  // namespace

Command addCompare(CLI::App& app, const std::string& program) {
  auto a = std::make_shared<CompareArgs>();
  CLI::App* cmpc = app.add_subcommand(
      "compare",
      "Compare controller variants over scenarios and seeds (the paper's Table 1 and more): "
      "each run a simulate (or replay) child process in DIR/runs/, then DIR/table.md, "
      "table.csv (mean and standard deviation per variant and scenario), runs.csv and "
      "plots. Exit 5 when --baseline finds a regression.");
  cmpc->add_option("--config", a->config_file,
                   "Compare config: variants (name, controller, kf, set), scenarios (name, "
                   "config, set; replay: DATASET; type: envelope with starts and ranges), "
                   "seeds or repeats, camera_mode (see config/compare_paper.yaml)")
      ->required();
  cmpc->add_option("--repeats", a->repeats, "Seeds 1..N instead of the config's")
      ->check(CLI::Range(1, 100000));
  cmpc->add_option("--scenario", a->scenarios,
                   "Run only this scenario of the config (repeatable)");
  cmpc->add_option("--jobs", a->jobs, "Runs at a time (default: the number of cores)")
      ->check(CLI::Range(1, 1024));
  cmpc->add_option("--shard", a->shard,
                   "Run only the i-th of n deterministic slices (i/n); merge the folders with "
                   "compare-merge");
  addGateFlags(*cmpc, *a,
               "A table.csv to compare with; exit 5 naming the variant and metric that got "
               "worse beyond --tolerance",
               "YAML: metric: {abs: A, rel: R} for each table.csv column to check");
  cmpc->add_option("--out", a->out, "Output folder")->capture_default_str();
  cmpc->add_flag("--timing", a->timing,
                 "Record QP solve times (then tables of two sweeps differ in those columns)");
  cmpc->add_flag("--no-plots", a->no_plots, "Skip scripts/plot.py");
  cmpc->add_flag("--check", a->check,
                 "Only check the config (every variant's set entries on every scenario make a "
                 "valid configuration) and count the runs; run and write nothing");
  cmpc->add_flag("--quiet,-q", a->quiet, "Print nothing on success");
  return {cmpc, [a, program] { return runCompareCommand(*a, selfPath(program)); }};
}

Command addCompareMerge(CLI::App& app) {
  auto a = std::make_shared<CompareArgs>();
  CLI::App* mrg =
      app.add_subcommand("compare-merge",
                         "Merge the folders of compare --shard runs into one table (the same "
                         "bytes as one unsharded run)");
  mrg->add_option("dirs", a->merge_dirs, "Shard output folders")->required();
  mrg->add_option("--out", a->out, "Output folder")->required();
  addGateFlags(*mrg, *a, "As for compare", "As for compare");
  mrg->add_flag("--no-plots", a->no_plots, "Skip scripts/plot.py");
  mrg->add_flag("--quiet,-q", a->quiet, "Print nothing on success");
  return {mrg, [a] { return runMergeCommand(*a); }};
}

Command addCompareWorker(CLI::App& app) {
  CLI::App* w = app.add_subcommand(
      cmp::kWorkerCommand,
      "Run compare's jobs from stdin, one at a time, answering on stdout (started by compare)");
  w->group("");  // not in --help: compare starts it
  return {w, [] { return runWorker(); }};
}

}  // namespace tcmpc::cli
