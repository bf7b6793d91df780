// End-to-end: `compare` and `compare-merge` keep to their output folder and to one sweep.
// A config whose names or seeds would put runs outside --out or two runs in one folder is
// refused before any run; compare-merge refuses a foreign, repeated or missing shard; a
// rerun into the same --out removes the previous sweep's run folders and nothing else.
// Every refusal leaves the inputs and everything outside --out as they were.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "cli_jobs.h"
#include "tcmpc/testing/cli.h"
#include "tcmpc/testing/files.h"

namespace {

namespace fs = std::filesystem;
using tcmpc::testing::slurp;
using tcmpc::testing::snapshot;
using Result = tcmpc::testing::CliResult;

Result run(const std::string& args) { return tcmpc::testing::runCli(TCMPC_CLI, args); }

/// The test's own folder: its configs and its --out folders are inside.
fs::path sandbox() {
  const fs::path root = tcmpc::testing::freshDir("tcmpc_cmp_safety", "root");
  fs::create_directories(root);
  return root;
}

/// The snapshot of `root` without what is under its folder `inside`.
std::map<std::string, std::string> outside(const fs::path& root, const std::string& inside) {
  auto s = snapshot(root);
  for (auto it = s.begin(); it != s.end();)
    it = (it->first == inside || it->first.rfind(inside + "/", 0) == 0) ? s.erase(it) : ++it;
  return s;
}

fs::path writeConfig(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p;
}

/// The smallest sweep: geometric camera, 2 s runs without the mission.
const std::string kScenario =
    "camera_mode: geometric\n"
    "scenarios:\n  - {name: nominal, set: [mission.enabled=false, sim.duration=2]}\n";
const std::string kIbvs = "  - {name: IBVS, controller: ibvs, kf: false}\n";

TEST(CompareSafety, ANameOrSeedThatWouldLeaveOrShareARunFolderExits2NamingItAndWritesNothing) {
  const fs::path root = sandbox();
  fs::create_directories(root / "out");
  const std::string ok_variant = "variants:\n" + kIbvs;
  const std::string two_scenarios = "scenarios:\n  - {name: A, set: [sim.duration=2]}\n"
                                    "  - {name: B, set: [sim.duration=2]}\n";
  // config text -> what the message must say (the key and the value).
  const std::map<std::string, std::string> cases = {
      {"seeds: [1]\nvariants:\n  - {name: '..', controller: ibvs}\nscenarios: [{name: '..'}]\n",
       "variants[0].name = '..': is a path step"},
      {"seeds: [1]\n" + ok_variant + "scenarios: [{name: '..'}]\n",
       "scenarios[0].name = '..': is a path step"},
      {"seeds: [1]\nvariants:\n  - {name: '..', controller: ibvs}\n" + two_scenarios,
       "variants[0].name = '..': is a path step"},
      {"seeds: [1]\nvariants:\n  - {name: '/tmp/x', controller: ibvs}\n" + two_scenarios,
       "variants[0].name = '/tmp/x': has a '/'"},
      {"seeds: [1]\n" + ok_variant + "scenarios: [{name: '.'}]\n",
       "scenarios[0].name = '.': is a path step"},
      {"seeds: [1]\n" + ok_variant + "scenarios: [{name: ''}]\n", "scenarios[0].name = '': is empty"},
      {"seeds: [1, 1]\n" + ok_variant + kScenario, "seeds: 1 is listed twice"},
      {"seeds: [1]\nvariants:\n" + kIbvs + kIbvs + kScenario,
       "variants[1].name = 'IBVS': used twice"},
      {"seeds: [1]\n" + ok_variant + "scenarios: [{name: a b}, {name: a_b}]\n",
       "scenarios[1].name = 'a_b': used twice as the folder 'a_b' (also 'a b')"},
  };
  // All configs written first, then refused one after another in one process (cli_jobs.h):
  // nothing outside --out may change and --out stays empty over the whole list.
  std::vector<std::string> lines;
  for (const auto& [text, says] : cases) {
    const fs::path cfg = writeConfig(root / ("c" + std::to_string(lines.size()) + ".yaml"), text);
    lines.push_back("compare --config " + cfg.string() + " --no-plots -q --jobs 2 --out " +
                    (root / "out").string());
  }
  const auto before = outside(root, "out");
  const std::vector<Result> results = tcmpc::testing::runEachInOneProcess(TCMPC_CLI, lines);
  size_t k = 0;
  for (const auto& [text, says] : cases) {
    const Result& r = results[k++];
    EXPECT_EQ(r.exit_code, 2) << text << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << text << r.output;
  }
  EXPECT_EQ(outside(root, "out"), before) << "a refused config changed something outside --out";
  EXPECT_TRUE(fs::is_empty(root / "out")) << "a refused config wrote into --out";
}

TEST(CompareSafety, MergeRefusesAShardOfAnotherConfigARepeatedOneAndAMissingOneNamingIt) {
  const fs::path root = sandbox();
  const std::string variants = "seeds: [1, 2]\nvariants:\n" + kIbvs;
  const fs::path a = writeConfig(root / "a.yaml", variants + kScenario);
  // The same names and seeds, so the same jobs.csv, but other runs: only the hash tells.
  std::string other = kScenario;
  other.replace(other.find("sim.duration=2"), 14, "sim.duration=3");
  const fs::path b = writeConfig(root / "b.yaml", variants + other);
  // The four shards in one process, then the refused merges in another (cli_jobs.h).
  const auto shard = [&](const fs::path& cfg, const std::string& k, const std::string& name) {
    return "compare --config " + cfg.string() + " --shard " + k + " --no-plots -q --out " +
           (root / name).string();
  };
  const std::string a1 = (root / "a1").string(), a2 = (root / "a2").string(),
                    b2 = (root / "b2").string(), a3of3 = (root / "a3of3").string();
  for (const Result& r : tcmpc::testing::runEachInOneProcess(
           TCMPC_CLI, {shard(a, "1/2", "a1"), shard(a, "2/2", "a2"), shard(b, "2/2", "b2"),
                       shard(a, "3/3", "a3of3")}))
    EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(slurp(fs::path(a2) / "jobs.csv"), slurp(fs::path(b2) / "jobs.csv"));
  const auto merge = [&](const std::string& dirs) {
    return "compare-merge " + dirs + " --no-plots -q --out " + (root / "m").string();
  };
  // shards -> what the message must say (the foreign, repeated or missing shard).
  const std::map<std::string, std::string> cases = {
      {a1 + " " + b2, b2 + ": a shard of another sweep"},
      {a1, "shard 2/2 is missing"},
      {a1 + " " + a1, a1 + ": shard 1/2 again"},
      {a1 + " " + a3of3, a3of3 + ": shard 3/3, but " + a1 + " is shard 1/2"},
  };
  std::vector<std::string> lines;
  for (const auto& [dirs, says] : cases) lines.push_back(merge(dirs));
  const auto before = outside(root, "m");
  const std::vector<Result> refused = tcmpc::testing::runEachInOneProcess(TCMPC_CLI, lines);
  size_t k = 0;
  for (const auto& [dirs, says] : cases) {
    const Result& r = refused[k++];
    EXPECT_EQ(r.exit_code, 2) << dirs << "\n" << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << dirs << "\n" << r.output;
  }
  EXPECT_EQ(outside(root, "m"), before)
      << "a refused merge changed an input or a folder outside --out";
  EXPECT_FALSE(fs::exists(root / "m" / "table.csv")) << "a refused merge wrote a table";
  const Result whole = run(merge(a2 + " " + a1));
  EXPECT_EQ(whole.exit_code, 0) << whole.output;
  EXPECT_NE(slurp(root / "m" / "table.csv").find("nominal,IBVS,2,0,"), std::string::npos);
}

TEST(CompareSafety, ARerunRemovesThePreviousSweepsRunFoldersAndNothingElse) {
  const fs::path root = sandbox();
  const fs::path big = writeConfig(root / "big.yaml",
                                   "seeds: [1, 2]\nvariants:\n" + kIbvs +
                                       "  - {name: MPC2, controller: mpc2, kf: false}\n" + kScenario);
  const fs::path small = writeConfig(root / "small.yaml", "seeds: [1]\nvariants:\n" + kIbvs + kScenario);
  const fs::path out = root / "out";
  const std::string flags = " --no-plots -q --jobs 2 --out " + out.string();
  ASSERT_EQ(run("compare --config " + big.string() + flags).exit_code, 0);
  ASSERT_TRUE(fs::exists(out / "runs/nominal/MPC2/seed-2/summary.json"));
  // What is not compare's stays: a file beside the table and a folder among the runs.
  std::ofstream(out / "notes.txt") << "mine\n";
  fs::create_directories(out / "runs/nominal/mine");
  std::ofstream(out / "runs/nominal/mine/keep.txt") << "mine\n";
  const auto before = outside(root, "out");
  const Result r = run("compare --config " + small.string() + flags);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::set<std::string> runs;
  for (const auto& e : fs::recursive_directory_iterator(out / "runs"))
    if (e.is_directory()) runs.insert(fs::relative(e.path(), out / "runs").string());
  EXPECT_EQ(runs, (std::set<std::string>{"nominal", "nominal/IBVS", "nominal/IBVS/seed-1",
                                         "nominal/mine"}));
  EXPECT_EQ(slurp(out / "notes.txt"), "mine\n");
  EXPECT_EQ(slurp(out / "runs/nominal/mine/keep.txt"), "mine\n");
  EXPECT_EQ(outside(root, "out"), before) << "an input or a folder outside --out changed";
  // A folder the sweep needs that compare did not write is refused, and left as it is.
  fs::remove_all(out / "runs/nominal/IBVS/seed-1");
  fs::create_directories(out / "runs/nominal/IBVS/seed-1");
  std::ofstream(out / "runs/nominal/IBVS/seed-1/data.txt") << "mine\n";
  const auto held = snapshot(root);
  const Result refused = run("compare --config " + small.string() + flags);
  EXPECT_EQ(refused.exit_code, 2) << refused.output;
  EXPECT_NE(refused.output.find((out / "runs/nominal/IBVS/seed-1").string() +
                                ": exists but has no compare_job.txt"),
            std::string::npos)
      << refused.output;
  EXPECT_EQ(snapshot(root), held) << "a refused rerun changed a file";
}

// The regression gate's baseline (or the sweep's own config) inside --out would be
// overwritten by the sweep's table.csv (compare.yaml): refused before anything runs.
TEST(CompareSafety, ABaselineOrConfigInsideOutExits2NamingBothAndIsKept) {
  const fs::path root = sandbox();
  const fs::path cfg = writeConfig(root / "sweep.yaml", kScenario + "seeds: [1]\nvariants:\n" + kIbvs);
  const fs::path out = root / "out";
  ASSERT_EQ(run("compare --config " + cfg.string() + " --no-plots -q --out " + out.string())
                .exit_code,
            0);
  const std::string tolerance = std::string(TCMPC_SOURCE_DIR) + "/tests/data/compare_tolerance.yaml";
  const auto before = snapshot(root);
  const Result r = run("compare --config " + cfg.string() + " --baseline " +
                       (out / "table.csv").string() + " --tolerance " + tolerance +
                       " --no-plots -q --out " + out.string());
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--out " + out.string()), std::string::npos) << r.output;
  EXPECT_NE(r.output.find((out / "table.csv").string()), std::string::npos) << r.output;
  EXPECT_EQ(snapshot(root), before);  // the baseline and the rest as they were
  const fs::path inner = writeConfig(out / "again.yaml", kScenario + "seeds: [1]\nvariants:\n" + kIbvs);
  const auto with_config = snapshot(root);
  const Result c = run("compare --config " + inner.string() + " --no-plots -q --out " + out.string());
  EXPECT_EQ(c.exit_code, 2) << c.output;
  EXPECT_NE(c.output.find(inner.string()), std::string::npos) << c.output;
  EXPECT_EQ(snapshot(root), with_config);
}

}  // namespace
