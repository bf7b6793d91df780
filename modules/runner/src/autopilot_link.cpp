#include "tcmpc/runner/autopilot_link.h"

#include <algorithm>
#include <cmath>
#include <iostream>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/runner/stats.h"

namespace tcmpc::runner {

AutopilotLink::AutopilotLink(const mavlink::SessionSettings& settings, const std::string& url,
                             bool arm, bool dry_run, bool quiet)
    : url_(url), arm_(arm), dry_run_(dry_run) {
  std::function<void(const std::string&)> report;
  if (!quiet) report = [](const std::string& e) { std::cerr << "px4: " << e << "\n"; };
  client_ = std::make_unique<mavlink::OffboardClient>(settings, url, arm, dry_run, report);
}

void AutopilotLink::start() { client_->start(); }

LinkRow AutopilotLink::send(const Eigen::Vector4d& u, double capture_s, double processing_s,
                            bool attitude) {
  LinkRow row;
  row.valid = true;
  row.attitude = attitude;
  attitude_frames_ += attitude;
  row.image_age_ms = (processing_s - capture_s) * 1e3;
  const std::optional<double> left = client_->sendCommand(u);
  if (left) {
    row.sent = true;
    row.latency_ms = (*left - capture_s) * 1e3;
    latency_ms_.push_back(row.latency_ms);
  }
  age_ms_.push_back(row.image_age_ms);
  return row;
}

std::optional<std::array<double, 2>> AutopilotLink::attitudeAt(double capture_s) const {
  return client_->attitudeAt(capture_s);
}

bool AutopilotLink::failed() const { return client_->fault() != mavlink::SessionFault::kNone; }

std::string AutopilotLink::faultText() const { return client_->faultText(); }

void AutopilotLink::stop() { client_->stop(); }

void AutopilotLink::fill(LinkSummary* s, bool timing) const {
  const mavlink::ClientStats st = client_->stats();
  s->used = true;
  s->url = dry_run_ ? "" : url_;
  s->dry_run = dry_run_;
  s->arm = arm_;
  s->state = common::enumName(client_->state());
  s->fault = client_->faultText();
  s->offboard = st.session.heartbeats_offboard > 0;  // what the autopilot said
  s->heartbeats_sent = st.session.heartbeats_sent;
  s->setpoints_sent = st.session.setpoints_sent;
  s->zero_setpoints_stale = st.session.zero_setpoints_stale;
  s->commands_sent = st.session.commands_sent;
  s->send_errors = st.send_errors;
  s->frames_heard = st.parser.frames_ok;
  s->crc_errors = st.parser.crc_errors;
  if (timing && !latency_ms_.empty()) {
    s->latency_ms_median = percentile(latency_ms_, 0.5);
    s->latency_ms_p99 = percentile(latency_ms_, 0.99);
    s->latency_ms_max = *std::max_element(latency_ms_.begin(), latency_ms_.end());
  }
  if (timing && !age_ms_.empty()) s->image_age_ms_median = percentile(age_ms_, 0.5);
  s->frames_dropped = dropped_;
  s->frames_with_attitude = attitude_frames_;
}

LinkRow LinkPlant::apply(const Eigen::Vector4d& u, const FeedFrame& f, bool attitude) {
  const double capture = std::isfinite(f.capture_s) ? f.capture_s : f.arrival_s;
  return link_.send(u, capture, f.arrival_s, attitude);
}

std::string LinkPlant::fault() const { return link_.failed() ? link_.faultText() : ""; }

}  // namespace tcmpc::runner
