// The application's whole configuration: built-in defaults, then a YAML file, then
// `--set key=value` overrides; unknown keys and broken rules are errors that name the key.
#pragma once

#include <Eigen/Core>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/common/params.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/control/limiter.h"
#include "tcmpc/estimation/kalman_filter.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/metrics/metrics.h"
#include "tcmpc/sim/simulator.h"

namespace tcmpc::config {

/// Config section `camera`: intrinsics (or a ViSP camera XML file) and the mount.
struct CameraSettings {
  features::CameraIntrinsics intrinsics{};
  std::string calibration_file{};          // ViSP XML (vpXmlParserCamera); overrides px..v0 if set
  std::string calibration_name{"Camera"};  // camera name inside the XML file
  features::MountKind mount{features::MountKind::kForward};
  Eigen::Vector3d mount_offset{0.1, 0.0, 0.0};  // camera origin in the body frame (FRD), m

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    features::CameraIntrinsics::fields(s.intrinsics, v);  // px..height at camera level
    v({"calibration_file", "", Rule::any()}, s.calibration_file);
    v({"calibration_name", "", Rule::any()}, s.calibration_name);
    v({"mount", "", Rule::any()}, s.mount);
    v({"mount_offset", "m", Rule::any()}, s.mount_offset);
  }
};

/// Config section `kf`: whether the pipeline runs the filter, and the filter's settings
/// (at the same level, so the keys read kf.enabled, kf.model, ...).
struct KfSection {
  /// false = the paper's baselines (raw measurements, hover on a missing one).
  bool enabled{true};
  estimation::KfSettings filter{};

  template <class S, class V>
  static void fields(S& s, V& v) {
    v({"enabled", "", common::Rule::any()}, s.enabled);
    estimation::KfSettings::fields(s.filter, v);
  }
};

struct AppConfig {
  CameraSettings camera{};
  features::TargetSettings target{};
  features::FeatureSettings features{};
  control::ControlSettings control{};
  control::LimiterSettings limiter{};
  KfSection kf{};
  metrics::MetricsSettings metrics{};
  sim::SimSettings sim{};

  template <class S, class V>
  static void fields(S& s, V& v) {
    v.section("camera", s.camera);
    v.section("target", s.target);
    v.section("features", s.features);
    v.section("control", s.control);
    v.section("limiter", s.limiter);
    v.section("kf", s.kf);
    v.section("metrics", s.metrics);
    v.section("sim", s.sim);
  }
};

/// A configuration the user must fix: every message names the key (and value and rule).
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(const std::vector<std::string>& messages);
  const std::vector<std::string>& messages() const { return messages_; }

 private:
  std::vector<std::string> messages_;
};

/// Loads defaults <- file (if non-empty) <- overrides ("a.b.c=value", value parsed as
/// YAML, so lists are "[1, 2, 3, 4]"), validates, and applies the camera XML file.
/// @throws ConfigError listing every problem found.
AppConfig loadConfig(const std::string& file, const std::vector<std::string>& overrides);

/// The effective configuration as YAML text (what `config.yaml` of a run contains).
std::string toYaml(const AppConfig& config);

/// Reads intrinsics from a ViSP camera XML file (perspective model without distortion).
/// @throws ConfigError naming the file and camera when it cannot be read.
features::CameraIntrinsics loadCameraXml(const std::string& file, const std::string& name,
                                         int width, int height);

}  // namespace tcmpc::config
