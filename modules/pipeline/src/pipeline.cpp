#include "tcmpc/pipeline/pipeline.h"

namespace tcmpc::pipeline {

Pipeline::Pipeline(const PipelineSettings& settings)
    : settings_(settings),
      model_(settings.features, settings.mount, settings.desired),
      controller_(control::makeController(settings.control)) {}

StepRecord Pipeline::step(const Observation& obs) {
  StepRecord r;
  r.t = obs.t;
  r.frame = frame_++;

  std::optional<features::Measurement> m;
  if (obs.detected) {
    features::Corners c = features::toNormalized(obs.pixels, settings_.intrinsics);
    if (settings_.features.virtual_camera && obs.have_attitude)
      c = features::levelCorners(c, obs.roll, obs.pitch, settings_.mount);
    m = model_.measure(c);
    if (!m) r.fault = "degenerate corner polygon";
  }

  if (m) {
    r.detected = true;
    r.servoing = true;
    r.q = m->q;
    r.e = model_.error(m->q);
    r.e_norm = r.e.norm();
    r.control = controller_->update({r.e, model_.inputInteraction(*m)});
    r.u_raw = r.control.u;
    const control::LimitedCommand lim = control::limitCommand(r.u_raw, settings_.limiter);
    r.u = lim.u;
    r.limited = lim.scaled;
    if (lim.fault) r.fault = lim.reason;
  } else {
    // No measurement and no estimator: hover, and start the controller afresh when the
    // target comes back (its warm start belongs to a situation that no longer holds).
    r.hover = true;
    controller_->reset();
  }
  return r;
}

}  // namespace tcmpc::pipeline
