#include "tcmpc/compare/compare.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

extern char** environ;

namespace tcmpc::compare {
namespace fs = std::filesystem;

namespace {

std::string slug(const std::string& s) {
  std::string o;
  for (char c : s)
    o += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '+' ||
          c == '-')
             ? c
             : '_';
  return o;
}

/// Round-trip text of v; "" for NaN (an empty CSV field).
std::string exact(double v) {
  if (std::isnan(v)) return "";
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::vector<std::string> stringList(const YAML::Node& n, const std::string& where) {
  std::vector<std::string> out;
  if (!n) return out;
  if (!n.IsSequence()) throw CompareConfigError(where + ": must be a list of key=value strings");
  for (const auto& e : n) {
    const std::string v = e.as<std::string>();
    if (v.find('=') == std::string::npos)
      throw CompareConfigError(where + ": '" + v + "' is not key=value");
    out.push_back(v);
  }
  return out;
}

void range(const YAML::Node& n, const char* key, double (&r)[2], const std::string& where) {
  if (!n[key]) return;
  const YAML::Node v = n[key];
  if (!v.IsSequence() || v.size() != 2)
    throw CompareConfigError(where + "." + key + ": must be [low, high]");
  r[0] = v[0].as<double>();
  r[1] = v[1].as<double>();
  if (!(std::isfinite(r[0]) && std::isfinite(r[1]) && r[0] <= r[1]))
    throw CompareConfigError(where + "." + key + ": needs finite low <= high");
}

void checkKeys(const YAML::Node& n, const std::set<std::string>& allowed,
               const std::string& where) {
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw CompareConfigError(where + "." + k + ": unknown key (known: " + list + ")");
    }
  }
}

std::string resolve(const std::string& p, const fs::path& base) {
  if (p.empty() || fs::path(p).is_absolute()) return p;
  const fs::path local = base / p;
  if (fs::exists(local)) return local.lexically_normal().string();
  return p;  // relative to the working folder (e.g. config/... from the repository root)
}

}  // namespace

