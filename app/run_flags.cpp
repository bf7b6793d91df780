#include "run_flags.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include "failure.h"
#include "tcmpc/common/enum_names.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/features/target.h"
#include "tcmpc/runner/stop.h"

namespace tcmpc::cli {

void RunFlags::add(CLI::App& cmd, const std::string& default_out) {
  out = default_out;
  config_option = cmd.add_option(
      "--config", config_file, "YAML config file layered over the built-in defaults (see config/)");
  cmd.add_option("--controller", controller,
                 "Control law: ibvs | mpc (no constraints) | mpc1 (input bounds) | mpc2 (input "
                 "and state bounds) | tcmpc (mpc2 + terminal constraint and cost). "
                 "Default: control.controller")
      ->check(CLI::IsMember(common::enumNames<control::ControllerKind>()));
  cmd.add_option("--target", target,
                 "What the camera servos on: apriltag (the tag's corners) | gate (the inner "
                 "corners of the gate's opening, found without a marker). Default: target.kind")
      ->check(CLI::IsMember(common::enumNames<features::TargetKind>()));
  CLI::Option* on = cmd.add_flag(
      "--kf", kf_on, "Run the Kalman filter on the features: coast through lost frames (default)");
  CLI::Option* off = cmd.add_flag(
      "--no-kf", kf_off, "No filter (paper baselines): raw features, hover on a lost frame");
  on->excludes(off);
  cmd.add_option("--set", sets,
                 "Override one config key, e.g. --set control.mpc.horizon=20 or "
                 "--set control.mpc.q=[10,10,10,10] (repeatable)");
  out_option = cmd.add_option("--out", out, "Output folder, created if missing")
                   ->capture_default_str();
  cmd.add_flag("--no-timing", no_timing,
               "Write measured times (solves, detection, latency) as 0 so that repeated runs "
               "give byte-identical files");
  cmd.add_flag("--quiet,-q", quiet, "Print nothing on success");
}

void RunFlags::check() const {
  requireNonEmpty("--out", out, true, "must name a folder");
  requireNonEmpty("--config", config_file, config_option->count() > 0);
}

std::vector<std::string> RunFlags::overrides() const {
  std::vector<std::string> s = sets;
  if (!controller.empty()) s.push_back("control.controller=" + controller);
  if (!target.empty()) s.push_back("target.kind=" + target);
  if (kf_on) s.push_back("kf.enabled=true");
  if (kf_off) s.push_back("kf.enabled=false");
  return s;
}

runner::RunOptions RunFlags::runOptions() const {
  runner::RunOptions opt;
  opt.out_dir = out;
  opt.record_timing = !no_timing;
  opt.stop = &runner::installStopHandlers();
  opt.resources = resources ? resources->get() : nullptr;
  opt.inputs.push_back(config_file);  // the run's outputs may never overwrite it
  return opt;
}

void noteFailedRun(const runner::RunOptions& options, const runner::RunSummary& identity,
                   std::exception_ptr error) {
  const Failure f = describe(error);
  std::string why;
  for (const std::string& line : f.lines) {
    if (!why.empty()) why += "; ";
    why += line;
  }
  engine().record_failed_run(options.out_dir, options.inputs, identity, why,
                             f.exit == common::Exit::kUsage);
}

std::string exact(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

config::AppConfig loadWithCamera(const std::string& config_file, std::vector<std::string> sets,
                                 const std::string& camera) {
  const std::string ext = std::filesystem::path(camera).extension().string();
  if (ext == ".xml") sets.push_back("camera.calibration_file=" + camera);
  config::AppConfig cfg = config::loadConfig(config_file, sets);
  if (!camera.empty() && ext != ".xml") cfg.camera = config::loadConfig(camera, {}).camera;
  return cfg;
}

}  // namespace tcmpc::cli
