// The compare config: which controller variants run over which scenarios and seeds
// (docs/compare.md, "The compare config").
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace tcmpc::compare {

/// A compare input that cannot be used (config, shard, baseline, tolerance, output
/// folder): the CLI exits 2 with what(), which names the file and the entry.
class CompareConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One row of the table: a controller and its settings.
struct Variant {
  std::string name;        // "TC-MPC+KF"
  std::string controller;  // a controller name (ibvs | mpc | mpc1 | mpc2 | tcmpc)
  bool kf{true};
  std::vector<std::string> sets;  // extra --set key=value
};

/// Ranges a robustness envelope draws its random starts from (uniform, seeded).
struct EnvelopeRanges {
  double distance[2]{2.0, 3.5};     // m in front of the tag
  double lateral[2]{-1.0, 1.0};     // m, right +
  double vertical[2]{-0.5, 0.5};    // m, down +
  double yaw_deg[2]{-35.0, 35.0};   // deg
  double pixel_noise[2]{0.3, 0.3};  // px (geometric camera)
  double dropout[2]{0.0, 0.0};      // rate 0..0.95
};

/// One group of columns: a simulated scene (a config file and overrides), a replayed
/// dataset, or an envelope of random starts.
struct Scenario {
  std::string name;
  std::string config;             // simulate --config ("" = built-in defaults)
  std::vector<std::string> sets;  // --set key=value for every run of it
  std::string replay;             // a dataset to replay instead of simulating
  bool envelope{false};
  int starts{0};  // envelope: random starts drawn
  EnvelopeRanges ranges{};
};

struct CompareConfig {
  std::vector<Variant> variants;
  std::vector<Scenario> scenarios;
  std::vector<int> seeds{1, 2, 3, 4, 5};
  std::string camera_mode{"render"};  // a camera mode name (simulate --camera-mode)
  uint64_t envelope_seed{1};          // the envelopes' start generator
  std::string text;                   // the file as read (copied to OUT/compare.yaml)
};

/// Reads and checks a compare config (variants, scenarios, seeds or repeats); relative
/// paths are resolved from the file's folder. `repeats` > 0 replaces the seeds by 1..N.
/// Controller and camera mode names are checked against the controllers' and the
/// simulator's name tables.
/// @throws CompareConfigError naming the file, the entry and what is wrong.
CompareConfig loadCompareConfig(const std::string& path, int repeats = 0);

}  // namespace tcmpc::compare