CompareConfig loadCompareConfig(const std::string& path, int repeats) {
  std::ifstream in(path);
  if (!in) throw CompareConfigError(path + ": cannot read the compare config");
  std::stringstream ss;
  ss << in.rdbuf();
  CompareConfig c;
  c.text = ss.str();
  YAML::Node root;
  try {
    root = YAML::Load(c.text);
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(path + ": not YAML (" + std::string(e.what()) + ")");
  }
  if (!root.IsMap())
    throw CompareConfigError(path + ": must be a mapping (variants, scenarios, ...)");
  const fs::path base = fs::path(path).parent_path();
  try {
    checkKeys(root, {"variants", "scenarios", "seeds", "repeats", "camera_mode", "envelope_seed"},
              path);
    if (root["camera_mode"]) c.camera_mode = root["camera_mode"].as<std::string>();
    if (c.camera_mode != "render" && c.camera_mode != "geometric")
      throw CompareConfigError(path + ": camera_mode = " + c.camera_mode +
                               ": must be render or geometric");
    if (root["envelope_seed"]) c.envelope_seed = root["envelope_seed"].as<uint64_t>();
    if (root["seeds"]) {
      c.seeds = root["seeds"].as<std::vector<int>>();
    } else if (root["repeats"]) {
      repeats = repeats > 0 ? repeats : root["repeats"].as<int>();
    }
    if (repeats > 0) {
      c.seeds.clear();
      for (int s = 1; s <= repeats; ++s) c.seeds.push_back(s);
    }
    if (c.seeds.empty()) throw CompareConfigError(path + ": seeds: at least one");
    for (int s : c.seeds)
      if (s < 0) throw CompareConfigError(path + ": seeds: must be >= 0");
    const YAML::Node vs = root["variants"];
    if (!vs || !vs.IsSequence() || vs.size() == 0)
      throw CompareConfigError(path + ": variants: a list of at least one");
    std::set<std::string> names;
    for (size_t i = 0; i < vs.size(); ++i) {
      const std::string where = path + ": variants[" + std::to_string(i) + "]";
      checkKeys(vs[i], {"name", "controller", "kf", "set"}, where);
      Variant v;
      if (!vs[i]["name"] || !vs[i]["controller"])
        throw CompareConfigError(where + ": needs name and controller");
      v.name = vs[i]["name"].as<std::string>();
      v.controller = vs[i]["controller"].as<std::string>();
      if (vs[i]["kf"]) v.kf = vs[i]["kf"].as<bool>();
      v.sets = stringList(vs[i]["set"], where + ".set");
      if (!names.insert(slug(v.name)).second)
        throw CompareConfigError(where + ": name '" + v.name + "' is used twice");
      c.variants.push_back(v);
    }
    const YAML::Node ss2 = root["scenarios"];
    if (!ss2 || !ss2.IsSequence() || ss2.size() == 0)
      throw CompareConfigError(path + ": scenarios: a list of at least one");
    names.clear();
    for (size_t i = 0; i < ss2.size(); ++i) {
      const std::string where = path + ": scenarios[" + std::to_string(i) + "]";
      const YAML::Node n = ss2[i];
      checkKeys(n, {"name", "config", "set", "replay", "type", "starts", "ranges"}, where);
      Scenario s;
      if (!n["name"]) throw CompareConfigError(where + ": needs a name");
      s.name = n["name"].as<std::string>();
      if (n["config"]) s.config = resolve(n["config"].as<std::string>(), base);
      if (n["replay"]) s.replay = resolve(n["replay"].as<std::string>(), base);
      s.sets = stringList(n["set"], where + ".set");
      const std::string type = n["type"] ? n["type"].as<std::string>() : "simulate";
      if (type == "envelope") {
        s.envelope = true;
        s.starts = n["starts"] ? n["starts"].as<int>() : 0;
        if (s.starts < 1 || s.starts > 100000)
          throw CompareConfigError(where + ".starts: an envelope needs 1..100000 starts");
        if (const YAML::Node r = n["ranges"]) {
          checkKeys(r, {"distance", "lateral", "vertical", "yaw_deg", "pixel_noise", "dropout"},
                    where + ".ranges");
          range(r, "distance", s.ranges.distance, where + ".ranges");
          range(r, "lateral", s.ranges.lateral, where + ".ranges");
          range(r, "vertical", s.ranges.vertical, where + ".ranges");
          range(r, "yaw_deg", s.ranges.yaw_deg, where + ".ranges");
          range(r, "pixel_noise", s.ranges.pixel_noise, where + ".ranges");
          range(r, "dropout", s.ranges.dropout, where + ".ranges");
        }
      } else if (type != "simulate") {
        throw CompareConfigError(where + ".type = " + type + ": must be simulate or envelope");
      }
      if (!s.replay.empty() && s.envelope)
        throw CompareConfigError(where + ": a replayed dataset cannot be an envelope");
      if (!names.insert(slug(s.name)).second)
        throw CompareConfigError(where + ": name '" + s.name + "' is used twice");
      c.scenarios.push_back(s);
    }
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(path + ": " + e.what());
  }
  return c;
}

