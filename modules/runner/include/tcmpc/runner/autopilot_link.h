// The front ends' side of the PX4 link (live, replay --px4): the offboard client, each
// frame's command handed to it with its capture time, and the link's figures for
// steps.csv (LinkRow) and summary.json (LinkSummary).
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tcmpc/mavlink/client.h"
#include "tcmpc/runner/frame_loop.h"
#include "tcmpc/runner/records.h"
#include "tcmpc/runner/summary.h"

namespace tcmpc::runner {

class AutopilotLink {
 public:
  /// @param url udp://HOST:PORT, or empty with dry_run.
  /// @param quiet false: the session's news goes to stderr as "px4: ...".
  /// @throws std::invalid_argument for a bad URL, mavlink::LinkError without a socket.
  AutopilotLink(const mavlink::SessionSettings& settings, const std::string& url, bool arm,
                bool dry_run, bool quiet);
  /// Starts streaming and waits for the autopilot. @throws mavlink::LinkError (exit 4).
  void start();
  /// This frame's command leaves now. @param capture_s the image's capture time and
  /// @param processing_s when the pipeline started on it (steady clock, s).
  LinkRow send(const Eigen::Vector4d& u, double capture_s, double processing_s, bool attitude);
  /// Roll and pitch at a capture time from ATTITUDE (nullopt: none there).
  std::optional<std::array<double, 2>> attitudeAt(double capture_s) const;
  /// The link has ended on a fault (silent autopilot, refusal): the run must stop.
  bool failed() const;
  std::string faultText() const;
  /// Zero velocity for px4.stop_hold_s (unless the link failed), then the thread ends.
  void stop();
  /// The link's figures; latencies only with timing.
  void fill(LinkSummary* s, bool timing) const;
  void countDropped(int n) { dropped_ += n; }

 private:
  std::unique_ptr<mavlink::OffboardClient> client_;
  std::string url_;
  bool arm_, dry_run_;
  std::vector<double> latency_ms_, age_ms_;
  int attitude_frames_{0};
  int dropped_{0};
};

/// The PX4 link of live and replay --px4 as the loop's plant.
class LinkPlant final : public Plant {
 public:
  explicit LinkPlant(AutopilotLink& link) : link_(link) {}
  /// The setpoint leaves now; its latency counts from the capture (the arrival when the
  /// capture time is unknown, as for a recording's frames).
  LinkRow apply(const Eigen::Vector4d& u, const FeedFrame& f, bool attitude) override;
  std::string fault() const override;

 private:
  AutopilotLink& link_;
};

}  // namespace tcmpc::runner
