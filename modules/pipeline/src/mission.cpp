#include "tcmpc/pipeline/mission.h"

#include <stdexcept>

namespace tcmpc::pipeline {

Mission::Mission(const MissionSettings& settings, features::MountKind mount, double ts,
                 int gates)
    : settings_(settings), mount_(mount), ts_(ts), gates_(gates) {
  if (!(ts > 0.0)) throw std::invalid_argument("mission: the frame period must be > 0");
  if (gates < 1) throw std::invalid_argument("mission: a course needs at least one gate");
}

void Mission::enter(Phase p, double t) {
  phase_ = p;
  // The first gate's phase times: the later gates' acquire, servo and traverse follow.
  if (!starts_[static_cast<size_t>(p)]) starts_[static_cast<size_t>(p)] = t;
}

void Mission::nextGate(double t) {
  ++gate_;
  gate_changed_ = true;
  enter(Phase::kAcquire, t);
  acquire_t_ = t;
  held_s_ = 0.0;
  travelled_m_ = 0.0;
  search_yaw_ = 0.0;
  search_dir_ = 1.0;
  search_arc_ = kSearchArcStep;
}

void Mission::search(StepRecord& r) {
  r.u = Eigen::Vector4d(0.0, 0.0, 0.0, search_dir_ * settings_.search_yaw_rate);
  r.hover = false;
  search_yaw_ += search_dir_ * settings_.search_yaw_rate * ts_;
  if (search_dir_ * search_yaw_ >= search_arc_ - 1e-12) {
    search_dir_ = -search_dir_;
    search_arc_ += kSearchArcStep;
  }
}

void Mission::searchIfLost(StepRecord& r) {
  if (r.servoing && r.q[2] > 0.0) last_target_x_ = r.q[0] / r.q[2];
  if (!r.lost || !settings_.search_when_lost || !(settings_.search_yaw_rate > 0.0)) {
    lost_search_ = false;
    return;
  }
  if (!lost_search_) {  // a new search, toward where the target was last estimated
    lost_search_ = true;
    search_yaw_ = 0.0;
    search_dir_ = last_target_x_ < 0.0 ? -1.0 : 1.0;
    search_arc_ = kSearchArcStep;
  }
  search(r);
}

void Mission::update(StepRecord& r) {
  if (!starts_[0]) {
    starts_[0] = r.t;
    acquire_t_ = r.t;
  }
  if (phase_ == Phase::kAcquire && r.servoing) enter(Phase::kServo, r.t);
  if (phase_ == Phase::kAcquire && settings_.search_yaw_rate > 0.0 &&
      r.t - acquire_t_ >= settings_.search_after_s - 1e-9)
    search(r);
  if (phase_ == Phase::kServo) searchIfLost(r);
  if (phase_ == Phase::kServo && settings_.enabled) {
    // Converged by what the vehicle knows (the error the controller used); a coasted
    // frame counts, a hover (no error) resets the hold.
    held_s_ = r.servoing && r.e_norm < settings_.threshold ? held_s_ + ts_ : 0.0;
    if (held_s_ >= settings_.hold_s - 1e-9) {
      enter(mount_ == features::MountKind::kForward && settings_.traverse_distance > 0.0
                ? Phase::kTraverse
                : Phase::kDone,
            r.t);
    }
  }
  if (phase_ == Phase::kTraverse) {
    if (travelled_m_ >= settings_.traverse_distance - 1e-9) {
      if (gate_ + 1 < gates_) {
        nextGate(r.t);
      } else {
        enter(Phase::kDone, r.t);
      }
    } else {
      // Straight ahead along the optical axis (body x for the forward camera): the
      // lateral and vertical velocity loops hold the alignment the servoing reached.
      r.u = Eigen::Vector4d(settings_.traverse_speed, 0.0, 0.0, 0.0);
      r.hover = false;
      travelled_m_ += settings_.traverse_speed * ts_;
    }
  }
  if (phase_ == Phase::kDone) {
    r.u.setZero();
    r.hover = true;
  }
  r.phase = phase_;
}

}  // namespace tcmpc::pipeline