std::vector<Job> expand(const CompareConfig& cfg, bool timing) {
  std::vector<Job> jobs;
  std::mt19937_64 rng(cfg.envelope_seed);
  for (const Scenario& s : cfg.scenarios) {
    // Envelope starts: drawn once per scenario, shared by every variant.
    std::vector<EnvelopeStart> starts;
    if (s.envelope) {
      const auto draw = [&](const double(&r)[2]) {
        return std::uniform_real_distribution<double>(r[0], r[1])(rng);
      };
      for (int k = 0; k < s.starts; ++k) {
        EnvelopeStart st;
        st.distance = draw(s.ranges.distance);
        st.lateral = draw(s.ranges.lateral);
        st.vertical = draw(s.ranges.vertical);
        st.yaw_deg = draw(s.ranges.yaw_deg);
        st.pixel_noise = draw(s.ranges.pixel_noise);
        st.dropout = draw(s.ranges.dropout);
        starts.push_back(st);
      }
    }
    for (const Variant& v : cfg.variants) {
      const int n =
          s.envelope ? s.starts : (s.replay.empty() ? static_cast<int>(cfg.seeds.size()) : 1);
      for (int k = 0; k < n; ++k) {
        Job j;
        j.index = static_cast<int>(jobs.size());
        j.scenario = s.name;
        j.variant = v.name;
        j.seed = s.envelope ? k + 1 : (s.replay.empty() ? cfg.seeds[static_cast<size_t>(k)] : 0);
        j.dir = "runs/" + slug(s.name) + "/" + slug(v.name) + "/" +
                (s.envelope ? "start-" : "seed-") + std::to_string(j.seed);
        if (s.replay.empty()) {
          j.args = {"simulate", "--camera-mode", cfg.camera_mode};
          if (!s.config.empty()) j.args.insert(j.args.end(), {"--config", s.config});
        } else {
          j.args = {"replay", "--input", s.replay};
          if (!s.config.empty()) j.args.insert(j.args.end(), {"--config", s.config});
        }
        for (const auto& kv : s.sets) j.args.insert(j.args.end(), {"--set", kv});
        for (const auto& kv : v.sets) j.args.insert(j.args.end(), {"--set", kv});
        if (s.envelope) {
          const EnvelopeStart& st = starts[static_cast<size_t>(k)];
          j.start = st;
          j.args.insert(j.args.end(), {"--set",
                                       "sim.start_offset=[" + exact(st.distance) + "," +
                                           exact(st.lateral) + "," + exact(st.vertical) + "]",
                                       "--set", "sim.start_yaw_deg=" + exact(st.yaw_deg), "--set",
                                       "sim.pixel_noise=" + exact(st.pixel_noise), "--set",
                                       "sim.loss.dropout_rate=" + exact(st.dropout)});
        }
        j.args.insert(j.args.end(), {"--controller", v.controller, v.kf ? "--kf" : "--no-kf"});
        if (s.replay.empty()) j.args.insert(j.args.end(), {"--seed", std::to_string(j.seed)});
        if (!timing) j.args.push_back("--no-timing");
        j.args.push_back("-q");
        jobs.push_back(j);
      }
    }
  }
  return jobs;
}

std::pair<int, int> parseShard(const std::string& text) {
  int i = 0, n = 0;
  char slash = 0;
  std::istringstream is(text);
  if (!(is >> i >> slash >> n) || slash != '/' || !is.eof() || n < 1 || i < 1 || i > n)
    throw CompareConfigError("--shard " + text + ": expected i/n with 1 <= i <= n, e.g. 2/4");
  return {i, n};
}

std::vector<Job> shard(const std::vector<Job>& jobs, int i, int n) {
  std::vector<Job> out;
  for (const Job& j : jobs)
    if (j.index % n == i - 1) out.push_back(j);
  return out;
}

std::map<int, int> runSweep(const std::vector<Job>& jobs, const SweepOptions& o) {
  std::map<int, int> codes;
  std::map<pid_t, int> running;  // pid -> job index
  size_t next = 0;
  int done = 0, failed = 0;
  const auto reap = [&](bool block) {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, block ? 0 : WNOHANG);
    if (pid <= 0) return false;
    const auto it = running.find(pid);
    if (it == running.end()) return true;
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    codes[it->second] = code;
    failed += code != 0;
    ++done;
    running.erase(it);
    if (o.progress) o.progress(done, static_cast<int>(jobs.size()), failed);
    return true;
  };
  while (next < jobs.size() || !running.empty()) {
    while (next < jobs.size() && static_cast<int>(running.size()) < std::max(1, o.jobs) &&
           !(o.stop && *o.stop)) {
      const Job& j = jobs[next++];
      const fs::path dir = fs::path(o.out) / j.dir;
      std::error_code ec;
      fs::create_directories(dir, ec);
      std::vector<std::string> argv_s = {o.program};
      argv_s.insert(argv_s.end(), j.args.begin(), j.args.end());
      argv_s.insert(argv_s.end(), {"--out", dir.string()});
      std::vector<char*> argv;
      for (auto& a : argv_s) argv.push_back(a.data());
      argv.push_back(nullptr);
      posix_spawn_file_actions_t fa;
      posix_spawn_file_actions_init(&fa);
      const std::string log = (dir / "log.txt").string();
      posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      posix_spawn_file_actions_adddup2(&fa, 1, 2);
      pid_t pid = 0;
      const int rc = posix_spawn(&pid, o.program.c_str(), &fa, nullptr, argv.data(), environ);
      posix_spawn_file_actions_destroy(&fa);
      if (rc != 0) {
        codes[j.index] = 127;
        ++failed;
        ++done;
        if (o.progress) o.progress(done, static_cast<int>(jobs.size()), failed);
        continue;
      }
      running[pid] = j.index;
    }
    if (running.empty()) break;  // stopped
    reap(true);
  }
  for (const Job& j : jobs)
    if (!codes.count(j.index)) codes[j.index] = -1;  // not run (interrupted)
  return codes;
}

