#include "tcmpc/config/config.h"

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpException.h>
#include <visp3/core/vpXmlParserCamera.h>
#include <yaml-cpp/depthguard.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "tcmpc/config/yaml_visitors.h"

namespace tcmpc::config {
namespace {

namespace fs = std::filesystem;
using common::formatValue;

std::string joinLines(const std::vector<std::string>& m) {
  std::string s;
  for (const auto& line : m) s += (s.empty() ? "" : "\n") + line;
  return s;
}

/// A context number in a message (not the culprit): 6 significant digits.
std::string approx(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

/// Why `file` cannot be opened as a file of `kind` ("a YAML file"): missing, not
/// reachable, or a folder (on Linux an ifstream "opens" a folder and fails on the first
/// read); empty when it can be tried.
std::string unopenable(const std::string& file, const char* kind) {
  std::error_code ec;
  const fs::file_status st = fs::status(file, ec);
  if (ec && ec != std::errc::no_such_file_or_directory)  // e.g. a parent that is a file
    return "cannot open the file (" + ec.message() + ")";
  if (!fs::exists(st)) return "cannot open the file (no such file)";
  if (fs::is_directory(st)) return std::string("is a folder, not ") + kind;
  return {};
}

/// The bytes of --config `file`, at most kMaxConfigBytes + 1 (one more tells "too large").
std::string readConfigBytes(const std::string& file) {
  const std::string where = "--config " + printable(file);
  const std::string problem = unopenable(file, "a YAML file");
  if (!problem.empty()) throw ConfigError({where + ": " + problem});
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ConfigError({where + ": cannot open the file (" + std::strerror(errno) + ")"});
  std::string bytes(kMaxConfigBytes + 1, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (in.bad()) throw ConfigError({where + ": cannot read the file"});
  bytes.resize(static_cast<size_t>(in.gcount()));
  return bytes;
}

/// Empty if `text` is UTF-8 text YAML may hold (tab, LF, CR and printable characters; a
/// leading UTF-8 BOM is allowed), else what is wrong and where.
std::string textProblem(const std::string& text) {
  const auto byte = [&](size_t i) { return static_cast<unsigned char>(text[i]); };
  if (text.size() >= 2 &&
      ((byte(0) == 0xFF && byte(1) == 0xFE) || (byte(0) == 0xFE && byte(1) == 0xFF) ||
       (text.size() >= 4 && byte(0) == 0 && byte(1) == 0 && byte(2) == 0xFE && byte(3) == 0xFF)))
    return "is UTF-16 or UTF-32 text (byte-order mark): save it as UTF-8";
  size_t line = 1, column = 1;
  const auto at = [&](const char* what, unsigned char c) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s 0x%02X at line %zu, column %zu", what, c, line, column);
    return std::string("is not a YAML text file (") + buf + "): a config is UTF-8 text";
  };
  for (size_t i = 0; i < text.size(); ++column) {
    const unsigned char c = byte(i);
    if (c == '\n') {
      ++line;
      column = 0;
      ++i;
      continue;
    }
    if (c < 0x20 && c != '\t' && c != '\r') return at("control byte", c);
    if (c == 0x7F) return at("control byte", c);
    if (c < 0x80) {
      ++i;
      continue;
    }
    const size_t n = utf8SequenceLength(text, i);
    if (n == 0) return at("byte", c);
    i += n;
  }
  return {};
}

/// "a list", "the value '5'": a top-level node that is not a mapping.
std::string kindOf(const YAML::Node& n) {
  if (n.IsSequence()) return "a list " + describeNode(n, 40);
  return "the value " + describeNode(n, 40);
}

/// The collections of a walk, each known by where it starts in the text (an alias is its
/// anchor's own node, so it has the anchor's mark) and told apart by identity, since two
/// collections can start at one place (a flow key at the start of a block mapping).
class NodeSet {
 public:
  bool has(const YAML::Node& n) const {
    const auto range = nodes_.equal_range(n.Mark().pos);
    for (auto it = range.first; it != range.second; ++it)
      if (it->second.is(n)) return true;
    return false;
  }
  void add(const YAML::Node& n) { nodes_.emplace(n.Mark().pos, n); }
  void remove(const YAML::Node& n) {
    const auto range = nodes_.equal_range(n.Mark().pos);
    for (auto it = range.first; it != range.second; ++it)
      if (it->second.is(n)) {
        nodes_.erase(it);
        return;
      }
  }

 private:
  std::multimap<int, YAML::Node> nodes_;
};

/// A node that holds itself: where (dotted path) and the line of the node it repeats.
struct Cycle {
  std::string path;  // "" = none
  int line{-1};      // 0-based, as YAML::Mark
};

/// Where `n` holds itself through an alias. An anchor's own alias inside it
/// (`sim: &s {self: *s}`) makes yaml-cpp build a cycle, which every walk over the tree
/// (the key checks, the readers) would follow until the stack overflows. `open` holds the
/// collections being walked, `done` those walked already, so an alias repeated many times
/// (an alias bomb) is walked once. The depth is the text's nesting, which yaml-cpp's
/// parser bounds.
Cycle recursiveAlias(const YAML::Node& n, const std::string& path, NodeSet* open,
                     NodeSet* done) {
  if (!n.IsMap() && !n.IsSequence()) return {};
  if (open->has(n)) return {path.empty() ? "(the top level)" : path, n.Mark().line};
  if (done->has(n)) return {};
  done->add(n);
  open->add(n);
  Cycle found;
  int index = 0;
  for (auto it = n.begin(); it != n.end() && found.path.empty(); ++it, ++index) {
    if (n.IsSequence()) {
      found = recursiveAlias(*it, path + "[" + std::to_string(index) + "]", open, done);
      continue;
    }
    const std::string key = path.empty() ? keyName(it->first) : path + "." + keyName(it->first);
    found = recursiveAlias(it->first, key, open, done);
    if (found.path.empty()) found = recursiveAlias(it->second, key, open, done);
  }
  open->remove(n);
  return found;
}

/// What is wrong when `n` (a whole document, or a --set value at `path`) holds itself;
/// "" when it does not.
std::string recursiveAliasError(const YAML::Node& n, const std::string& path,
                                const std::string& where, bool with_lines) {
  NodeSet open, done;
  const Cycle c = recursiveAlias(n, path, &open, &done);
  if (c.path.empty()) return {};
  const std::string anchor = with_lines && c.line >= 0
                                 ? " (anchored at line " + std::to_string(c.line + 1) + ")"
                                 : std::string();
  return where + ": '" + printable(c.path) +
         "' is a recursive alias: it repeats a node that holds it" + anchor +
         "; an alias may only repeat a node that is complete before it";
}

/// Every mapping reachable through mappings (the sections) must have string keys, each
/// once: yaml-cpp reads `? [1, 2] : 3` and `{dt: 1, dt: 2}` without complaint, and would
/// throw on the first or silently keep one of the second. `budget` bounds the walk, since
/// aliases can make a small file a huge tree.
void checkKeys(const YAML::Node& map, const std::string& path, const std::string& origin,
               bool with_lines, int* budget, std::vector<std::string>* errors) {
  if (!map.IsMap() || --*budget < 0) return;
  const std::string in = path.empty() ? "at the top level" : "in '" + printable(path) + "'";
  const auto line = [&](const YAML::Node& n) {
    return with_lines && n.Mark().line >= 0 ? "line " + std::to_string(n.Mark().line + 1) + ": "
                                            : std::string();
  };
  std::map<std::string, YAML::Node> seen;
  for (const auto& kv : map) {
    if (!kv.first.IsScalar()) {
      errors->push_back(origin + ": " + line(kv.first) + "key " + printable(keyName(kv.first)) +
                        " " + in + " is not a string: keys are names such as 'sim' or 'dt'");
      continue;
    }
    const std::string key = path.empty() ? kv.first.Scalar() : path + "." + kv.first.Scalar();
    const auto first = seen.find(kv.first.Scalar());
    if (first != seen.end()) {
      const std::string before = line(first->second);
      errors->push_back(
          origin + ": " + line(kv.first) + "'" + printable(key) + "' is given twice" +
          (before.empty() ? "" : " (first at " + before.substr(0, before.size() - 2) + ")") +
          ": give each key once");
      continue;
    }
    seen.emplace(kv.first.Scalar(), kv.first);
    checkKeys(kv.second, key, origin, with_lines, budget, errors);
  }
}

/// The --config file as a YAML mapping, or a ConfigError naming the file and the problem.
YAML::Node loadConfigFile(const std::string& file) {
  const std::string where = "--config " + printable(file);
  const std::string bytes = readConfigBytes(file);
  const std::string problem = textProblem(bytes);
  if (!problem.empty()) throw ConfigError({where + ": " + problem});
  if (bytes.size() > kMaxConfigBytes)
    throw ConfigError({where + ": is larger than " + std::to_string(kMaxConfigBytes >> 20) +
                       " MiB: not a configuration file"});
  std::vector<YAML::Node> docs;
  try {
    docs = YAML::LoadAll(bytes);
  } catch (const YAML::DeepRecursion& e) {
    throw ConfigError({where + ": not valid YAML (nested too deeply, at line " +
                       std::to_string(e.mark.line + 1) + ")"});
  } catch (const YAML::Exception& e) {
    throw ConfigError({where + ": not valid YAML (" + printable(e.msg) + " at line " +
                       std::to_string(e.mark.line + 1) + ")"});
  }
  if (docs.size() > 1)
    throw ConfigError({where + ": holds " + std::to_string(docs.size()) +
                       " YAML documents (separated by '---'): a config is one document"});
  const std::string cycle = docs.empty() ? "" : recursiveAliasError(docs[0], "", where, true);
  if (!cycle.empty()) throw ConfigError({cycle});
  if (docs.empty() || docs[0].IsNull())
    throw ConfigError({where + ": holds no settings (the file is empty or only comments): " +
                       "give at least one section such as 'sim:', or leave --config out"});
  const YAML::Node root = docs[0];
  if (!root.IsMap())
    throw ConfigError({where + ": the top level is " + kindOf(root) +
                       ": it must be a mapping of sections such as 'sim:' and 'control:'"});
  std::vector<std::string> errors;
  int budget = 100000;
  checkKeys(root, "", where, true, &budget, &errors);
  if (!errors.empty()) throw ConfigError(errors);
  return root;
}

/// Sets node[a][b][c] = YAML::Load(value) for "a.b.c=value".
void applyOverride(YAML::Node& root, const std::string& assignment,
                   std::vector<std::string>* errors) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    errors->push_back("--set '" + printable(assignment) + "': expected key=value");
    return;
  }
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  const std::string where = "--set " + printable(assignment);
  std::vector<std::string> parts;
  for (size_t begin = 0;;) {  // split on '.', keeping empty parts ("sim..dt", "sim.")
    const size_t dot = key.find('.', begin);
    parts.push_back(key.substr(begin, dot == std::string::npos ? std::string::npos : dot - begin));
    if (dot == std::string::npos) break;
    begin = dot + 1;
  }
  for (const auto& p : parts)
    if (p.empty()) {
      errors->push_back(where + ": the key has an empty part: keys look like sim.dt");
      return;
    }
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    errors->push_back("--set " + printable(key) + ": cannot parse value '" + printable(text) + "'");
    return;
  }
  const std::string cycle = recursiveAliasError(value, key, where, false);
  if (!cycle.empty()) {
    errors->push_back(cycle);
    return;
  }
  int budget = 100000;
  const size_t before = errors->size();
  checkKeys(value, key, where, false, &budget, errors);
  if (errors->size() != before) return;
  // Walk by re-assignment: yaml-cpp nodes are handles into the same tree.
  std::vector<YAML::Node> path{root};
  std::string walked;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    walked += (i ? "." : "") + parts[i];
    YAML::Node next = path.back()[parts[i]];
    if (next.IsDefined() && !next.IsMap() && !next.IsNull()) {
      errors->push_back(where + ": '" + printable(walked) + "' is " + describeNode(next) +
                        ", not a section, so it has no key '" + printable(parts[i + 1]) + "'");
      return;
    }
    if (!next.IsDefined() || next.IsNull()) {
      path.back()[parts[i]] = YAML::Node(YAML::NodeType::Map);
      next = path.back()[parts[i]];
    }
    path.push_back(next);
  }
  path.back()[parts.back()] = value;
}

