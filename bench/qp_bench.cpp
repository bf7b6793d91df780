// qp_bench: speed of the TC-MPC QP on the QPs of a real closed-loop flight
// (docs/results.md, docs/qp.md), against ViSP's vpQuadProg in the same run.
//
// For each horizon N (10, 20, 30) a tcmpc flight is simulated in-process exactly as
// `tcmpc-ibvs simulate --controller tcmpc --camera-mode geometric --seed 1` does (default
// gate scenario, 20 s = 600 frames): Simulator -> Pipeline -> Simulator.
//
//  * tcmpc time: the controller's own QP solve time per frame (ControlOutput::qp_solve_us,
//    i.e. QpSolver::info().solve_time_us, std::chrono::steady_clock around solve(); the
//    hard attempt plus, on a softened frame, the softened solve), so the warm start is
//    exactly the controller's (previous active set shifted by one stage). The flight is
//    deterministic, so it is flown --reps times; each QP's time is its minimum over the
//    repetitions (scheduler and interrupt noise removed), and median / p99 / max are taken
//    over the QPs. Statistics of all samples are printed in a '#' line as well.
//  * vpQuadProg time: one further flight records every QP the controller finally used
//    (Controller::lastQp) and solves it, in order, with vpQuadProg::solveQPi, which keeps
//    its active set between calls (one instance per problem size, hard and softened, as
//    the controller keeps one QpSolver per size). Only the solveQPi call is timed
//    (fromCanonicalCost and the Eigen -> ViSP copies are not). A solve on an instance that
//    has no active set yet is cold (a simplex phase 1, seconds) and is reported apart, not
//    in the median. vpQuadProg is limited to the first --vp-max QPs of each flight and to
//    --vp-budget-s seconds per horizon, to keep the run short; '#' lines say how many.
//    --vp-from K starts it at QP K (the softened first QPs of the default flight take it
//    seconds each; ViSP 3.5's solveQPi can crash in vpMatrix::qrPivot on a QP of a warm
//    sequence: start after it); tcmpc's median over the same QPs is printed for that
//    subset.
//  * Agreement: every vpQuadProg solution is compared with the controller's (max-norm of
//    the difference, objective difference, vpQuadProg's constraint violation).
//
// Output: one line per horizon, exactly
//   tcmpc-qp N=<n> median_us=<x> p99_us=<y> max_us=<z> vpquadprog_median_us=<w> speedup=<w/x>
// preceded by '#' lines with the details.
//
// Usage: qp_bench [--reps R] [--vp-max K] [--vp-from K] [--vp-budget-s S] [--horizons 10,20,30]
//                 [--set key=value]...   (config overrides, e.g. control.mpc.input_set=...)
//                 [--record FILE]        (the first horizon's QPs and solutions, for qp_replay)

#include <visp3/core/vpColVector.h>
#include <visp3/core/vpException.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpQuadProg.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "qp_record.h"
#include "tcmpc/config/config.h"
#include "tcmpc/control/controller.h"
#include "tcmpc/pipeline/pipeline.h"
#include "tcmpc/runner/simulate.h"
#include "tcmpc/sim/simulator.h"

namespace {

using Clock = std::chrono::steady_clock;
using namespace tcmpc;

double microsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// Nearest-rank percentile, the definition summary.json uses (simulate.cpp).
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * v.size())) - 1);
  return v[i];
}