const std::vector<std::string>& tableColumns() {
  static const std::vector<std::string> c = {"scenario",
                                             "variant",
                                             "runs",
                                             "failed",
                                             "success",
                                             "success_rate",
                                             "convergence_time_s_mean",
                                             "convergence_time_s_std",
                                             "convergence_time_s_n",
                                             "rmse_error_mean",
                                             "rmse_error_std",
                                             "rmse_joint_mean",
                                             "rmse_joint_std",
                                             "settling_time_s_mean",
                                             "settling_time_s_std",
                                             "oscillation_hz_mean",
                                             "oscillation_hz_std",
                                             "input_violations_mean",
                                             "state_violations_mean",
                                             "tag_out_of_view_frames_mean",
                                             "softened_steps_mean",
                                             "frames_coasted_mean",
                                             "gate_crossed",
                                             "gate_runs",
                                             "qp_solve_us_median_mean",
                                             "qp_solve_us_p99_mean",
                                             "representative_seed"};
  return c;
}

namespace {

struct RunResult {
  const Job* job{nullptr};
  int exit_code{-1};
  bool ok{false};
  bool success{false};
  nlohmann::json summary;
};

/// Whether the vehicle crossed the gate, for runs whose mission reached the traverse
/// (without it the vehicle never flies at the gate: nullopt).
std::optional<bool> gateOf(const nlohmann::json& s) {
  const bool traversed = s.contains("phase_times") && s["phase_times"].contains("traverse") &&
                         !s["phase_times"]["traverse"].is_null();
  if (!traversed || !s.contains("gate_crossed") || !s["gate_crossed"].is_boolean())
    return std::nullopt;
  return s["gate_crossed"].get<bool>();
}

/// A job's envelope start in column order; NaN (written as an empty field) elsewhere.
std::array<double, 6> startValues(const Job& j) {
  if (j.start) return j.start->values();
  std::array<double, 6> none;
  none.fill(std::numeric_limits<double>::quiet_NaN());
  return none;
}

std::optional<double> num(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number()) return std::nullopt;
  return j[key].get<double>();
}

std::string fmt(const std::optional<double>& v, int decimals) {
  if (!v || !std::isfinite(*v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, *v);
  return b;
}

int decimalsOf(const std::string& column) {
  if (column.find("rmse") != std::string::npos) return 4;
  if (column.find("rate") != std::string::npos) return 3;
  if (column.find("_us_") != std::string::npos) return 1;
  if (column.find("time") != std::string::npos) return 3;
  if (column.find("oscillation") != std::string::npos) return 3;
  return 2;
}

struct Acc {
  std::vector<double> v;
  void add(const std::optional<double>& x) {
    if (x && std::isfinite(*x)) v.push_back(*x);
  }
  std::optional<double> mean() const {
    if (v.empty()) return std::nullopt;
    double s = 0;
    for (double x : v) s += x;
    return s / static_cast<double>(v.size());
  }
  std::optional<double> stddev() const {  // sample standard deviation
    if (v.size() < 2) return std::nullopt;
    const double m = *mean();
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
  }
};

std::string csvLine(const std::vector<std::string>& f) {
  std::string o;
  for (size_t i = 0; i < f.size(); ++i) {
    if (i) o += ',';
    const bool quote = f[i].find_first_of(",\"") != std::string::npos;
    if (quote) {
      o += '"';
      for (char c : f[i]) o += c == '"' ? std::string("\"\"") : std::string(1, c);
      o += '"';
    } else {
      o += f[i];
    }
  }
  return o + "\n";
}

std::vector<std::string> csvSplit(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool q = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (q) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        q = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      q = true;
    } else if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

void writeFile(const fs::path& p, const std::string& text) {
  const fs::path tmp = p.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f) throw std::runtime_error(p.string() + ": cannot write");
  }
  fs::rename(tmp, p);
}

}  // namespace