/// The principal point must lie in the image: u0 in [0, width], v0 in [0, height] (px).
/// Without this rule a wild u0 (1e308) would surface later as a desired view that "does
/// not fit", blamed on target.desired_distance. `key` names the fields: "camera." for the
/// config's keys, "" for a camera XML's, whose size fields are `size_keys`.
std::vector<std::string> principalPointErrors(const features::CameraIntrinsics& k,
                                              const std::string& key,
                                              const std::string (&size_keys)[2]) {
  std::vector<std::string> errors;
  const auto check = [&](const char* name, double v, int size, const std::string& size_key) {
    if (v >= 0.0 && v <= size) return;
    errors.push_back(key + name + " = " + formatValue(v) + ": must be in [0, " + size_key +
                     " = " + std::to_string(size) + "] (the principal point lies in the image)");
  };
  check("u0", k.u0, k.width, size_keys[0]);
  check("v0", k.v0, k.height, size_keys[1]);
  return errors;
}

/// Rules that span keys of several sections; run once every field holds its own rule.
std::vector<std::string> crossKeyErrors(const AppConfig& cfg) {
  std::vector<std::string> errors;
  if (cfg.camera.calibration_file.empty())  // else the file's u0, v0 replace these
    errors = principalPointErrors(cfg.camera.intrinsics, "camera.",
                                  {"camera.width", "camera.height"});
  const double ts = cfg.control.ts;
  if (cfg.kf.filter.max_coast_s > 0.0 && cfg.kf.filter.max_coast_s < ts) {
    errors.push_back("kf.max_coast_s = " + formatValue(cfg.kf.filter.max_coast_s) +
                     ": must be 0 or at least one control period (control.ts = " + approx(ts) +
                     " s)");
  }
  // Frames: the run loop reserves and keeps one sample per frame (see kMaxFrames).
  const double frames = cfg.sim.duration / ts;
  if (std::lround(frames) < 1) {
    errors.push_back("sim.duration = " + formatValue(cfg.sim.duration) +
                     ": must be at least one control period (control.ts = " + approx(ts) + " s)");
  } else if (frames > kMaxFrames) {
    errors.push_back("sim.duration = " + formatValue(cfg.sim.duration) +
                     " s with control.ts = " + formatValue(ts) + " s is " + approx(frames) +
                     " frames: must be at most 1e+07 frames (memory and time grow with the " +
                     "frame count); shorten sim.duration or lengthen control.ts");
  }
  // The physics must take at least one step per control period: with sim.dt > control.ts
  // the simulator would silently step at control.ts instead.
  if (cfg.sim.dt > ts) {
    errors.push_back("sim.dt = " + formatValue(cfg.sim.dt) + ": must not exceed control.ts = " +
                     formatValue(ts) + " s (the physics steps at least once per control period)");
  }
  // Stability of the physics (sim/quadrotor.cpp): the velocity update is explicit Euler,
  //   v_z <- v_z (1 - (k_z + drag) h) + k_z u_z h        (below the acceleration limit),
  // so (k_z + drag) h must stay below 2 for stability and below 1 for a response without
  // a sign flip every step; the horizontal loop, through the first-order tilt response
  // c = 1 - exp(-h / tau_att) (exact, stable for any tau), has the characteristic
  // polynomial z^2 - (2 - c - D - cK) z + (1 - c)(1 - D) with K = k_xy h, D = drag h, stable
  // iff D < 1 + 1/(1 - c) and cK < (2 - c)(2 - D), which K + D < 1 guarantees. The tau
  // rates need no rule: their discretisation is exact.
  const double h = ts / cfg.sim.physicsSteps(ts);
  const sim::QuadSettings& q = cfg.sim.quad;
  const auto stable = [&](const char* gain_key, double gain) {
    const double rate = gain + q.drag;
    if (rate * h < 1.0) return;
    errors.push_back(std::string("sim.quad.") + gain_key + " = " + formatValue(gain) +
                     ", sim.quad.drag = " + formatValue(q.drag) + ": (" + gain_key +
                     " + drag) * physics step = " + approx(rate) + " 1/s * " + approx(h) +
                     " s = " + approx(rate * h) +
                     ": must be < 1, or the explicit-Euler velocity update rings or "
                     "diverges; lower them or sim.dt (below " +
                     approx(1.0 / rate) + " s)");
  };
  stable("vel_gain_z", q.vel_gain_z);
  stable("vel_gain_xy", q.vel_gain_xy);
  // The traverse command goes through the same safety limit as the controller's.
  if (cfg.mission.traverse_speed > cfg.limiter.max_speed) {
    errors.push_back("mission.traverse_speed = " + formatValue(cfg.mission.traverse_speed) +
                     ": must not exceed limiter.max_speed = " + formatValue(cfg.limiter.max_speed) +
                     " m/s");
  }
  if (cfg.mission.search_yaw_rate > cfg.limiter.max_yaw_rate) {
    errors.push_back("mission.search_yaw_rate = " + formatValue(cfg.mission.search_yaw_rate) +
                     ": must not exceed limiter.max_yaw_rate = " +
                     formatValue(cfg.limiter.max_yaw_rate) + " rad/s");
  }
  return errors;
}

}  // namespace

