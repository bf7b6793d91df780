// image_bench: the image path of the rendered camera (docs/results.md), per
// 640x480 frame, on the frames of a real flight (default gate scenario, TC-MPC + KF,
// seed 1, rendered with the default sensor noise and exposure changes):
//
//   BM_Render            Renderer::render at the flight's camera poses (MRPT, EGL, llvmpipe)
//   BM_DetectFullFrame   TagDetector::detect on the whole image (no prediction)
//   BM_DetectRoi         TagDetector::detect with the previous frame's corners as the
//                        prediction (what simulate does); counter roi = share found in it
//   BM_Features          FeatureModel::measure + inputInteraction on the detected corners
//   BM_RenderDetectFeatures  the three in a row, as one simulated frame costs them
//
// The images and poses are recorded once, untimed, by flying the closed loop; the
// environment variable IMAGE_BENCH_SET adds config overrides (space-separated key=value).

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cstdlib>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "tcmpc/common/geometry.h"
#include "tcmpc/config/config.h"
#include "tcmpc/detection/detector.h"
#include "tcmpc/features/features.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/render/renderer.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sim/simulator.h"

namespace {

using namespace tcmpc;

struct Flight {
  config::AppConfig cfg;
  features::CameraMount mount;
  std::vector<vpImage<unsigned char>> images;
  std::vector<Eigen::Matrix3d> w_R_c;
  std::vector<Eigen::Vector3d> w_p_c;
  std::vector<std::optional<features::Corners>> corners;  // detected, px
};

const Flight& flight() {
  static const Flight f = [] {
    Flight r;
    std::vector<std::string> sets = {"sim.duration=10", "mission.enabled=false"};
    // IMAGE_BENCH_SET="sim.render.noise_std=0 detection.quad_decimate=4": more overrides.
    if (const char* extra = std::getenv("IMAGE_BENCH_SET")) {
      std::istringstream in(extra);
      for (std::string s; in >> s;) sets.push_back(s);
    }
    r.cfg = config::loadConfig("", sets);
    const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(r.cfg);
    r.mount = ps.mount;
    sim::Simulator simulator = runner::makeSimulator(r.cfg, ps.mount);
    pipeline::Pipeline pipeline(ps);
    detection::TagDetector detector(r.cfg.detection, r.cfg.target.tag_id);
    std::optional<features::Corners> last;
    const double ts = r.cfg.control.ts;
    for (int k = 0; k < static_cast<int>(r.cfg.sim.duration / ts); ++k) {
      const sim::SimFrame frame = simulator.capture();
      const detection::Detection d = detector.detect(*frame.image, last);
      pipeline::Observation obs = runner::observe(frame);
      obs.detected = d.found;
      obs.pixels = d.pixels;
      if (d.found) last = d.pixels;
      r.images.push_back(*frame.image);
      r.corners.push_back(d.found ? std::optional<features::Corners>(d.pixels) : std::nullopt);
      const Eigen::Matrix3d w_R_b =
          common::rotationFromRpy(frame.truth.roll, frame.truth.pitch, frame.truth.yaw);
      r.w_R_c.push_back(w_R_b * r.mount.b_R_c);
      r.w_p_c.push_back(frame.truth.p + w_R_b * r.mount.b_t_c);
      simulator.apply(pipeline.step(obs).u, ts);
    }
    return r;
  }();
  return f;
}

render::Renderer& renderer() {
  static render::Renderer r(sim::Simulator::sceneFor(flight().cfg.sim, flight().cfg.target,
                                                     runner::tagPattern(flight().cfg)),
                            flight().cfg.camera.intrinsics);
  return r;
}

void BM_Render(benchmark::State& state) {
  const Flight& f = flight();
  render::Renderer& r = renderer();
  vpImage<unsigned char> out;
  size_t k = 0;
  for (auto _ : state) {
    r.render(f.w_R_c[k], f.w_p_c[k], &out);
    benchmark::DoNotOptimize(out.bitmap);
    k = (k + 1) % f.images.size();
  }
}
BENCHMARK(BM_Render)->Unit(benchmark::kMillisecond);

void BM_DetectFullFrame(benchmark::State& state) {
  const Flight& f = flight();
  detection::TagDetector detector(f.cfg.detection, f.cfg.target.tag_id);
  size_t k = 0, found = 0, n = 0;
  for (auto _ : state) {
    found += detector.detect(f.images[k]).found;
    ++n;
    k = (k + 1) % f.images.size();
  }
  state.counters["found"] = static_cast<double>(found) / static_cast<double>(n);
}
BENCHMARK(BM_DetectFullFrame)->Unit(benchmark::kMillisecond);

void BM_DetectRoi(benchmark::State& state) {
  const Flight& f = flight();
  detection::TagDetector detector(f.cfg.detection, f.cfg.target.tag_id);
  size_t k = 1, roi = 0, found = 0, n = 0;
  for (auto _ : state) {
    const detection::Detection d = detector.detect(f.images[k], f.corners[k - 1]);
    roi += d.source == detection::Source::kRoi;
    found += d.found;
    ++n;
    k = k + 1 < f.images.size() ? k + 1 : 1;
  }
  state.counters["roi"] = static_cast<double>(roi) / static_cast<double>(n);
  state.counters["found"] = static_cast<double>(found) / static_cast<double>(n);
}
BENCHMARK(BM_DetectRoi)->Unit(benchmark::kMillisecond);

void BM_Features(benchmark::State& state) {
  const Flight& f = flight();
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(f.cfg);
  const features::FeatureModel model(ps.features, ps.mount, ps.desired);
  std::vector<features::Corners> normalized;
  for (const auto& c : f.corners)
    if (c) normalized.push_back(features::toNormalized(*c, ps.intrinsics));
  size_t k = 0;
  for (auto _ : state) {
    const auto m = model.measure(normalized[k]);
    benchmark::DoNotOptimize(m);
    k = (k + 1) % normalized.size();
  }
}
BENCHMARK(BM_Features)->Unit(benchmark::kMillisecond);

void BM_RenderDetectFeatures(benchmark::State& state) {
  const Flight& f = flight();
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(f.cfg);
  const features::FeatureModel model(ps.features, ps.mount, ps.desired);
  detection::TagDetector detector(f.cfg.detection, f.cfg.target.tag_id);
  render::Renderer& r = renderer();
  vpImage<unsigned char> out;
  size_t k = 1;
  for (auto _ : state) {
    r.render(f.w_R_c[k], f.w_p_c[k], &out);
    const detection::Detection d = detector.detect(out, f.corners[k - 1]);
    if (d.found) {
      const auto m = model.measure(features::toNormalized(d.pixels, ps.intrinsics));
      benchmark::DoNotOptimize(m);
    }
    k = k + 1 < f.images.size() ? k + 1 : 1;
  }
}
BENCHMARK(BM_RenderDetectFeatures)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