std::vector<Row> writeResults(const std::string& out, const std::vector<Job>& all_jobs,
                              const std::map<int, int>& exit_codes) {
  std::vector<RunResult> results;
  for (const Job& j : all_jobs) {
    const auto it = exit_codes.find(j.index);
    // Not part of this (shard's) sweep, or never started (the sweep was interrupted): the
    // table is of the runs that ran.
    if (it == exit_codes.end() || it->second == -1) continue;
    RunResult r;
    r.job = &j;
    r.exit_code = it->second;
    const fs::path sp = fs::path(out) / j.dir / "summary.json";
    std::ifstream in(sp);
    if (in && r.exit_code == 0) {
      try {
        r.summary = nlohmann::json::parse(in);
        r.ok = true;
      } catch (...) {
      }
    }
    if (r.ok) {
      // Success: the error settled below the threshold and, when the mission flew the
      // traverse, the vehicle went through the gate.
      const bool settled = num(r.summary, "settling_time_s").has_value();
      const std::optional<bool> gate = gateOf(r.summary);
      r.success = settled && gate.value_or(true);
    }
    results.push_back(r);
  }

  // runs.csv: one line per run.
  std::string runs = csvLine({"scenario", "variant", "seed", "dir", "status", "exit_code",
                              "success", "convergence_time_s", "settling_time_s", "rmse_error",
                              "rmse_joint", "gate_crossed", "distance_m", "lateral_m", "vertical_m",
                              "yaw_deg", "pixel_noise_px", "dropout_rate"});
  for (const RunResult& r : results) {
    const Job& j = *r.job;
    std::string gate;
    if (const auto g = r.ok ? gateOf(r.summary) : std::nullopt) gate = *g ? "1" : "0";
    std::vector<std::string> f = {
        j.scenario,
        j.variant,
        std::to_string(j.seed),
        j.dir,
        r.ok ? "ok" : "failed",
        std::to_string(r.exit_code),
        r.success ? "1" : "0",
        fmt(r.ok ? num(r.summary, "convergence_time_s") : std::nullopt, 3),
        fmt(r.ok ? num(r.summary, "settling_time_s") : std::nullopt, 3),
        fmt(r.ok ? num(r.summary, "rmse_error") : std::nullopt, 4),
        fmt(r.ok ? num(r.summary, "rmse_joint") : std::nullopt, 4),
        gate};
    for (double v : startValues(j)) f.push_back(fmt(v, 4));
    runs += csvLine(f);
  }
  writeFile(fs::path(out) / "runs.csv", runs);

  // The table: one row per (scenario, variant), in the sweep's order.
  std::vector<Row> rows;
  for (const RunResult& r : results) {
    if (rows.empty() || rows.back().scenario != r.job->scenario ||
        rows.back().variant != r.job->variant) {
      bool seen = false;
      for (const Row& x : rows)
        seen |= x.scenario == r.job->scenario && x.variant == r.job->variant;
      if (!seen) rows.push_back(Row{r.job->scenario, r.job->variant, 0, 0, 0, {}, std::nullopt});
    }
  }
  for (Row& row : rows) {
    std::map<std::string, Acc> acc;
    int gate_runs = 0, gate_crossed = 0;
    std::vector<std::pair<double, int>> by_rmse;  // for the representative seed
    for (const RunResult& r : results) {
      if (r.job->scenario != row.scenario || r.job->variant != row.variant) continue;
      ++row.runs;
      if (!r.ok) {
        ++row.failed;
        continue;
      }
      row.success += r.success;
      const nlohmann::json& s = r.summary;
      for (const char* k :
           {"convergence_time_s", "rmse_error", "rmse_joint", "settling_time_s", "input_violations",
            "state_violations", "tag_out_of_view_frames", "softened_steps", "frames_coasted"})
        acc[k].add(num(s, k));
      // Solve times exist only for runs that solved QPs and timed them (not --no-timing,
      // which writes 0): otherwise the columns stay empty rather than a false 0.
      for (const char* k : {"qp_solve_us_median", "qp_solve_us_p99"})
        if (num(s, "qp_solves").value_or(0.0) > 0.0 && num(s, k).value_or(0.0) > 0.0)
          acc[k].add(num(s, k));
      if (s.contains("oscillation_hz") && s["oscillation_hz"].is_array()) {
        double m = 0;
        for (const auto& x : s["oscillation_hz"]) m += x.get<double>();
        acc["oscillation_hz"].add(m / static_cast<double>(s["oscillation_hz"].size()));
      }
      if (const auto g = gateOf(s)) {
        ++gate_runs;
        gate_crossed += *g;
      }
      if (const auto e = num(s, "rmse_error")) by_rmse.push_back({*e, r.job->seed});
    }
    auto& v = row.values;
    v["runs"] = row.runs;
    v["failed"] = row.failed;
    v["success"] = row.success;
    v["success_rate"] = row.runs > 0
                            ? std::optional<double>(static_cast<double>(row.success) / row.runs)
                            : std::nullopt;
    for (const char* k :
         {"convergence_time_s", "rmse_error", "rmse_joint", "settling_time_s", "oscillation_hz"}) {
      v[std::string(k) + "_mean"] = acc[k].mean();
      v[std::string(k) + "_std"] = acc[k].stddev();
    }
    v["convergence_time_s_n"] = static_cast<double>(acc["convergence_time_s"].v.size());
    for (const char* k :
         {"input_violations", "state_violations", "tag_out_of_view_frames", "softened_steps",
          "frames_coasted", "qp_solve_us_median", "qp_solve_us_p99"})
      v[std::string(k) + "_mean"] = acc[k].mean();
    v["gate_crossed"] = gate_runs > 0 ? std::optional<double>(gate_crossed) : std::nullopt;
    v["gate_runs"] = gate_runs;
    if (!by_rmse.empty()) {
      std::sort(by_rmse.begin(), by_rmse.end());
      row.representative_seed = by_rmse[(by_rmse.size() - 1) / 2].second;  // the median run
    }
  }

  std::string csv = csvLine(tableColumns());
  for (const Row& row : rows) {
    std::vector<std::string> f;
    for (const std::string& c : tableColumns()) {
      if (c == "scenario") {
        f.push_back(row.scenario);
      } else if (c == "variant") {
        f.push_back(row.variant);
      } else if (c == "representative_seed") {
        f.push_back(row.representative_seed ? std::to_string(*row.representative_seed) : "");
      } else if (c == "runs" || c == "failed" || c == "success" || c == "gate_crossed" ||
                 c == "gate_runs" || c == "convergence_time_s_n") {
        const auto it = row.values.find(c);
        f.push_back(it != row.values.end() && it->second
                        ? std::to_string(static_cast<long>(std::lround(*it->second)))
                        : "");
      } else {
        const auto it = row.values.find(c);
        f.push_back(fmt(it != row.values.end() ? it->second : std::nullopt, decimalsOf(c)));
      }
    }
    csv += csvLine(f);
  }
  writeFile(fs::path(out) / "table.csv", csv);

  // table.md: the paper's columns first (mean ± std over the runs that have a value).
  const auto pm = [&](const Row& r, const std::string& k, int d) {
    const auto m = r.values.at(k + "_mean");
    if (!m) return std::string("—");
    const auto s = r.values.at(k + "_std");
    return fmt(m, d) + (s ? " ± " + fmt(s, d) : "");
  };
  std::string md;
  std::string scenario;
  for (const Row& r : rows) {
    if (r.scenario != scenario) {
      scenario = r.scenario;
      md += (md.empty() ? "" : "\n") + std::string("### ") + scenario + "\n\n";
      md +=
          "| variant | success | conv. time (s) | RMSE_error | RMSE_joint | settling (s) | "
          "osc. (1/s) | input viol. | state viol. | tag out of view | softened | coasted | "
          "gate | QP median / p99 (us) |\n";
      md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    }
    const auto mean = [&](const std::string& k, int d) {
      const auto v = r.values.at(k);
      return v ? fmt(v, d) : std::string("—");
    };
    const int conv_n = static_cast<int>(*r.values.at("convergence_time_s_n"));
    std::string conv = pm(r, "convergence_time_s", 3);
    if (conv_n < r.runs - r.failed) conv += " (" + std::to_string(conv_n) + " converged)";
    md += "| " + r.variant + " | " + std::to_string(r.success) + "/" + std::to_string(r.runs) +
          (r.failed ? " (" + std::to_string(r.failed) + " failed)" : "") + " | " + conv + " | " +
          pm(r, "rmse_error", 4) + " | " + pm(r, "rmse_joint", 4) + " | " +
          pm(r, "settling_time_s", 3) + " | " + pm(r, "oscillation_hz", 2) + " | " +
          mean("input_violations_mean", 1) + " | " + mean("state_violations_mean", 1) + " | " +
          mean("tag_out_of_view_frames_mean", 1) + " | " + mean("softened_steps_mean", 1) + " | " +
          mean("frames_coasted_mean", 1) + " | " +
          (r.values.at("gate_crossed") ? mean("gate_crossed", 0) + "/" + mean("gate_runs", 0)
                                       : std::string("—")) +
          " | " + mean("qp_solve_us_median_mean", 1) + " / " + mean("qp_solve_us_p99_mean", 1) +
          " |\n";
  }
  writeFile(fs::path(out) / "table.md", md);
  return rows;
}