ConfigError::ConfigError(const std::vector<std::string>& messages)
    : std::runtime_error(joinLines(messages)), messages_(messages) {}

AppConfig loadConfig(const std::string& file, const std::vector<std::string>& overrides) {
  std::vector<std::string> errors;
  YAML::Node root(YAML::NodeType::Map);
  if (!file.empty()) root = loadConfigFile(file);
  for (const auto& o : overrides) applyOverride(root, o, &errors);
  if (!errors.empty()) throw ConfigError(errors);

  AppConfig cfg;
  YamlReader reader(root, "", &errors);
  common::visit(cfg, reader);
  reader.finish();
  if (!errors.empty()) throw ConfigError(errors);

  errors = common::validate(cfg);
  if (errors.empty()) errors = crossKeyErrors(cfg);
  if (!errors.empty()) throw ConfigError(errors);

  if (!cfg.camera.calibration_file.empty()) {
    cfg.camera.intrinsics =
        loadCameraXml(cfg.camera.calibration_file, cfg.camera.calibration_name,
                      cfg.camera.intrinsics.width, cfg.camera.intrinsics.height);
  }
  // The goal must be a view the camera can have: the desired target inside the image.
  const bool gate = cfg.target.gate();
  const std::string size_key = gate ? "target.gate_size" : "target.tag_size";
  const std::string depth_key = gate ? "target.gate_distance" : "target.desired_distance";
  const std::string what = gate ? "gate opening" : "tag";
  const auto target = [&] {
    std::ostringstream os;
    os << size_key << " = " << formatValue(cfg.target.squareSide()) << ", " << depth_key
       << " = " << formatValue(cfg.target.desiredDepth()) << ", target.desired_offset = ["
       << formatValue(cfg.target.desired_offset.x()) << ", "
       << formatValue(cfg.target.desired_offset.y()) << "]";
    return os.str();
  };
  features::Desired desired;
  try {
    desired = features::desiredFor(cfg.target, cfg.camera.mount);
  } catch (const std::invalid_argument& e) {
    throw ConfigError({target() + ": the desired view of the " + what + " is degenerate (" +
                       e.what() + "): the " + what +
                       " must be large enough and near enough to have an image"});
  }
  const features::Corners px = features::toPixels(desired.corners, cfg.camera.intrinsics);
  if (!features::insideImage(px, cfg.camera.intrinsics)) {
    std::ostringstream os;
    os << depth_key << " = " << cfg.target.desiredDepth() << ": the desired view of the "
       << cfg.target.squareSide() << " m " << what << " (offset "
       << cfg.target.desired_offset.x() << ", " << cfg.target.desired_offset.y()
       << " m) does not fit in the " << cfg.camera.intrinsics.width << "x"
       << cfg.camera.intrinsics.height << " image";
    throw ConfigError({os.str()});
  }
  return cfg;
}

