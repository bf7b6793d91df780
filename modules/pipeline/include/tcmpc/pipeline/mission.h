// The mission around the servoing (the paper's experiment): acquire (hover until
// the tag is seen; with mission.search_yaw_rate, turn to look for it) -> servo -> traverse (once |e| < threshold has held for hold_s, fly
// forward through the gate at a set speed, holding the alignment the servoing reached)
// -> done (hover). With a downward camera there is no gate: done follows the hold. A course
// of several gates repeats acquire -> servo -> traverse for each gate in turn.
#pragma once

#include <array>
#include <cmath>
#include <optional>

#include "tcmpc/common/enum_names.h"
#include "tcmpc/common/params.h"
#include "tcmpc/features/features.h"
#include "tcmpc/pipeline/pipeline.h"

namespace tcmpc::pipeline {

/// Config section `mission`.
struct MissionSettings {
  bool enabled{true};             // false: servo for the whole run (no traverse, no done)
  double threshold{0.1};          // |e| below which the servoing counts as converged
  double hold_s{1.0};             // how long it must stay below before the traverse, s
  double traverse_speed{0.5};     // forward speed through the gate, m/s, (0, 2]
  double traverse_distance{0.7};  // distance flown forward from the converged pose, m: the
                                  // default pose is 1 m before the tag, the default gate
                                  // 0.6 m before it, so 0.7 m clears the gate plane by the
                                  // vehicle's size and stops 0.3 m before the tag board
  double gate_traverse_distance{2.9};  // the same with target.kind = gate, m: the default
                                       // pose is target.gate_distance = 2.5 m before the
                                       // opening (camera; the body 0.1 m further back), so
                                       // 2.9 m passes the gate plane by 0.3 m
  double done_hover_s{1.5};       // a simulation goes on hovering this long after done (the
                                  // vehicle coasts on after the last traverse command), s
  /// Search: after search_after_s of acquiring with nothing in view, turn at this yaw
  /// rate (rad/s; 0: hover and wait) in arcs that widen by kSearchArcStep each time the
  /// turn reverses (+30 deg, then -60, +90, ... about the start heading), until the
  /// controller runs.
  double search_yaw_rate{0.0};
  double search_after_s{0.5};
  /// true: the same search in the servo phase, once the filter has declared the target
  /// lost (kf.max_coast_s without an accepted detection), turning first toward the side of
  /// the image where the last estimate had it. Off by default: on sim_course.yaml it made
  /// the gate detector's runs worse (docs/course.md).
  bool search_when_lost{false};

  template <class S, class V>
  static void fields(S& s, V& v) {
    using common::Rule;
    v({"enabled", "", Rule::any()}, s.enabled);
    v({"threshold", "", Rule::gt(0)}, s.threshold);
    v({"hold_s", "s", Rule::range(0, 3600)}, s.hold_s);
    v({"traverse_speed", "m/s", Rule::range(1e-3, 2)}, s.traverse_speed);
    v({"traverse_distance", "m", Rule::range(0, 100)}, s.traverse_distance);
    v({"gate_traverse_distance", "m", Rule::range(0, 100)}, s.gate_traverse_distance);
    v({"done_hover_s", "s", Rule::range(0, 3600)}, s.done_hover_s);
    v({"search_yaw_rate", "rad/s", Rule::range(0, 2)}, s.search_yaw_rate);
    v({"search_after_s", "s", Rule::range(0, 3600)}, s.search_after_s);
    v({"search_when_lost", "", Rule::any()}, s.search_when_lost);
  }
};

/// The mission settings for a target: with a gate, traverse_distance is
/// gate_traverse_distance (the servoing stops farther from a gate than from a tag).
inline MissionSettings missionFor(MissionSettings m, bool gate_target) {
  if (gate_target) m.traverse_distance = m.gate_traverse_distance;
  return m;
}

/// How much wider each arc of the search is than the one before, rad (30 deg).
constexpr double kSearchArcStep = 0.5235987755982988;

class Mission {
 public:
  /// @param ts frame period, s (> 0). The traverse flies settings.traverse_distance (the
  /// caller passes gate_traverse_distance there for a gate target: missionFor()).
  /// @param gates gates of the course (>= 1): after each traverse but the last the mission
  /// acquires the next gate (gate() moves on) instead of being done.
  Mission(const MissionSettings& settings, features::MountKind mount, double ts, int gates = 1);

  /// Decides this frame's phase from the pipeline's record and, while traversing or done,
  /// replaces its command (the traverse speed forward; hover). Sets r.phase.
  void update(StepRecord& r);

  Phase phase() const { return phase_; }
  bool done() const { return phase_ == Phase::kDone; }
  /// Done, and hovered for done_hover_s since: a simulation may end.
  bool finished(double t) const {
    return done() && t >= *starts_[3] + settings_.done_hover_s - 1e-9;
  }
  /// When each phase first began (s), in Phase order; empty for phases not reached.
  const std::array<std::optional<double>, 4>& phaseStarts() const { return starts_; }
  /// The gate of the course the mission is on (0 first).
  int gate() const { return gate_; }
  /// True once after update() moved on to the next gate: the caller retargets the camera
  /// (and forgets the old gate's estimate) before the next frame.
  bool takeGateChange() {
    const bool changed = gate_changed_;
    gate_changed_ = false;
    return changed;
  }
  /// Where the course says the current gate is, as a yaw from the heading the last gate
  /// was flown through (rad, + right): the search turns that way first, up to
  /// kSearchArcStep past it, before it reverses and widens as usual.
  void setSearchBearing(double bearing) {
    search_dir_ = bearing < 0.0 ? -1.0 : 1.0;
    search_arc_ = std::abs(bearing) + kSearchArcStep;
  }

 private:
  void enter(Phase p, double t);
  /// The traverse of a gate that is not the last one ended: acquire the next.
  void nextGate(double t);
  /// Servo: remembers where the estimate has the target and, once it is declared lost,
  /// replaces the hover with the search, toward that side first.
  void searchIfLost(StepRecord& r);
  /// Acquire with nothing in view for search_after_s: this frame's search command.
  void search(StepRecord& r);

  MissionSettings settings_;
  features::MountKind mount_;
  double ts_;
  Phase phase_{Phase::kAcquire};
  std::array<std::optional<double>, 4> starts_{};
  int gates_{1};
  int gate_{0};
  bool gate_changed_{false};
  double acquire_t_{0.0};    // when the acquire of the current gate began
  double held_s_{0.0};       // time |e| has stayed below the threshold
  double travelled_m_{0.0};  // commanded distance of the traverse so far
  // The search: yaw turned from the start heading (commanded, rad), the direction of the
  // turn (+1 / -1) and the arc at which it next reverses (rad).
  double search_yaw_{0.0};
  double search_dir_{1.0};
  double search_arc_{kSearchArcStep};
  double last_target_x_{0.0};  // image x of the target centre (x_n / a_n) last servoed on
  bool lost_search_{false};    // the servo phase's search is on
};

}  // namespace tcmpc::pipeline

namespace tcmpc::common {
template <>
struct EnumTable<pipeline::Phase> {
  using P = pipeline::Phase;
  static constexpr std::array<EnumEntry<P>, 4> entries{{{P::kAcquire, "acquire"},
                                                        {P::kServo, "servo"},
                                                        {P::kTraverse, "traverse"},
                                                        {P::kDone, "done"}}};
};
}  // namespace tcmpc::common