config::AppConfig benchConfig(int horizon, const std::vector<std::string>& extra) {
  std::vector<std::string> sets{"control.controller=tcmpc",
                                "control.mpc.horizon=" + std::to_string(horizon),
                                "sim.camera_mode=geometric", "sim.seed=1", "sim.duration=20"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return config::loadConfig("", sets);
}

struct FrameQp {
  double solve_us{0.0};  // controller's QP time (hard + softened), us
  int iterations{0};
  bool softened{false};
  qp::Status status{qp::Status::kNotRun};
  // The QP finally used (Controller::lastQp): its size says hard or softened; what the
  // frame spent before it (iterations, us) was a failed hard attempt.
  bool used_soft{false};
  int used_iterations{0};
  double used_us{0.0};
  bool used_warm{false};
  int used_active{0};
};

// "hard", "soft" (softened one solved first) or "hard>soft" (a failed hard attempt first).
const char* pathOf(const FrameQp& q) {
  if (!q.used_soft) return "hard";
  return q.solve_us > q.used_us ? "hard>soft" : "soft";
}

// One closed-loop flight, as runSimulation() wires it. on_qp(controller) is called after
// every frame that solved a QP (outside the controller, so it never affects the flight).
template <class OnQp>
std::vector<FrameQp> fly(const config::AppConfig& cfg, OnQp&& on_qp) {
  const pipeline::PipelineSettings ps = runner::pipelineSettingsFor(cfg);
  sim::Simulator simulator = runner::makeSimulator(cfg, ps.mount);
  pipeline::Pipeline pipe(ps);

  const double ts = cfg.control.ts;
  const int frames = static_cast<int>(std::lround(cfg.sim.duration / ts));
  const int hard_vars = 4 * cfg.control.mpc.horizon;
  std::vector<FrameQp> out;
  out.reserve(frames);
  qp::Problem used;
  Eigen::VectorXd x;
  qp::Info info;
  for (int k = 0; k < frames; ++k) {
    const pipeline::StepRecord r = pipe.step(runner::observe(simulator.capture()));
    simulator.apply(r.u, ts);
    if (r.control.has_qp) {
      FrameQp q{r.control.qp_solve_us, r.control.qp_iterations, r.control.softened,
                r.control.qp_status};
      if (pipe.controller().lastQp(&used, &x, &info)) {
        q.used_soft = used.H.rows() > hard_vars;
        q.used_iterations = info.iterations;
        q.used_us = info.solve_time_us;
        q.used_warm = info.warm_started;
        q.used_active = info.active_constraints;
      }
      out.push_back(q);
      on_qp(pipe.controller());
    }
  }
  return out;
}

vpMatrix toVp(const Eigen::MatrixXd& m) {
  vpMatrix v(static_cast<unsigned>(m.rows()), static_cast<unsigned>(m.cols()));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) v[i][j] = m(i, j);
  return v;
}

vpColVector toVp(const Eigen::VectorXd& x) {
  vpColVector v(static_cast<unsigned>(x.size()));
  for (Eigen::Index i = 0; i < x.size(); ++i) v[i] = x[i];
  return v;
}

struct VpResult {
  std::vector<double> warm_us{};  // solveQPi on an instance that had solved before
  std::vector<double> cold_us{};  // first solve of each instance
  int attempted{0};
  int failed{0};  // solveQPi returned false
  int total_qps{0};
  bool budget_hit{false};
  std::vector<double> canonical_us{};  // fromCanonicalCost (not in the solve time)
  double max_dx{0.0};                  // max_k |x_vp - x_tcmpc|_inf
  double max_dx_rel{0.0};              // ... / max(1, |x_tcmpc|_inf)
  double max_dobj_rel{0.0};            // max_k |J_vp - J_tcmpc| / max(1, |J_tcmpc|)
  double max_vp_violation{0.0};        // max_k max_i (G x_vp - w)_i+
  double max_our_violation{0.0};
  int differ_1e6{0};         // QPs with |x_vp - x_tcmpc|_inf > 1e-6 (relative)
  double max_asym{0.0};      // max |H - H'| of the recorded QPs
  std::string last_error{};  // last vpException message, if any
};

struct Options {
  int reps{5};
  int vp_max{600};
  int vp_from{0};  // first QP vpQuadProg solves
  double vp_budget_s{60.0};
  std::vector<int> horizons{10, 20, 30};
  std::vector<std::string> sets{};  // --set key=value, after the bench's own
  std::string record{};             // --record FILE: the QPs of the first horizon's flight
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + ": needs a value");
      return argv[++i];
    };
    if (a == "--reps") {
      o.reps = std::stoi(next());
    } else if (a == "--vp-max") {
      o.vp_max = std::stoi(next());
    } else if (a == "--vp-from") {
      o.vp_from = std::stoi(next());
    } else if (a == "--vp-budget-s") {
      o.vp_budget_s = std::stod(next());
    } else if (a == "--horizons") {
      o.horizons.clear();
      std::stringstream ss(next());
      for (std::string t; std::getline(ss, t, ',');) o.horizons.push_back(std::stoi(t));
    } else if (a == "--set") {
      o.sets.push_back(next());
    } else if (a == "--record") {
      o.record = next();
    } else {
      throw std::invalid_argument(
          "unknown argument " + a +
          " (use --reps R, --vp-max K, --vp-from K, --vp-budget-s S, --horizons a,b, --set "
          "key=value, --record FILE)");
    }
  }
  if (o.reps < 1 || o.vp_max < 0 || o.vp_from < 0 || o.horizons.empty())
    throw std::invalid_argument("--reps >= 1, --vp-max >= 0, --vp-from >= 0, --horizons non-empty");
  return o;
}