std::string toYaml(const AppConfig& config) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  YamlWriter w(&out);
  common::visit(config, w);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

namespace {

/// Captures std::cout and std::cerr while alive and restores them, also when ViSP throws.
/// vpXmlParserCamera (ViSP 3.5) writes `Found camera with name: "N"` to std::cout for every
/// <camera> it reads; its other traces (vpCERROR, vpERROR_TRACE) are compiled out of the
/// Debian build (VP_TRACE undefined: their strings are not in libvisp_core). Nothing it
/// says reaches the user: loadCameraXml reports in its own words. Not thread-safe (the
/// streams are global); configuration is loaded once, before any thread starts.
class ConsoleCapture {
 public:
  ConsoleCapture() : out_(std::cout.rdbuf(text_.rdbuf())), err_(std::cerr.rdbuf(text_.rdbuf())) {}
  ~ConsoleCapture() {
    std::cout.rdbuf(out_);
    std::cerr.rdbuf(err_);
  }
  ConsoleCapture(const ConsoleCapture&) = delete;
  ConsoleCapture& operator=(const ConsoleCapture&) = delete;
  std::string text() const { return text_.str(); }

 private:
  std::ostringstream text_;
  std::streambuf* out_;
  std::streambuf* err_;
};

/// The camera names ViSP announced while parsing (see ConsoleCapture): the only sign,
/// when parse() fails, of whether the file was XML with cameras in it at all.
std::vector<std::string> camerasFound(const std::string& visp_output) {
  std::vector<std::string> names;
  const std::string tag = "Found camera with name: \"";
  for (size_t at = visp_output.find(tag); at != std::string::npos;
       at = visp_output.find(tag, at + 1)) {
    const size_t begin = at + tag.size();
    const size_t end = visp_output.find("\"\n", begin);
    if (end == std::string::npos) break;
    names.push_back(visp_output.substr(begin, end - begin));
  }
  return names;
}

struct XmlParse {
  int status{vpXmlParserCamera::SEQUENCE_ERROR};
  vpCameraParameters cam{};
  unsigned width{0};  // image size of the camera found, px
  unsigned height{0};
  std::vector<std::string> names{};  // cameras ViSP read, matching or not
};

/// vpXmlParserCamera::parse, quiet. width = height = 0 matches any image size.
/// @throws what ViSP throws (vpException when a camera model has px or py = 0).
XmlParse parseQuietly(const std::string& file, const std::string& name, unsigned width,
                      unsigned height,
                      vpCameraParameters::vpCameraParametersProjType model =
                          vpCameraParameters::perspectiveProjWithoutDistortion) {
  XmlParse r;
  vpXmlParserCamera parser;
  ConsoleCapture capture;
  try {
    r.status = parser.parse(r.cam, file, name, model, width, height);
  } catch (...) {
    r.names = camerasFound(capture.text());
    throw;
  }
  r.names = camerasFound(capture.text());
  r.width = parser.getWidth();
  r.height = parser.getHeight();
  return r;
}

/// Why the XML gave no usable camera `name` at width x height: a missing camera, another
/// image size, or no model ViSP reads. @throws InputFileError or ConfigError, always.
[[noreturn]] void throwWhyNotRead(const std::string& file, const std::string& name, int width,
                                  int height, const std::vector<std::string>& names,
                                  const std::string& where, const std::string& camera) {
  if (names.empty())
    throw InputFileError(where + ": not a ViSP camera XML file (no <camera> with a <name> " +
                         "could be read: not XML, or no camera in it)");
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::string found;
    for (const auto& n : names) found += (found.empty() ? "'" : ", '") + printable(n) + "'";
    throw ConfigError({"camera.calibration_name = '" + printable(name) + "': no " + camera +
                       " in " + printable(file) + " (it has " + found + ")"});
  }
  // The camera is there: is it only the image size that differs?
  XmlParse any_size;
  try {
    any_size = parseQuietly(file, name, 0, 0);
  } catch (const std::exception&) {
  }
  if (any_size.status == vpXmlParserCamera::SEQUENCE_OK) {
    if (any_size.width == 0 || any_size.height == 0)
      throw ConfigError({where + ": " + camera +
                         ": image_width x image_height = " + std::to_string(any_size.width) +
                         "x" + std::to_string(any_size.height) + ": must be in [1, 100000]"});
    throw ConfigError({where + ": " + camera + " is calibrated for a " +
                       std::to_string(any_size.width) + "x" + std::to_string(any_size.height) +
                       " image, not camera.width x camera.height = " + std::to_string(width) +
                       "x" + std::to_string(height) + ": set those to the calibration's size"});
  }
  throw ConfigError({where + ": no " + camera +
                     " with a perspectiveProjWithoutDistortion model (type, px, py, u0, v0) " +
                     "at " + std::to_string(width) + "x" + std::to_string(height) +
                     " (or an element ViSP does not know, or more than one such camera)"});
}

