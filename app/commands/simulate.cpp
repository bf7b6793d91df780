// tcmpc-ibvs simulate: fly the simulated quadrotor and write the run folder.
#include "tcmpc/runner/simulate.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "../commands.h"
#include "../engine.h"
#include "../failure.h"
#include "../printers.h"
#include "../run_flags.h"
#include "tcmpc/common/enum_names.h"

namespace tcmpc::cli {

namespace {

using common::Exit;

struct SimulateArgs {
  RunFlags run;
  std::optional<int> seed;
  std::optional<double> duration;
  std::string camera_mode;
  std::string dump_qp;
  CLI::Option* dump_option{nullptr};
  bool save_images{false};
};

/// --seed, --duration and --camera-mode as config keys, after the shared flags' keys.
std::vector<std::string> overrides(const SimulateArgs& a) {
  std::vector<std::string> sets = a.run.overrides();
  if (a.seed) sets.push_back("sim.seed=" + std::to_string(*a.seed));
  if (a.duration) sets.push_back("sim.duration=" + exact(*a.duration));
  if (!a.camera_mode.empty()) sets.push_back("sim.camera_mode=" + a.camera_mode);
  return sets;
}

int runSimulate(const SimulateArgs& a) {
  a.run.check();
  requireNonEmpty("--dump-qp", a.dump_qp, a.dump_option->count() > 0);
  const config::AppConfig cfg = config::loadConfig(a.run.config_file, overrides(a));
  if (a.save_images && cfg.sim.camera_mode != sim::CameraMode::kRender)
    throw common::Error(common::ErrorKind::kUsage,
                        "--save-images: the geometric camera makes no images (it projects the "
                        "corners); use --camera-mode render");
  runner::RunOptions opt = a.run.runOptions();
  opt.dump_qp = a.dump_qp;
  opt.save_images = a.save_images;
  // Progress on a terminal only (scripts and tests read a clean stderr), for runs that
  // take more than a moment: long ones, or rendered ones (a few ms per frame).
  const bool slow = cfg.sim.duration >= 30.0 || cfg.sim.camera_mode == sim::CameraMode::kRender;
  if (!a.run.quiet && slow && isatty(fileno(stderr))) {
    opt.progress = [](double t, double total) {
      std::fprintf(stderr, "\r  simulated %.0f / %.0f s (at most; the mission may end it sooner)",
                   t, total);
    };
  }
  opt.inputs.push_back(cfg.camera.calibration_file);
  const runner::RunSummary summary = recordingFailure(
      opt, engine().simulation_identity(cfg), [&] { return engine().run_simulation(cfg, opt); });
  if (opt.progress) std::fprintf(stderr, "\r\033[K");  // clear the progress line
  if (!a.run.quiet) printSummary(summary, a.run.out, a.save_images);
  if (summary.interrupted) {
    std::cerr << "interrupted: commanded hover, flushed " << a.run.out
              << " (summary.json marked interrupted)\n";
    return common::exitCode(Exit::kInterrupted);
  }
  if (!summary.abort_reason.empty()) {
    std::cerr << "error: " << summary.abort_reason << " (run stopped; " << a.run.out
              << "/summary.json has abort_reason)\n";
    return common::exitCode(Exit::kUsage);
  }
  return common::exitCode(Exit::kOk);
}

}  // namespace

Command addSimulate(CLI::App& app, EngineResources* resources) {
  auto a = std::make_shared<SimulateArgs>();
  a->run.resources = resources;
  CLI::App* sim = app.add_subcommand(
      "simulate",
      "Fly the simulated quadrotor to the AprilTag and write config.yaml, steps.csv and "
      "summary.json to --out.");
  a->run.add(*sim, "runs/simulate");
  sim->add_option("--seed", a->seed, "Seed of the simulator's random generator (integer >= 0)");
  sim->add_option("--duration", a->duration, "Simulated time, s (default sim.duration = 20)");
  sim->add_option(
         "--camera-mode", a->camera_mode,
         "render (default): draw each camera image (MRPT, offscreen through EGL: no display "
         "needed) and find the tag with ViSP's AprilTag detector; geometric: project the tag "
         "corners directly (about 10x faster, for Monte Carlo sweeps; no image effects)")
      ->check(CLI::IsMember(common::enumNames<sim::CameraMode>()));
  a->dump_option = sim->add_option(
      "--dump-qp", a->dump_qp, "Write every QP solved as one JSON object per line to this file");
  sim->add_flag("--save-images", a->save_images,
                "Store every camera image (render mode) as a PNG in DIR/run_Images, referenced "
                "from DIR/run.rawlog (MRPT CObservationImage with the intrinsics), for replay");
  return {sim, [a] { return runSimulate(*a); }};
}

}  // namespace tcmpc::cli