// Flies once more and writes every QP the controller finally used, with its solution, to
// `path` in the format of qp_replay (bench/qp_record.h). False if the file cannot be written.
bool recordFlight(const config::AppConfig& cfg, const std::string& path) {
  std::FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr) return false;
  qp::Problem rec;
  Eigen::VectorXd x;
  qp::Info info;
  bool ok = true;
  fly(cfg, [&](const control::Controller& c) {
    if (c.lastQp(&rec, &x, &info)) ok = ok && bench::writeRecordedQp(out, rec, x);
  });
  return std::fclose(out) == 0 && ok;
}

// Flies once more, recording each QP the controller used and solving it with vpQuadProg.
VpResult runVpQuadProg(const config::AppConfig& cfg, const Options& opt) {
  VpResult res;
  std::map<Eigen::Index, vpQuadProg> solvers;  // by problem size: hard and softened
  std::map<Eigen::Index, bool> solved_before;
  qp::Problem rec;
  Eigen::VectorXd rec_x;
  qp::Info rec_info;
  double spent_us = 0.0;
  fly(cfg, [&](const control::Controller& c) {
    if (++res.total_qps <= opt.vp_from) return;
    if (res.attempted >= opt.vp_max) return;
    if (spent_us > opt.vp_budget_s * 1e6) {
      res.budget_hit = true;
      return;
    }
    if (!c.lastQp(&rec, &rec_x, &rec_info)) return;
    const Eigen::Index n = rec.H.rows();
    // The MPC's H is symmetric only to rounding (B'QB blocks); QpSolver reads its lower
    // triangle, fromCanonicalCost insists on exact symmetry: give it the symmetric part.
    const Eigen::MatrixXd Hsym = 0.5 * (rec.H + rec.H.transpose());
    res.max_asym = std::max(res.max_asym, (rec.H - rec.H.transpose()).cwiseAbs().maxCoeff());
    const vpMatrix H = toVp(Hsym), G = toVp(rec.G);
    const vpColVector f = toVp(rec.f), w = toVp(rec.w);
    vpMatrix Q;
    vpColVector r;
    auto t0 = Clock::now();
    try {
      vpQuadProg::fromCanonicalCost(H, f, Q, r);  // |Qx - r|^2 = x'Hx + 2 f'x + const
    } catch (const vpException& e) {
      ++res.attempted;
      ++res.failed;
      res.last_error = e.getStringMessage();
      return;
    }
    res.canonical_us.push_back(microsSince(t0));

    vpQuadProg& qp = solvers[n];
    const bool warm = solved_before[n];
    vpColVector xv(static_cast<unsigned>(n));
    bool ok = false;
    t0 = Clock::now();
    try {
      ok = qp.solveQPi(Q, r, G, w, xv);
    } catch (const vpException& e) {
      res.last_error = e.getStringMessage();
    }
    const double us = microsSince(t0);
    spent_us += us;
    ++res.attempted;
    solved_before[n] = true;
    (warm ? res.warm_us : res.cold_us).push_back(us);
    if (!ok) {
      ++res.failed;
      return;
    }
    Eigen::VectorXd x(n);
    for (Eigen::Index i = 0; i < n; ++i) x[i] = xv[static_cast<unsigned>(i)];
    const double dx = (x - rec_x).lpNorm<Eigen::Infinity>();
    const double scale = std::max(1.0, rec_x.lpNorm<Eigen::Infinity>());
    const double j_vp = 0.5 * x.dot(rec.H * x) + rec.f.dot(x);
    const double j_us = 0.5 * rec_x.dot(rec.H * rec_x) + rec.f.dot(rec_x);
    res.max_dx = std::max(res.max_dx, dx);
    res.max_dx_rel = std::max(res.max_dx_rel, dx / scale);
    res.max_dobj_rel =
        std::max(res.max_dobj_rel, std::abs(j_vp - j_us) / std::max(1.0, std::abs(j_us)));
    res.max_vp_violation =
        std::max(res.max_vp_violation, (rec.G * x - rec.w).cwiseMax(0.0).maxCoeff());
    res.max_our_violation =
        std::max(res.max_our_violation, (rec.G * rec_x - rec.w).cwiseMax(0.0).maxCoeff());
    if (dx / scale > 1e-6) ++res.differ_1e6;
  });
  return res;
}