/// The same camera with a distortion model (ViSP's calibration writes both): its own
/// px, py, u0, v0 and kdu, which corrects the detected corners. Without one, *k stays the
/// model read without distortion.
void addDistortionModel(const std::string& file, const std::string& name, int width, int height,
                        features::CameraIntrinsics* k) {
  try {
    const XmlParse d =
        parseQuietly(file, name, static_cast<unsigned>(width), static_cast<unsigned>(height),
                     vpCameraParameters::perspectiveProjWithDistortion);
    if (d.status == vpXmlParserCamera::SEQUENCE_OK) {
      k->px = d.cam.get_px();
      k->py = d.cam.get_py();
      k->u0 = d.cam.get_u0();
      k->v0 = d.cam.get_v0();
      k->kdu = d.cam.get_kdu();
    }
  } catch (const std::exception&) {
  }
}

/// The line (1-based) of byte `at` of `text`.
int lineOf(const std::string& text, size_t at) {
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

/// Whether `v` is all of a number: a whole one of pixels (digits) or any (strtod's
/// syntax, nan and inf included: the rules name those).
bool isNumberText(const std::string& v, bool whole) {
  if (v.empty()) return false;
  if (whole) return v.find_first_not_of("0123456789") == std::string::npos && v.size() <= 9;
  char* end = nullptr;
  std::strtod(v.c_str(), &end);
  return end == v.c_str() + v.size();
}

/// The numbers of a camera XML as text, checked before ViSP reads them: it takes "640x"
/// as 640 and "abc" as 0 (atoi, atof), so a typo would pass unseen or be blamed on
/// another field. Every <camera> of the file is checked, as ViSP reads them all.
std::vector<std::string> xmlNumberErrors(const std::string& file, const std::string& where) {
  std::ifstream in(file, std::ios::binary);
  std::string text(kMaxConfigBytes, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<size_t>(in.gcount()));
  struct Field {
    const char* tag;
    bool whole;  // a whole number of pixels
  };
  constexpr Field kFields[] = {{"image_width", true}, {"image_height", true}, {"px", false},
                               {"py", false},         {"u0", false},          {"v0", false},
                               {"kud", false},        {"kdu", false}};
  std::vector<std::string> errors;
  for (const Field& f : kFields) {
    const std::string open = std::string("<") + f.tag + ">", close = std::string("</") + f.tag + ">";
    for (size_t at = text.find(open); at != std::string::npos; at = text.find(open, at + 1)) {
      const size_t begin = at + open.size(), end = text.find(close, begin);
      if (end == std::string::npos) break;  // cut short: ViSP says the file is not XML
      const size_t first = text.find_first_not_of(" \t\r\n", begin);
      const size_t last = text.find_last_not_of(" \t\r\n", end - 1);
      const std::string v =
          first >= end || last < begin ? "" : text.substr(first, last - first + 1);
      if (isNumberText(v, f.whole)) continue;
      errors.push_back(where + ": line " + std::to_string(lineOf(text, at)) + ": " + f.tag +
                       " = '" + printable(v.substr(0, 40)) + "': must be " +
                       (f.whole ? "a whole number of pixels (digits only, at most 9)" : "a number"));
    }
  }
  return errors;
}

}  // namespace