std::map<std::string, Tolerance> loadTolerances(const std::string& path) {
  std::map<std::string, Tolerance> t;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw CompareConfigError("--tolerance " + path + ": " + e.what());
  }
  if (!root.IsMap())
    throw CompareConfigError("--tolerance " + path + ": must map metric: {abs, rel}");
  const auto& cols = tableColumns();
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (std::find(cols.begin(), cols.end(), k) == cols.end() || k == "scenario" || k == "variant")
      throw CompareConfigError("--tolerance " + path + ": " + k + ": not a table.csv metric");
    Tolerance x;
    if (kv.second["abs"]) x.abs = kv.second["abs"].as<double>();
    if (kv.second["rel"]) x.rel = kv.second["rel"].as<double>();
    if (!(x.abs >= 0 && x.rel >= 0))
      throw CompareConfigError("--tolerance " + path + ": " + k + ": abs and rel must be >= 0");
    t[k] = x;
  }
  return t;
}

Baseline loadBaseline(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CompareConfigError("--baseline " + path + ": cannot read");
  std::string line;
  if (!std::getline(in, line) || csvSplit(line) != tableColumns())
    throw CompareConfigError("--baseline " + path +
                             ": not a table.csv of tcmpc-ibvs compare (its header differs)");
  Baseline base;
  while (std::getline(in, line)) {
    const auto f = csvSplit(line);
    std::map<std::string, std::string> m;
    for (size_t i = 0; i < tableColumns().size() && i < f.size(); ++i) m[tableColumns()[i]] = f[i];
    base[{m["scenario"], m["variant"]}] = m;
  }
  return base;
}

