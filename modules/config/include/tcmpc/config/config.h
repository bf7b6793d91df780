// The application's whole configuration: built-in defaults, then a YAML file, then
// `--set key=value` overrides; unknown keys and broken rules are errors that name the key.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/common/params.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/control/limiter.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/estimation/kalman_filter.h"
#include "tcmpc/features/features.h"
#include "tcmpc/features/target.h"
#include "tcmpc/mavlink/session.h"
#include "tcmpc/metrics/metrics.h"
#include "tcmpc/pipeline/mission.h"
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
  pipeline::MissionSettings mission{};
  detection::DetectorSettings detection{};
  mavlink::SessionSettings px4{};  // the offboard link (live, replay --px4)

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
    v.section("detection", s.detection);
    v.section("mission", s.mission);
    v.section("px4", s.px4);
  }
};

/// A configuration the user must fix: every message names the key (and value and rule).
/// The CLI exits 2.
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(const std::vector<std::string>& messages);
  const std::vector<std::string>& messages() const { return messages_; }

 private:
  std::vector<std::string> messages_;
};

/// An input file the run needs cannot be read as what it should be (missing, a folder,
/// unreadable, not a ViSP camera XML file); the message names the key and the file. The
/// CLI exits 3 ("bad input"), as for a camera that cannot be opened. A file that reads but
/// holds a value breaking a rule is a ConfigError instead.
class InputFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Most frames one run may have (sim.duration / control.ts). The run keeps about 100
/// bytes per frame in memory and writes about 450 bytes per frame to steps.csv, at about
/// 85 us per frame (tcmpc, N = 10): 1e7 frames is ~1 GB of memory, ~4.5 GB of steps.csv
/// and ~15 min. It admits every sim.duration up to its limit of 86400 s at a control rate
/// of up to 100 Hz, and rejects what could only exhaust memory or run for days
/// (control.ts = 1e-4 s for 86400 s is 8.6e8 frames).
constexpr double kMaxFrames = 1e7;

/// Largest --config file read, bytes: a configuration is a few kB (default.yaml ~2 kB);
/// this stops `--config /dev/zero` or a wrong multi-GB file before it fills memory.
constexpr std::size_t kMaxConfigBytes = 1 << 20;

/// Loads defaults <- file (if non-empty) <- overrides ("a.b.c=value", value parsed as
/// YAML, so lists are "[1, 2, 3, 4]"), validates every field rule and the rules that span
/// keys (frame count, physics step stability, the desired view), and applies the camera
/// XML file. The file must be UTF-8 YAML text (a UTF-8 BOM is allowed), one document
/// whose top level is a mapping of sections, with string keys, each key once.
/// @throws ConfigError listing every problem found (CLI exit 2).
/// @throws InputFileError if camera.calibration_file cannot be read (CLI exit 3).
AppConfig loadConfig(const std::string& file, const std::vector<std::string>& overrides);

/// The effective configuration as YAML text (what `config.yaml` of a run contains).
std::string toYaml(const AppConfig& config);

/// Reads intrinsics from a ViSP camera XML file (the perspective model with distortion when
/// the camera has one, its kdu correcting the corners; else the one without)
/// and checks them with the rules of the `camera` keys (px, py in [10, 1e5], finite u0,
/// v0). ViSP's console output during the parse is captured, never printed.
/// @throws InputFileError naming the file when it is missing, a folder, empty, or holds
///   no camera ViSP can read (not XML, or no <camera> element with a <name>).
/// @throws ConfigError naming the file, the camera and the field when the file reads but
///   has no camera `name` at width x height, or a value breaks a rule.
features::CameraIntrinsics loadCameraXml(const std::string& file, const std::string& name,
                                         int width, int height);

}  // namespace tcmpc::config
