#include "tcmpc/sitl/sitl.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "tcmpc/mavlink/client.h"
#include "tcmpc/mavlink/session.h"

namespace tcmpc::sitl {
namespace px4 = mavlink::px4;

namespace {

double now() { return mavlink::OffboardClient::now(); }

constexpr double kAttitudePeriod = 0.02;  // s: ATTITUDE at 50 Hz
constexpr double kPositionPeriod = 1.0 / 30.0;
constexpr double kHeartbeatPeriod = 1.0;
constexpr double kOffboardLoss = 1.0;    // s: PX4 COM_OF_LOSS_T
constexpr double kStreamRequired = 0.5;  // s: OFFBOARD needs a setpoint this recent

}  // namespace

SimWorld::SimWorld(sim::Simulator simulator, double t0) : sim_(std::move(simulator)), t0_(t0) {}

void SimWorld::advance(double t) {
  const double target = t - t0_;
  if (!(target > t_ + 1e-6)) return;
  if (!ned_) {
    sim_.apply(u_, target - t_);
    t_ = target;
    return;
  }
  // A NED setpoint: the yaw-frame command the quadrotor model takes follows the yaw.
  constexpr double kChunk = 0.002;  // s
  while (target > t_ + 1e-9) {
    const double d = std::min(kChunk, target - t_);
    const double c = std::cos(sim_.state().yaw), s = std::sin(sim_.state().yaw);
    const Eigen::Vector4d u(c * u_[0] + s * u_[1], -s * u_[0] + c * u_[1], u_[2], u_[3]);
    sim_.apply(u, d);
    t_ += d;
  }
  t_ = target;
}

void SimWorld::command(const Eigen::Vector4d& u, double t) {
  std::lock_guard<std::mutex> lock(m_);
  advance(t);
  u_ = u;
  ned_ = false;
}

void SimWorld::commandNed(const Eigen::Vector4d& v, double t) {
  std::lock_guard<std::mutex> lock(m_);
  advance(t);
  u_ = v;
  ned_ = true;
}

sim::SimFrame SimWorld::capture(double t) {
  std::lock_guard<std::mutex> lock(m_);
  advance(t);
  sim::SimFrame f = sim_.capture();
  last_truth_ = f.truth;
  return f;
}

sim::Truth SimWorld::truth(double t) {
  std::lock_guard<std::mutex> lock(m_);
  advance(t);
  sim::Truth tr = last_truth_;
  const sim::QuadState& s = sim_.state();
  tr.p = s.p;
  tr.yaw = s.yaw;
  tr.roll = s.roll;
  tr.pitch = s.pitch;
  tr.yaw_rate = s.yaw_rate;
  tr.v_body = sim_.bodyVelocity();
  return tr;
}

FakeAutopilot::FakeAutopilot(SimWorld* world, const mavlink::UdpEndpoint& listen,
                             const Behaviour& b, uint64_t seed)
    : world_(world), b_(b), socket_(mavlink::UdpSocket::bound(listen)), rng_(seed) {
  port_ = socket_.localPort();
}

FakeAutopilot::~FakeAutopilot() { stop(); }

void FakeAutopilot::start() {
  t_start_ = now();
  thread_ = std::thread([this] { run(); });
}

void FakeAutopilot::stop() {
  quit_.store(true);
  if (thread_.joinable()) thread_.join();
}

template <class Msg>
void FakeAutopilot::sendMsg(const Msg& m) {
  std::array<uint8_t, mavlink::kMaxFrameLen> frame{};
  std::size_t n = mavlink::encode(m, seq_++, 1, 1, frame);
  std::vector<uint8_t> out;
  if (b_.garbage) {
    // Junk before the frame (a stray v1 start byte among it), and every 10th frame with a
    // broken CRC: the listener must find every good frame behind them.
    std::uniform_int_distribution<int> len(1, 12), byte(0, 255);
    const int k = len(rng_);
    for (int i = 0; i < k; ++i) out.push_back(static_cast<uint8_t>(byte(rng_)));
    out.push_back(mavlink::kStxV1);
    if (++frames_out_ % 10 == 0) {
      std::vector<uint8_t> bad(frame.begin(), frame.begin() + n);
      bad[n - 1] ^= 0x5A;
      out.insert(out.end(), bad.begin(), bad.end());
    }
  }
  out.insert(out.end(), frame.begin(), frame.begin() + n);
  socket_.send(out.data(), out.size());
}

void FakeAutopilot::handle(const mavlink::Frame& f, double t) {
  if (const auto hb = mavlink::decodeHeartbeat(f)) {
    heartbeats_.push_back(t);
    if (!heard_) next_hb_ = t;  // answer the first one at once, then at 1 Hz
    heard_ = true;
    return;
  }
  if (const auto sp = mavlink::decodeSetPositionTargetLocalNed(f)) {
    ReceivedSetpoint r;
    r.t = t;
    r.sp = *sp;
    if (first_setpoint_t_ < 0.0) first_setpoint_t_ = t;
    last_setpoint_t_ = t;
    if (world_) {
      const sim::Truth tr = world_->truth(t);
      r.attitude = mavlink::Euler{tr.roll, tr.pitch, tr.yaw};
    }
    r.flown = px4VelocitySetpoint(*sp, r.attitude);
    r.followed = r.flown && custom_mode_ == px4::kCustomModeOffboard && armed_;
    if (r.followed) {
      u_ = *r.flown;
      if (world_) world_->commandNed(u_, t);
    }
    setpoints_.push_back(r);
    return;
  }
  if (const auto c = mavlink::decodeCommandLong(f)) {
    commands_.push_back(*c);
    command_times_.push_back(t);
    mavlink::CommandAck ack;
    ack.command = c->command;
    ack.target_system = f.sysid;
    ack.target_component = f.compid;
    if (c->command == px4::kCmdDoSetMode) {
      const bool offboard = c->param2 == px4::kMainModeOffboard;
      if (b_.reject_offboard && offboard) {
        ack.result = 2;  // denied
      } else if (offboard && t - last_setpoint_t_ > kStreamRequired) {
        ack.result = 1;  // temporarily rejected: no setpoint stream (PX4's rule)
      } else {
        ack.result = px4::kResultAccepted;
        custom_mode_ = static_cast<uint32_t>(c->param2) << 16;
      }
    } else if (c->command == px4::kCmdArmDisarm) {
      armed_ = c->param1 > 0.5f;
      ack.result = px4::kResultAccepted;
    } else {
      ack.result = 3;  // unsupported
    }
    if (t - t_start_ < b_.silent_after_s) sendMsg(ack);
  }
}

void FakeAutopilot::run() {
  std::array<uint8_t, 2048> buf{};
  next_hb_ = t_start_;
  double next_att = t_start_, next_pos = t_start_;
  while (!quit_.load()) {
    const double t = now();
    {
      std::lock_guard<std::mutex> lock(m_);
      // The pilot's switch, and PX4's offboard-loss failsafe.
      if (first_setpoint_t_ >= 0.0 && t - first_setpoint_t_ >= b_.pilot_offboard_s &&
          custom_mode_ != px4::kCustomModeOffboard && std::isfinite(b_.pilot_offboard_s)) {
        custom_mode_ = px4::kCustomModeOffboard;
        b_.pilot_offboard_s = std::numeric_limits<double>::infinity();  // once
      }
      if (custom_mode_ == px4::kCustomModeOffboard && t - last_setpoint_t_ > kOffboardLoss) {
        custom_mode_ = 3u << 16;  // POSCTL: hold
        u_.setZero();
        if (world_) world_->command(u_, t);
      }
      const bool talking = heard_ && t - t_start_ < b_.silent_after_s;
      const uint32_t boot_ms =
          static_cast<uint32_t>(std::lround((t - t_start_ + boot_offset_s_) * 1000.0));
      if (t >= next_hb_) {
        next_hb_ += kHeartbeatPeriod;
        if (talking) {
          mavlink::Heartbeat h;
          h.type = px4::kTypeQuadrotor;
          h.autopilot = px4::kAutopilotPx4;
          h.base_mode = static_cast<uint8_t>(0x01 | (armed_ ? px4::kBaseModeArmed : 0));
          h.custom_mode = custom_mode_;
          h.system_status = px4::kStateActive;
          sendMsg(h);
        }
      }
      if (t >= next_att || t >= next_pos) {
        sim::Truth s;
        if (world_) s = world_->truth(t);
        if (t >= next_att) {
          next_att += kAttitudePeriod;
          if (talking) {
            mavlink::Attitude a;
            a.time_boot_ms = boot_ms;
            a.roll = static_cast<float>(s.roll);
            a.pitch = static_cast<float>(s.pitch);
            a.yaw = static_cast<float>(s.yaw);
            a.yawspeed = static_cast<float>(s.yaw_rate);
            sendMsg(a);
          }
        }
        if (t >= next_pos) {
          next_pos += kPositionPeriod;
          if (talking) {
            mavlink::LocalPositionNed p;
            p.time_boot_ms = boot_ms;
            p.x = static_cast<float>(s.p.x());
            p.y = static_cast<float>(s.p.y());
            p.z = static_cast<float>(s.p.z());
            sendMsg(p);
          }
        }
      }
    }
    double due;
    {
      std::lock_guard<std::mutex> lock(m_);
      due = std::min({next_hb_, next_att, next_pos});
    }
    const int wait_ms = static_cast<int>(std::clamp(std::ceil((due - now()) * 1000.0), 0.0, 5.0));
    std::size_t n = socket_.receive(buf.data(), buf.size(), wait_ms);
    while (n > 0) {
      const double tr = now();
      {
        std::lock_guard<std::mutex> lock(m_);
        for (const mavlink::Frame& f : parser_.feed(buf.data(), n)) handle(f, tr);
      }
      n = socket_.receive(buf.data(), buf.size(), 0);
    }
  }
}

std::vector<ReceivedSetpoint> FakeAutopilot::setpoints() const {
  std::lock_guard<std::mutex> lock(m_);
  return setpoints_;
}
std::vector<mavlink::CommandLong> FakeAutopilot::commands() const {
  std::lock_guard<std::mutex> lock(m_);
  return commands_;
}
std::vector<double> FakeAutopilot::heartbeatTimes() const {
  std::lock_guard<std::mutex> lock(m_);
  return heartbeats_;
}
std::vector<double> FakeAutopilot::commandTimes() const {
  std::lock_guard<std::mutex> lock(m_);
  return command_times_;
}
bool FakeAutopilot::offboard() const {
  std::lock_guard<std::mutex> lock(m_);
  return custom_mode_ == px4::kCustomModeOffboard;
}
mavlink::ParserStats FakeAutopilot::parserStats() const {
  std::lock_guard<std::mutex> lock(m_);
  return parser_.stats();
}

SimCamera::SimCamera(SimWorld& world, double period_s, const Behaviour& b, int width, int height,
                     uint64_t seed)
    : world_(world), period_(period_s), b_(b), width_(width), height_(height), rng_(seed) {
  next_t_ = world_.t0() + period_;
}

double SimCamera::drawDelay() {
  if (!(b_.delay_max_s > b_.delay_min_s)) return b_.delay_min_s;
  return std::uniform_real_distribution<double>(b_.delay_min_s, b_.delay_max_s)(rng_);
}

replay::SourceFrame SimCamera::captureAt(double due) {
  const double rel = due - world_.t0();
  if (rel >= b_.stall_from_s && rel < b_.stall_to_s) {
    // The camera stalls: no image, as a V4L2 source says when its timeout passes.
    replay::SourceFrame none;
    none.index = index_;
    none.name = "frame " + std::to_string(index_);
    none.error = "no frame (simulated camera stall)";
    none.timeout = true;
    return none;
  }
  const auto t0 = std::chrono::steady_clock::now();
  sim::SimFrame f = world_.capture(due);
  replay::SourceFrame out;
  out.index = index_++;
  out.t = rel;
  out.capture_s = due;
  out.name = "frame " + std::to_string(out.index);
  if (!f.image) {
    out.ok = false;
    out.error = "the simulator rendered no image (geometric camera mode)";
    return out;
  }
  out.ok = true;
  out.image = *f.image;
  out.decode_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::optional<replay::SourceFrame> SimCamera::next() {
  const auto sleepUntil = [](double t) {
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, t - now())));
  };
  for (;;) {
    // Deliver the oldest frame in flight unless the next capture comes first: it must be
    // rendered at its own instant (the world moves on).
    if (!in_flight_.empty() && in_flight_.front().deliver_s <= next_t_) {
      sleepUntil(in_flight_.front().deliver_s);
      replay::SourceFrame out = std::move(in_flight_.front().frame);
      in_flight_.pop_front();
      return out;
    }
    const double due = next_t_;
    next_t_ += period_;
    if (due < now() - period_) continue;  // fell behind: drop, as a real camera would
    sleepUntil(due);
    replay::SourceFrame f = captureAt(due);
    // A stall's timeout says nothing came: it is not delayed, only kept in order.
    double deliver = f.timeout ? due : due + drawDelay();
    if (!in_flight_.empty()) deliver = std::max(deliver, in_flight_.back().deliver_s);
    in_flight_.push_back({deliver, std::move(f)});
  }
}

std::string SimCamera::describe() const {
  std::ostringstream os;
  os << "sim:// rendered camera " << width_ << "x" << height_ << " at " << 1.0 / period_
     << " frames/s";
  return os.str();
}

}  // namespace tcmpc::sitl
