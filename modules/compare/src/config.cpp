#include "tcmpc/compare/config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/sim/simulator.h"
#include "text.h"

namespace tcmpc::compare {
namespace fs = std::filesystem;

namespace {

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

/// `name` when the enum E has it. @throws CompareConfigError listing E's names.
template <class E>
std::string checkedName(const std::string& name, const std::string& where) {
  if (!common::enumFromName<E>(name))
    throw CompareConfigError(where + " = " + name + ": must be one of " + common::enumChoices<E>());
  return name;
}

std::string resolve(const std::string& p, const fs::path& base) {
  if (p.empty() || fs::path(p).is_absolute()) return p;
  const fs::path local = base / p;
  if (fs::exists(local)) return local.lexically_normal().string();
  return p;  // relative to the working folder (e.g. config/... from the repository root)
}

/// seeds, or repeats (the argument, else the file's) as 1..N.
std::vector<int> loadSeeds(const YAML::Node& root, int repeats, const std::string& path) {
  std::vector<int> seeds = CompareConfig{}.seeds;
  if (root["seeds"]) {
    seeds = root["seeds"].as<std::vector<int>>();
  } else if (root["repeats"]) {
    repeats = repeats > 0 ? repeats : root["repeats"].as<int>();
  }
  if (repeats > 0) {
    seeds.clear();
    for (int s = 1; s <= repeats; ++s) seeds.push_back(s);
  }
  if (seeds.empty()) throw CompareConfigError(path + ": seeds: at least one");
  std::set<int> seen;
  for (int s : seeds) {
    if (s < 0) throw CompareConfigError(path + ": seeds: must be >= 0");
    // Each seed is a run folder (seed-N): two equal seeds would run at once in one folder.
    if (!seen.insert(s).second)
      throw CompareConfigError(path + ": seeds: " + std::to_string(s) +
                               " is listed twice (each seed is its own run folder seed-" +
                               std::to_string(s) + ")");
  }
  return seeds;
}

/// The name of a variant or a scenario is a folder under --out (runs/<scenario>/<variant>/):
/// it must be one plain path component, so that no run lands outside --out or in another
/// name's folder. slug() replaces separators but keeps dots, so "." and ".." would still
/// be path steps; separators and NUL are refused too rather than silently renamed.
/// @throws CompareConfigError naming the entry and the name.
std::string checkedFolderName(const YAML::Node& n, const std::string& where) {
  const std::string name = n["name"].as<std::string>();
  std::string why;
  if (name.empty())
    why = "is empty";
  else if (name == "." || name == "..")
    why = "is a path step";
  else if (name.find_first_of(std::string("/\\\0", 3)) != std::string::npos)
    why = "has a '/', '\\' or NUL";
  if (why.empty()) return name;
  std::string shown;
  for (char c : name) shown += c == '\0' ? std::string("\\0") : std::string(1, c);
  throw CompareConfigError(where + ".name = '" + shown + "': " + why +
                           " (a name is a folder under --out: one plain path component)");
}

Variant loadVariant(const YAML::Node& n, const std::string& where) {
  checkKeys(n, {"name", "controller", "kf", "set"}, where);
  if (!n["name"] || !n["controller"])
    throw CompareConfigError(where + ": needs name and controller");
  Variant v;
  v.name = checkedFolderName(n, where);
  v.controller = checkedName<control::ControllerKind>(n["controller"].as<std::string>(),
                                                      where + ".controller");
  if (n["kf"]) v.kf = n["kf"].as<bool>();
  v.sets = stringList(n["set"], where + ".set");
  return v;
}

void loadEnvelope(const YAML::Node& n, Scenario& s, const std::string& where) {
  s.envelope = true;
  s.starts = n["starts"] ? n["starts"].as<int>() : 0;
  if (s.starts < 1 || s.starts > 100000)
    throw CompareConfigError(where + ".starts: an envelope needs 1..100000 starts");
  const YAML::Node r = n["ranges"];
  if (!r) return;
  const std::string at = where + ".ranges";
  checkKeys(r, {"distance", "lateral", "vertical", "yaw_deg", "pixel_noise", "dropout"}, at);
  range(r, "distance", s.ranges.distance, at);
  range(r, "lateral", s.ranges.lateral, at);
  range(r, "vertical", s.ranges.vertical, at);
  range(r, "yaw_deg", s.ranges.yaw_deg, at);
  range(r, "pixel_noise", s.ranges.pixel_noise, at);
  range(r, "dropout", s.ranges.dropout, at);
}

Scenario loadScenario(const YAML::Node& n, const fs::path& base, const std::string& where) {
  checkKeys(n, {"name", "config", "set", "replay", "type", "starts", "ranges"}, where);
  Scenario s;
  if (!n["name"]) throw CompareConfigError(where + ": needs a name");
  s.name = checkedFolderName(n, where);
  if (n["config"]) s.config = resolve(n["config"].as<std::string>(), base);
  if (n["replay"]) s.replay = resolve(n["replay"].as<std::string>(), base);
  s.sets = stringList(n["set"], where + ".set");
  const std::string type = n["type"] ? n["type"].as<std::string>() : "simulate";
  if (type == "envelope") {
    loadEnvelope(n, s, where);
  } else if (type != "simulate") {
    throw CompareConfigError(where + ".type = " + type + ": must be simulate or envelope");
  }
  if (!s.replay.empty() && s.envelope)
    throw CompareConfigError(where + ": a replayed dataset cannot be an envelope");
  return s;
}

/// The entries of list `key` (at least one), each read by `load`; names unique as folders.
template <class T, class Load>
std::vector<T> loadList(const YAML::Node& root, const char* key, const std::string& path,
                        const Load& load) {
  const YAML::Node list = root[key];
  if (!list || !list.IsSequence() || list.size() == 0)
    throw CompareConfigError(path + ": " + key + ": a list of at least one");
  std::vector<T> out;
  std::map<std::string, std::string> folders;  // folder (slug) -> the name that has it
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = path + ": " + key + "[" + std::to_string(i) + "]";
    T item = load(list[i], where);
    const std::string folder = detail::slug(item.name);
    const auto [it, fresh] = folders.emplace(folder, item.name);
    if (!fresh && it->second == item.name)
      throw CompareConfigError(where + ".name = '" + item.name + "': used twice");
    if (!fresh)
      throw CompareConfigError(where + ".name = '" + item.name + "': used twice as the folder '" +
                               folder + "' (also '" + it->second + "')");
    out.push_back(std::move(item));
  }
  return out;
}

YAML::Node parseRoot(const std::string& text, const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(path + ": not YAML (" + std::string(e.what()) + ")");
  }
  if (!root.IsMap())
    throw CompareConfigError(path + ": must be a mapping (variants, scenarios, ...)");
  return root;
}

}  // namespace

CompareConfig loadCompareConfig(const std::string& path, int repeats) {
  CompareConfig c;
  try {
    c.text = detail::readText(path);
  } catch (const std::runtime_error&) {
    throw CompareConfigError(path + ": cannot read the compare config");
  }
  const YAML::Node root = parseRoot(c.text, path);
  const fs::path base = fs::path(path).parent_path();
  try {
    checkKeys(root, {"variants", "scenarios", "seeds", "repeats", "camera_mode", "envelope_seed"},
              path);
    if (root["camera_mode"])
      c.camera_mode = checkedName<sim::CameraMode>(root["camera_mode"].as<std::string>(),
                                                   path + ": camera_mode");
    if (root["envelope_seed"]) c.envelope_seed = root["envelope_seed"].as<uint64_t>();
    c.seeds = loadSeeds(root, repeats, path);
    c.variants = loadList<Variant>(root, "variants", path, loadVariant);
    c.scenarios = loadList<Scenario>(root, "scenarios", path,
                                     [&](const YAML::Node& n, const std::string& where) {
                                       return loadScenario(n, base, where);
                                     });
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(path + ": " + e.what());
  }
  return c;
}

}  // namespace tcmpc::compare