// What the tail is: the slowest QPs with the path the controller took, the iterations of
// the QP used (and of a failed hard attempt before it), warm or cold, active rows; then the
// paths' counts and the QPs above 50 us.
void printTail(int N, const std::vector<FrameQp>& run, const std::vector<double>& best) {
  const size_t nq = best.size();
  std::vector<size_t> order(nq);
  for (size_t k = 0; k < nq; ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return best[a] > best[b]; });
  std::printf(
      "# N=%d: slowest QPs (index: us, path, iterations [of the failed hard attempt +] of the "
      "QP used, warm/cold, active rows at exit):",
      N);
  for (size_t i = 0; i < std::min<size_t>(12, nq); ++i) {
    const FrameQp& q = run[order[i]];
    std::printf(" %zu: %.1f %s %d%s%d %s %d;", order[i], best[order[i]], pathOf(q),
                q.iterations - q.used_iterations, q.used_soft ? "+" : "=", q.used_iterations,
                q.used_warm ? "warm" : "cold", q.used_active);
  }
  std::printf("\n");
  int above50 = 0, path_count[3] = {0, 0, 0};
  for (size_t k = 0; k < nq; ++k) {
    above50 += best[k] > 50.0;
    const FrameQp& q = run[k];
    ++path_count[!q.used_soft ? 0 : q.solve_us > q.used_us ? 1 : 2];
  }
  std::printf("# N=%d: paths: hard %d, hard>soft %d, soft first %d; QPs above 50 us: %d\n", N,
              path_count[0], path_count[1], path_count[2], above50);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  try {
    opt = parse(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qp_bench: %s\n", e.what());
    return 2;
  }
  const auto t_start = Clock::now();
  std::printf(
      "# qp_bench: tcmpc, geometric camera, default gate scenario, seed 1, 20 s; "
      "tcmpc times = per-QP minimum over %d closed-loop repetitions\n",
      opt.reps);
  for (const std::string& set : opt.sets) std::printf("# --set %s\n", set.c_str());
  for (const int N : opt.horizons) {
    config::AppConfig cfg;
    try {
      cfg = benchConfig(N, opt.sets);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "qp_bench: %s\n", e.what());
      return 2;
    }

    if (!opt.record.empty() && N == opt.horizons.front()) {
      if (!recordFlight(cfg, opt.record)) {
        std::fprintf(stderr, "qp_bench: --record %s: cannot write the file\n", opt.record.c_str());
        return 1;
      }
      std::printf("# N=%d: QPs of the flight written to %s\n", N, opt.record.c_str());
    }
    // Our solver: the controller's own solves, flown reps times.
    std::vector<std::vector<FrameQp>> runs;
    for (int rep = 0; rep < opt.reps; ++rep) runs.push_back(fly(cfg, [](const auto&) {}));
    const size_t nq = runs.front().size();
    bool deterministic = true;
    for (const auto& run : runs) {
      deterministic = deterministic && run.size() == nq;
      for (size_t k = 0; deterministic && k < nq; ++k)
        deterministic = run[k].iterations == runs.front()[k].iterations &&
                        run[k].status == runs.front()[k].status;
    }
    std::vector<double> best(nq, 0.0), all;
    int softened = 0, max_iter = 0, not_solved = 0;
    std::vector<double> iters;
    for (size_t k = 0; k < nq; ++k) {
      double b = runs.front()[k].solve_us;
      for (const auto& run : runs) {
        if (k < run.size()) {
          b = std::min(b, run[k].solve_us);
          all.push_back(run[k].solve_us);
        }
      }
      best[k] = b;
      const FrameQp& q = runs.front()[k];
      softened += q.softened;
      not_solved += q.status != qp::Status::kSolved;
      max_iter = std::max(max_iter, q.iterations);
      iters.push_back(q.iterations);
    }
    const double med = percentile(best, 0.5), p99 = percentile(best, 0.99);
    const double mx = nq ? *std::max_element(best.begin(), best.end()) : std::nan("");

    // vpQuadProg on the same QPs, in the same order.
    const VpResult vp = runVpQuadProg(cfg, opt);
    const double vp_med = percentile(vp.warm_us, 0.5);
    // Our median over the same QPs vpQuadProg timed (warm ones: skip the cold first solves).
    const size_t vp_first = std::min<size_t>(opt.vp_from, best.size());
    std::vector<double> best_subset(
        best.begin() + vp_first,
        best.begin() + std::min<size_t>(vp_first + vp.attempted, best.size()));

    std::printf(
        "# N=%d: %zu QPs (%d softened: a failed hard solve then the softened one, or the softened "
        "one first right after a softened step, %d not Solved), "
        "iterations median %.0f max %d, deterministic over reps: %s\n",
        N, nq, softened, not_solved, percentile(iters, 0.5), max_iter,
        deterministic ? "yes" : "NO");
    printTail(N, runs.front(), best);
    std::printf("# N=%d: tcmpc all %zu samples: median_us=%.2f p99_us=%.2f max_us=%.2f\n", N,
                all.size(), percentile(all, 0.5), percentile(all, 0.99),
                all.empty() ? 0.0 : *std::max_element(all.begin(), all.end()));
    std::printf(
        "# N=%d: vpQuadProg solveQPi on %d of %d QPs from QP %d%s (1 pass, active set "
        "kept per problem size): %zu warm solves median_us=%.1f p99_us=%.1f max_us=%.1f;"
        " %zu cold solves max_us=%.0f; %d returned false; fromCanonicalCost (untimed) "
        "median_us=%.1f%s%s\n",
        N, vp.attempted, vp.total_qps, opt.vp_from, vp.budget_hit ? " (time budget reached)" : "",
        vp.warm_us.size(), vp_med, percentile(vp.warm_us, 0.99),
        vp.warm_us.empty() ? 0.0 : *std::max_element(vp.warm_us.begin(), vp.warm_us.end()),
        vp.cold_us.size(),
        vp.cold_us.empty() ? 0.0 : *std::max_element(vp.cold_us.begin(), vp.cold_us.end()),
        vp.failed, percentile(vp.canonical_us, 0.5),
        vp.last_error.empty() ? "" : "; last error: ", vp.last_error.c_str());
    std::printf(
        "# N=%d: agreement with vpQuadProg: max|x_vp - x_tcmpc|_inf=%.3g (relative "
        "%.3g, %d QPs above 1e-6), max relative objective difference=%.3g, max "
        "violation vp=%.3g tcmpc=%.3g, max|H - H'|=%.3g (vpQuadProg gets (H + H')/2); tcmpc median "
        "over the same %zu QPs=%.2f us "
        "(speedup on that subset %.1f)\n",
        N, vp.max_dx, vp.max_dx_rel, vp.differ_1e6, vp.max_dobj_rel, vp.max_vp_violation,
        vp.max_our_violation, vp.max_asym, best_subset.size(), percentile(best_subset, 0.5),
        vp_med / percentile(best_subset, 0.5));
    std::printf(
        "tcmpc-qp N=%d median_us=%.2f p99_us=%.2f max_us=%.2f vpquadprog_median_us=%.2f "
        "speedup=%.1f\n",
        N, med, p99, mx, vp_med, vp_med / med);
    std::fflush(stdout);
  }
  std::printf("# total wall time %.1f s\n", microsSince(t_start) * 1e-6);
  return 0;
}