std::vector<std::string> regressions(const std::vector<Row>& rows, const Baseline& base,
                                     const std::map<std::string, Tolerance>& tolerances) {
  std::vector<std::string> out;
  for (const auto& [metric, tol] : tolerances) {
    const bool higher_better = metric == "success_rate" || metric == "gate_crossed" ||
                               metric == "success" || metric == "convergence_time_s_n";
    for (const auto& [key, b] : base) {
      const auto it = std::find_if(rows.begin(), rows.end(), [&](const Row& r) {
        return r.scenario == key.first && r.variant == key.second;
      });
      const std::string who = key.second + " on " + key.first;
      if (it == rows.end()) {
        out.push_back(who + ": in the baseline, not in this run");
        continue;
      }
      const auto bv = b.find(metric);
      if (bv == b.end() || bv->second.empty()) continue;  // undefined in the baseline
      double base_v = 0.0;
      try {
        base_v = std::stod(bv->second);
      } catch (const std::exception&) {
        throw CompareConfigError("--baseline: " + who + ": " + metric + " = '" + bv->second +
                                 "' is not a number");
      }
      const auto nv = it->values.find(metric);
      if (nv == it->values.end() || !nv->second) {
        out.push_back(who + ": " + metric + " is undefined, the baseline had " + bv->second);
        continue;
      }
      // As table.csv prints it: the baseline was read back from the same rounding.
      const double now = std::stod(fmt(nv->second, decimalsOf(metric)));
      const double allowed = tol.abs + tol.rel * std::abs(base_v);
      const double worse = higher_better ? base_v - now : now - base_v;
      if (worse > allowed + 1e-12) {
        char b2[256];
        std::snprintf(b2, sizeof b2,
                      "%s: %s %.6g is worse than the baseline %.6g by %.6g (tolerance %.6g = "
                      "abs %.6g + rel %.6g)",
                      who.c_str(), metric.c_str(), now, base_v, worse, allowed, tol.abs, tol.rel);
        out.push_back(b2);
      }
    }
  }
  return out;
}

