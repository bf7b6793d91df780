#include "tcmpc/config/config.h"

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpXmlParserCamera.h>

#include <fstream>
#include <sstream>

#include "tcmpc/config/yaml_visitors.h"

namespace tcmpc::config {
namespace {

std::string joinLines(const std::vector<std::string>& m) {
  std::string s;
  for (const auto& line : m) s += (s.empty() ? "" : "\n") + line;
  return s;
}

/// Sets node[a][b][c] = YAML::Load(value) for "a.b.c=value".
void applyOverride(YAML::Node& root, const std::string& assignment,
                   std::vector<std::string>* errors) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    errors->push_back("--set '" + assignment + "': expected key=value");
    return;
  }
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    errors->push_back("--set " + key + ": cannot parse value '" + text + "'");
    return;
  }
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) parts.push_back(p);
  // Walk by re-assignment: yaml-cpp nodes are handles into the same tree.
  std::vector<YAML::Node> path{root};
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = path.back()[parts[i]];
    if (next.IsDefined() && !next.IsMap() && !next.IsNull()) {
      errors->push_back("--set " + key + ": '" + parts[i] + "' is not a section");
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

}  // namespace

ConfigError::ConfigError(const std::vector<std::string>& messages)
    : std::runtime_error(joinLines(messages)), messages_(messages) {}

AppConfig loadConfig(const std::string& file, const std::vector<std::string>& overrides) {
  std::vector<std::string> errors;
  YAML::Node root(YAML::NodeType::Map);
  if (!file.empty()) {
    std::ifstream in(file);
    if (!in) throw ConfigError({"--config " + file + ": cannot open the file"});
    try {
      root = YAML::Load(in);
    } catch (const YAML::Exception& e) {
      throw ConfigError({"--config " + file + ": not valid YAML (" + e.msg + " at line " +
                         std::to_string(e.mark.line + 1) + ")"});
    }
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  }
  for (const auto& o : overrides) applyOverride(root, o, &errors);
  if (!errors.empty()) throw ConfigError(errors);

  AppConfig cfg;
  YamlReader reader(root, "", &errors);
  common::visit(cfg, reader);
  reader.finish();
  if (!errors.empty()) throw ConfigError(errors);

  errors = common::validate(cfg);
  if (cfg.kf.filter.max_coast_s > 0.0 && cfg.kf.filter.max_coast_s < cfg.control.ts) {
    errors.push_back("kf.max_coast_s = " + std::to_string(cfg.kf.filter.max_coast_s) +
                     ": must be 0 or at least one control period (control.ts = " +
                     std::to_string(cfg.control.ts) + " s)");
  }
  if (!errors.empty()) throw ConfigError(errors);

  if (!cfg.camera.calibration_file.empty()) {
    cfg.camera.intrinsics =
        loadCameraXml(cfg.camera.calibration_file, cfg.camera.calibration_name,
                      cfg.camera.intrinsics.width, cfg.camera.intrinsics.height);
  }
  // The goal must be a view the camera can have: the desired tag inside the image.
  const features::Desired desired = features::desiredFor(cfg.target, cfg.camera.mount);
  const features::Corners px = features::toPixels(desired.corners, cfg.camera.intrinsics);
  if (!features::insideImage(px, cfg.camera.intrinsics)) {
    std::ostringstream os;
    os << "target.desired_distance = " << cfg.target.desired_distance
       << ": the desired view of the " << cfg.target.tag_size << " m tag (offset "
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

features::CameraIntrinsics loadCameraXml(const std::string& file, const std::string& name,
                                         int width, int height) {
  std::ifstream probe(file);
  if (!probe) throw ConfigError({"camera.calibration_file = '" + file + "': cannot open the file"});
  vpCameraParameters cam;
  vpXmlParserCamera parser;
  int status = vpXmlParserCamera::SEQUENCE_ERROR;
  try {
    status = parser.parse(cam, file, name, vpCameraParameters::perspectiveProjWithoutDistortion,
                          static_cast<unsigned>(width), static_cast<unsigned>(height));
  } catch (const std::exception& e) {
    throw ConfigError({"camera.calibration_file = '" + file + "': " + e.what()});
  }
  if (status != vpXmlParserCamera::SEQUENCE_OK) {
    throw ConfigError({"camera.calibration_file = '" + file + "': no camera '" + name +
                       "' with a perspective model without distortion at " + std::to_string(width) +
                       "x" + std::to_string(height)});
  }
  features::CameraIntrinsics k;
  k.px = cam.get_px();
  k.py = cam.get_py();
  k.u0 = cam.get_u0();
  k.v0 = cam.get_v0();
  k.width = width;
  k.height = height;
  return k;
}

}  // namespace tcmpc::config
