// Recovery from a start where the tag is outside the visibility window (close, yawed up to
// 40 deg, up to 0.5 m above or below): mpc2 and tcmpc must bring it back smoothly. Figures
// per controller over 20 seeded starts (geometric camera, filter on, mission off):
//   out_of_image  frames after the first 0.3 s with a true corner outside the real image
//   max_dv        largest per-frame change of the commanded (flown) velocity |dv|, m/s,
//                 after the first frame
//   max_dw        the same for the yaw rate, rad/s
//   max_flips     most yaw-rate sign changes in the first second of one flight (through
//                 a dead band of +-0.05 rad/s)
// Prints one line per flight and the totals; scripts/recovery_figures.sh runs it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "flight_harness.h"
#include "tcmpc/control/mpc.h"

namespace tcmpc {
namespace {

namespace tf = testing_flights;
// A yaw-rate sign change counts when the rate goes from above this to below minus this (or
// back): a rate that only wanders about zero while the yaw error settles is not a reversal.
constexpr double kFlipBand = 0.05;  // rad/s

struct Recovery {
  bool outside_at_start{false};  // the first measured view violates the window
  int out_of_image{0};
  double max_dv{0.0}, max_dw{0.0};
  int flips{0};
  int softened{0};
};

// True when the view q puts a corner of the fronto-parallel model outside the window.
bool outsideWindow(const Eigen::Vector4d& q, const control::VisibilityWindow& w) {
  const double s = w.half_extent;
  return q[0] + s > q[2] * w.x_hi || q[0] - s < q[2] * w.x_lo || q[1] + s > q[2] * w.y_hi ||
         q[1] - s < q[2] * w.y_lo;
}

Recovery fly(const config::AppConfig& cfg, const control::VisibilityWindow& window) {
  Recovery out;
  bool first = true;
  Eigen::Vector4d u_last = Eigen::Vector4d::Zero();
  int commands = 0;
  double w_sign = 0.0;
  const double ts = cfg.control.ts;
  tf::fly(cfg, [&](const tf::FrameView& v) {
    const double t = v.index * ts;
    if (first && v.record.servoing) {
      out.outside_at_start = outsideWindow(v.record.q, window);
      first = false;
    }
    if (t > 0.3 && !v.frame.truth.tag_in_fov) ++out.out_of_image;
    if (!v.record.servoing) return;
    out.softened += v.record.control.softened;
    const Eigen::Vector4d u = v.record.u;
    if (commands++ > 0) {
      out.max_dv = std::max(out.max_dv, (u.head<3>() - u_last.head<3>()).norm());
      out.max_dw = std::max(out.max_dw, std::abs(u[3] - u_last[3]));
    }
    if (t < 1.0 && std::abs(u[3]) > kFlipBand) {
      const double sign = u[3] > 0 ? 1.0 : -1.0;
      out.flips += w_sign != 0.0 && sign != w_sign;
      w_sign = sign;
    }
    u_last = u;
  });
  return out;
}

// Starts close to the tag, yawed, above or below it; only those whose first view is outside
// the window count, until `count` of them (seeded: the same starts every run).
std::vector<tf::Start> candidateStarts(unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> d(1.0, 1.8), l(-1.0, 1.0), v(-0.5, 0.5), y(-40.0, 40.0);
  std::vector<tf::Start> out;
  for (int i = 0; i < 200; ++i) {
    tf::Start s;
    s.ahead = d(gen);
    s.right = l(gen);
    s.down = v(gen);
    s.yaw_deg = y(gen);
    out.push_back(s);
  }
  return out;
}

// Extra config overrides from TCMPC_RECOVERY_SET (';'-separated key=value), so that
// scripts/recovery_figures.sh can measure the options on the same starts; unset in ctest.
std::vector<std::string> extraSets() {
  std::vector<std::string> out;
  const char* env = std::getenv("TCMPC_RECOVERY_SET");
  std::string all = env ? env : "";
  for (std::size_t at = 0; at < all.size();) {
    const std::size_t end = std::min(all.find(';', at), all.size());
    if (end > at) out.push_back(all.substr(at, end - at));
    at = end + 1;
  }
  return out;
}

// The rate bound under test: sqrt(3) * 0.115 < 0.2 m/s on |dv| (the limiter's rescaling
// onto its ball is a projection, so it cannot make a step longer), 0.3 rad/s on the yaw rate.
const std::string kRateBound = "control.mpc.du_max=[0.115,0.115,0.115,0.3]";

// The window the starts are chosen with: the moment rows' (config/default.yaml's camera
// and tag, the 40 x 110 px margin), whatever the option flown, so that every option flies
// the same starts.
control::VisibilityWindow defaultWindow() {
  return control::VisibilityWindow::of(control::ImageGeometry{}, Eigen::Vector2d(40.0, 110.0));
}

config::AppConfig flight(const tf::Start& s, const std::string& controller,
                         const std::vector<std::string>& option) {
  std::vector<std::string> sets = s.sets();
  for (const std::string& e : option) sets.push_back(e);
  for (const std::string& e : extraSets()) sets.push_back(e);
  for (const char* k : {"sim.camera_mode=geometric", "mission.enabled=false", "sim.duration=5"})
    sets.push_back(k);
  sets.push_back("control.controller=" + controller);
  return config::loadConfig("", sets);
}

// One option of the recovery table: the config overrides it adds to every flight.
struct Option {
  const char* name;
  std::vector<std::string> sets;
};

// The default formulation without one of its pieces (the paper's is tf::paperFormulation).
const std::string kNoTilt = "control.mpc.tilt_prediction=false";
const std::string kNoBound = "control.mpc.du_max=[0,0,0,0]";

struct Totals {
  int used{0}, out_of_image{0}, max_flips{0};
  double max_dv{0.0}, max_dw{0.0};
};

Totals flyStarts(const char* controller, const Option& o, const control::VisibilityWindow& w) {
  Totals t;
  for (const tf::Start& s : candidateStarts(2102)) {
    if (t.used == 20) break;
    std::vector<std::string> sets = o.sets;
    const config::AppConfig cfg = flight(s, controller, sets);
    const Recovery r = fly(cfg, w);
    if (!r.outside_at_start) continue;
    ++t.used;
    std::printf("%-6s %-22s start [%.2f %.2f %.2f] yaw %6.1f: out %3d  dv %.3f  dw %.3f  "
                "flips %d  softened %d\n",
                controller, o.name, s.ahead, s.right, s.down, s.yaw_deg, r.out_of_image, r.max_dv,
                r.max_dw, r.flips, r.softened);
    t.out_of_image += r.out_of_image;
    t.max_dv = std::max(t.max_dv, r.max_dv);
    t.max_dw = std::max(t.max_dw, r.max_dw);
    t.max_flips = std::max(t.max_flips, r.flips);
  }
  std::printf("%-6s %-22s %d starts: out_of_image %d, max_dv %.3f m/s, max_dw %.3f rad/s, "
              "max_flips %d\n",
              controller, o.name, t.used, t.out_of_image, t.max_dv, t.max_dw, t.max_flips);
  return t;
}

// GIVEN 20 seeded starts with the tag outside the moment rows' window (close, yawed up to 40
// deg, up to 0.5 m above or below), WHEN mpc2 and tcmpc fly them with the defaults (the
// corner rows, the predicted tilt and the rate bound), THEN after the first 0.3 s the tag's four true corners
// never leave the real image, the command changes by at most 0.2 m/s and 0.3 rad/s per
// frame after the first, and the yaw rate changes sign at most twice in the first second;
// with the paper's formulation (bound or not), or without the tilt, the tag leaves the
// image, so the check can tell.
TEST(Recovery, GivenStartsOutsideTheWindowWhenTheCornersAndTheTiltArePredictedThenTheTagStaysInViewAndTheCommandMovesSmoothly) {
  const control::VisibilityWindow w = defaultWindow();
  const Option today{"paper", tf::paperFormulation()},
      today_bound{"paper+bound", tf::paperFormulation({kRateBound})};
  const Option lag_corners{"lag+corners+bound", {kNoTilt}};
  const Option tilt{"lag+corners+tilt", {kNoBound}};
  const Option tilt_bound{"default", {}};
  for (const char* c : {"mpc2", "tcmpc"}) {
    for (const Option& o : {today, today_bound, lag_corners}) {
      const Totals t = flyStarts(c, o, w);
      ASSERT_EQ(t.used, 20) << c << " " << o.name << ": too few starts outside the window";
      EXPECT_GT(t.out_of_image, 0) << c << " " << o.name;
    }
    flyStarts(c, tilt, w);  // printed: what the bound adds
    const Totals t = flyStarts(c, tilt_bound, w);
    ASSERT_EQ(t.used, 20) << c << ": too few starts outside the window";
    EXPECT_EQ(t.out_of_image, 0) << c;
    EXPECT_LE(t.max_dv, 0.2) << c;
    EXPECT_LE(t.max_dw, 0.3 + 1e-6) << c;  // the bound itself, to the QP's tolerance
    EXPECT_LE(t.max_flips, 2) << c;
  }
}

struct Times {
  double convergence{0.0}, settling{0.0};  // worst over the seeds, s
};

Times defaultFlights(const char* name, const std::vector<std::string>& option) {
  const char* cam = std::getenv("TCMPC_RECOVERY_CAMERA");
  Times worst;
  for (int seed = 1; seed <= 5; ++seed) {
    std::vector<std::string> sets = {"mission.enabled=false", "sim.duration=20",
                                     "sim.seed=" + std::to_string(seed),
                                     std::string("sim.camera_mode=") + (cam ? cam : "geometric")};
    for (const std::string& e : option) sets.push_back(e);
    for (const std::string& e : extraSets()) sets.push_back(e);
    runner::RunOptions opt;
    opt.record_timing = false;
    const runner::RunSummary r = runner::runSimulation(config::loadConfig("", sets), opt);
    EXPECT_TRUE(r.convergence_time_s && r.settling_time_s) << "seed " << seed;
    if (!r.convergence_time_s || !r.settling_time_s) return {1e9, 1e9};
    std::printf("default flight %-22s seed %d: convergence %.3f s, settling %.3f s, "
                "rmse_e %.4f, softened %d\n",
                name, seed, *r.convergence_time_s, *r.settling_time_s, r.rmse_error.value_or(-1.0),
                r.softened_steps);
    worst.convergence = std::max(worst.convergence, *r.convergence_time_s);
    worst.settling = std::max(worst.settling, *r.settling_time_s);
  }
  return worst;
}

// GIVEN the default flight (tcmpc with the filter, mission off, 20 s, seeds 1-5; camera
// mode from TCMPC_RECOVERY_CAMERA, geometric unless set), WHEN flown with the defaults (the
// corner rows, the predicted tilt and the rate bound), THEN its worst convergence and
// settling times are within 10 % of the paper's formulation's (integrator, moment rows, no
// bound): keeping the tag in view from hard starts does not cost the nominal flight its speed.
TEST(Recovery, GivenTheDefaultFlightWhenTheCornersAndTheTiltArePredictedThenItConvergesAndSettlesAsFast) {
  const Times today = defaultFlights("paper", tf::paperFormulation());
  const Times held = defaultFlights("default", {});
  std::printf("default flight: worst convergence %.3f s paper, %.3f s default; settling "
              "%.3f s paper, %.3f s default\n",
              today.convergence, held.convergence, today.settling, held.settling);
  EXPECT_LE(held.convergence, 1.1 * today.convergence);
  EXPECT_LE(held.settling, 1.1 * today.settling);
}

}  // namespace
}  // namespace tcmpc