void writeJobs(const std::string& path, const std::vector<Job>& jobs) {
  std::string s = csvLine({"index", "scenario", "variant", "envelope", "seed", "dir", "distance_m",
                           "lateral_m", "vertical_m", "yaw_deg", "pixel_noise_px", "dropout_rate"});
  for (const Job& j : jobs) {
    std::vector<std::string> f = {
        std::to_string(j.index), j.scenario, j.variant, j.start ? "1" : "0",
        std::to_string(j.seed),  j.dir};
    for (double v : startValues(j)) f.push_back(exact(v));
    s += csvLine(f);
  }
  writeFile(path, s);
}

std::vector<Job> readJobs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CompareConfigError(path + ": missing (not a compare output folder)");
  std::string line;
  std::getline(in, line);
  std::vector<Job> jobs;
  while (std::getline(in, line)) {
    const auto f = csvSplit(line);
    if (f.size() < 12) throw CompareConfigError(path + ": malformed line: " + line);
    Job j;
    j.index = std::stoi(f[0]);
    j.scenario = f[1];
    j.variant = f[2];
    j.seed = std::stoi(f[4]);
    j.dir = f[5];
    if (f[3] == "1") {
      j.start = EnvelopeStart{std::stod(f[6]), std::stod(f[7]),  std::stod(f[8]),
                              std::stod(f[9]), std::stod(f[10]), std::stod(f[11])};
    }
    jobs.push_back(j);
  }
  return jobs;
}

std::vector<Row> merge(const std::vector<std::string>& dirs, const std::string& out) {
  if (dirs.empty()) throw CompareConfigError("compare-merge: give the shard folders");
  std::string jobs_text;
  std::vector<Job> jobs;
  std::map<int, int> codes;
  for (const std::string& d : dirs) {
    const fs::path jp = fs::path(d) / "jobs.csv";
    std::ifstream in(jp, std::ios::binary);
    if (!in) throw CompareConfigError(d + ": no jobs.csv (not a compare output folder)");
    std::stringstream ss;
    ss << in.rdbuf();
    if (jobs_text.empty()) {
      jobs_text = ss.str();
      jobs = readJobs(jp.string());
    } else if (ss.str() != jobs_text) {
      throw CompareConfigError(d + ": its jobs.csv differs from " + dirs.front() +
                               "'s: not shards of the same sweep");
    }
    // This shard's exit codes, from its runs.csv.
    std::ifstream rin(fs::path(d) / "runs.csv");
    if (!rin) throw CompareConfigError(d + ": no runs.csv");
    std::string line;
    std::getline(rin, line);
    while (std::getline(rin, line)) {
      const auto f = csvSplit(line);
      if (f.size() < 6) continue;
      const auto it =
          std::find_if(jobs.begin(), jobs.end(), [&](const Job& j) { return j.dir == f[3]; });
      if (it == jobs.end()) throw CompareConfigError(d + ": runs.csv names an unknown run " + f[3]);
      if (codes.count(it->index))
        throw CompareConfigError(d + ": run " + f[3] + " is in two shards");
      codes[it->index] = std::stoi(f[5]);
      const fs::path from = fs::path(d) / it->dir, to = fs::path(out) / it->dir;
      if (fs::weakly_canonical(from) != fs::weakly_canonical(to)) {
        fs::create_directories(to.parent_path());
        fs::remove_all(to);
        fs::copy(from, to, fs::copy_options::recursive);
      }
    }
  }
  fs::create_directories(out);
  writeFile(fs::path(out) / "jobs.csv", jobs_text);
  const std::string cfg = (fs::path(dirs.front()) / "compare.yaml").string();
  if (fs::exists(cfg) &&
      fs::weakly_canonical(cfg) != fs::weakly_canonical(fs::path(out) / "compare.yaml"))
    fs::copy_file(cfg, fs::path(out) / "compare.yaml", fs::copy_options::overwrite_existing);
  return writeResults(out, jobs, codes);
}

}  // namespace tcmpc::compare