features::CameraIntrinsics loadCameraXml(const std::string& file, const std::string& name,
                                         int width, int height) {
  const std::string where = "camera.calibration_file = '" + printable(file) + "'";
  const std::string camera = "camera '" + printable(name) + "'";
  // Bad input files: exit 3, like a camera that cannot be opened.
  const std::string problem = unopenable(file, "a camera XML file");
  if (!problem.empty()) throw InputFileError(where + ": " + problem);
  {
    std::ifstream probe(file, std::ios::binary);
    if (!probe)
      throw InputFileError(where + ": cannot open the file (" + std::strerror(errno) + ")");
    if (probe.peek() == std::ifstream::traits_type::eof())
      throw InputFileError(where + ": the file is empty, not a camera XML file");
  }
  if (const auto errors = xmlNumberErrors(file, where); !errors.empty()) throw ConfigError(errors);
  XmlParse r;
  try {
    r = parseQuietly(file, name, static_cast<unsigned>(width), static_cast<unsigned>(height));
  } catch (const vpException& e) {
    // initPersProjWithoutDistortion() refuses px or py = 0, which is also what ViSP reads
    // for a value that is not a number; it checks every camera of the file, not only
    // `name`, and its message can name the wrong one of the two.
    if (e.getCode() == vpException::divideByZeroError)
      throw ConfigError({where + ": a camera model has px or py = 0 (or not a number, which " +
                         "ViSP reads as 0): px, py must be in [10, 100000]"});
    throw InputFileError(where + ": ViSP cannot read it (" + printable(e.what()) + ")");
  } catch (const std::exception& e) {
    throw InputFileError(where + ": ViSP cannot read it (" + printable(e.what()) + ")");
  }
  if (r.status != vpXmlParserCamera::SEQUENCE_OK)
    throwWhyNotRead(file, name, width, height, r.names, where, camera);
  features::CameraIntrinsics k;
  k.px = r.cam.get_px();
  k.py = r.cam.get_py();
  k.u0 = r.cam.get_u0();
  k.v0 = r.cam.get_v0();
  k.width = width;
  k.height = height;
  addDistortionModel(file, name, width, height, &k);
  // The same rules as the camera.px..v0 keys, reported against the file.
  std::vector<std::string> errors = common::validate(k);
  if (errors.empty()) errors = principalPointErrors(k, "", {"image_width", "image_height"});
  for (auto& e : errors) e = where + ": " + camera + ": " + e;
  if (!errors.empty()) throw ConfigError(errors);
  return k;
}

}  // namespace tcmpc::config
