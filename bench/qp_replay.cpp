// qp_replay: re-solves the QPs of a recorded flight (qp_bench --record FILE) in order, with
// the controller's warm start, and compares every solution with the recorded one.
//
// Built on the QP and control modules only, so that it runs under valgrind (callgrind
// instruction counts are repeatable on a loaded machine where wall times are not):
//   valgrind --tool=callgrind --toggle-collect='tcmpc::qp::QpSolver::Workspace::solve*' 
//       build/bin/qp_replay FILE
// Warm start as MpcController does it: one solver per problem size (hard, softened), and
// after a Solved QP both are given its active set, shifted by one stage after a hard QP
// and in place after a softened one (MpcRowLayout::shiftedOneStage, on the tcmpc row
// layout whose row count and rate rows match the record's hard QPs: box or speed polytope,
// with or without rate and corner rows). The controller's
// failed hard attempts before a softened solve are not in the record, so a replayed
// softened QP can start from a different warm set than in flight; the minimiser is unique
// (H positive definite), so the comparison holds whatever the start.
//
// Output: '#' lines (among them the warm times: median, p99, max and the QPs above 50 us,
// per QP the fastest of --reps passes), then exactly
//   qp-replay qps=<k> solved=<s> iterations=<total> max_dx=<max |x - x_rec|_inf>
//             median_us=<wall median> cold_max_dx=<same, every QP solved cold>
// Exit status 1 when a QP is not Solved or max_dx exceeds --tol (default 1e-9).
//
// Usage: qp_replay FILE [--horizon N (10)] [--reps R (1)] [--tol T (1e-9)] [--no-cold]
//                  [--first K (replay only the first K QPs, e.g. the softened tail)]
//                  [--slowest K (list the K slowest warm QPs: index, us, iterations)]

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "qp_record.h"
#include "tcmpc/control/mpc.h"
#include "tcmpc/qp/qp.h"

namespace {

using namespace tcmpc;

struct Options {
  std::string file{};
  int horizon{10};
  int reps{1};
  double tol{1e-9};
  bool cold{true};
  long first{-1};  // replay only the first QPs of the record (-1: all)
  int slowest{0};   // list this many slowest warm QPs (their fastest time over the reps)
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + ": needs a value");
      return argv[++i];
    };
    if (a == "--horizon") {
      o.horizon = std::stoi(next());
    } else if (a == "--reps") {
      o.reps = std::stoi(next());
    } else if (a == "--tol") {
      o.tol = std::stod(next());
    } else if (a == "--first") {
      o.first = std::stol(next());
    } else if (a == "--slowest") {
      o.slowest = std::stoi(next());
    } else if (a == "--no-cold") {
      o.cold = false;
    } else if (!a.empty() && a[0] != '-' && o.file.empty()) {
      o.file = a;
    } else {
      throw std::invalid_argument("unknown argument " + a);
    }
  }
  if (o.file.empty() || o.horizon < 1 || o.reps < 1)
    throw std::invalid_argument(
        "usage: qp_replay FILE [--horizon N] [--reps R] [--tol T] [--no-cold] [--first K] "
        "[--slowest K]");
  return o;
}

struct Pass {
  int solved{0};
  long iterations{0};
  double max_dx{0.0};
  int worst{-1};
  std::vector<double> us{};
  std::vector<int> iterations_per_qp{};
  std::map<int, int> by_active{};      // QPs by the size of their active set at exit
  std::map<int, int> by_iterations{};  // QPs by their iteration count
};

// One pass over the record; warm: as the controller, else every QP cold.
Pass replay(const std::vector<bench::RecordedQp>& qps, const control::MpcRowLayout& layout,
            int horizon, bool warm) {
  // Both sizes from the start, as the controller has them: a hard QP after softened ones
  // starts from their shifted active set.
  std::map<Eigen::Index, qp::QpSolver> solvers;
  for (const int slacks : {0, 8})
    solvers.emplace(4 * horizon + slacks, qp::QpSolver(4 * horizon + slacks, layout.rows + slacks));
  Pass out;
  Eigen::VectorXi shifted(layout.rows + 8);
  bool have_warm = false;
  for (size_t k = 0; k < qps.size(); ++k) {
    const qp::Problem& p = qps[k].problem;
    auto it = solvers.find(p.H.rows());
    if (it == solvers.end())
      it = solvers.emplace(p.H.rows(), qp::QpSolver(int(p.H.rows()), int(p.G.rows()))).first;
    qp::QpSolver& s = it->second;
    const qp::Status st =
        s.solve(p, warm && have_warm ? qp::WarmStart::kActiveSet : qp::WarmStart::kCold);
    out.us.push_back(s.info().solve_time_us);
    out.iterations += s.info().iterations;
    out.iterations_per_qp.push_back(s.info().iterations);
    ++out.by_active[s.info().active_constraints];
    ++out.by_iterations[s.info().iterations];
    const double dx = (s.x() - qps[k].x).lpNorm<Eigen::Infinity>();
    if (!(dx <= out.max_dx)) {
      out.max_dx = dx;
      out.worst = static_cast<int>(k);
    }
    have_warm = st == qp::Status::kSolved;
    if (!have_warm) continue;
    ++out.solved;
    // As MpcController: shifted one stage after a hard QP, in place after a softened one.
    const bool shift = p.H.rows() == 4 * horizon;
    int count = 0;
    for (const int row : s.activeSet()) {
      const int r = shift ? layout.shiftedOneStage(row) : row;
      if (r >= 0) shifted[count++] = r;
    }
    for (auto& [size, other] : solvers) {
      int keep = 0;
      Eigen::VectorXi rows(count);
      for (int i = 0; i < count; ++i)
        if (shifted[i] < other.numInequalities()) rows[keep++] = shifted[i];
      other.setWarmStart(rows.head(keep));
    }
  }
  return out;
}

// The tcmpc layout of the record: the first whose row count is the hard QPs' (or the
// softened ones' less their slack rows) and, with rate rows, whose rate row 0 is u_0 <= ..
// and rate row 4 is u_1 - u_0 <= .. (the corner layout of the same size has state rows
// there). False if none fits.
bool layoutOf(const std::vector<bench::RecordedQp>& qps, int horizon,
              control::MpcRowLayout* out) {
  const int n = 4 * horizon;
  for (const bench::RecordedQp& r : qps) {
    const Eigen::MatrixXd& G = r.problem.G;
    const int extra = r.problem.H.rows() == n ? 0 : r.problem.H.rows() == n + 8 ? 8 : -1;
    if (extra < 0) continue;
    for (const control::InputSet set : {control::InputSet::kBox, control::InputSet::kSpeedPolytope})
      for (const bool rate : {true, false})
        for (const bool corners : {true, false}) {
          const control::MpcRowLayout l =
              control::MpcRowLayout::of(control::MpcVariant::kTerminal, horizon, set, rate, corners);
          if (l.rows + extra != G.rows()) continue;
          if (rate && !(G(l.rate_upper, 0) == 1.0 && G(l.rate_upper + 4, 0) == -1.0)) continue;
          *out = l;
          return true;
        }
    return false;
  }
  return false;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Median, p99 (the ceil(0.99 k)-th smallest, as qp_bench), max and the count above 50 us of
// each QP's fastest warm solve over the repetitions.
void printWarmTimes(std::vector<double> us, int reps) {
  if (us.empty()) return;
  std::sort(us.begin(), us.end());
  const size_t k = us.size();
  const size_t i99 = std::min(k - 1, static_cast<size_t>(std::ceil(0.99 * k)) - 1);
  const long above = std::count_if(us.begin(), us.end(), [](double t) { return t > 50.0; });
  std::printf("# warm, per QP the minimum over %d reps: median_us=%.2f p99_us=%.2f max_us=%.2f "
              "above_50us=%ld\n",
              reps, us[k / 2], us[i99], us.back(), above);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  try {
    opt = parse(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qp_replay: %s\n", e.what());
    return 2;
  }
  std::vector<bench::RecordedQp> qps;
  const char* error = "";
  if (!bench::readRecordedQps(opt.file.c_str(), &qps, &error)) {
    std::fprintf(stderr, "qp_replay: %s: %s\n", opt.file.c_str(), error);
    return 2;
  }
  if (opt.first >= 0 && static_cast<size_t>(opt.first) < qps.size()) qps.resize(opt.first);
  control::MpcRowLayout layout;
  if (!layoutOf(qps, opt.horizon, &layout)) {
    std::fprintf(stderr, "qp_replay: %s: no tcmpc row layout of horizon %d fits its QPs\n",
                 opt.file.c_str(), opt.horizon);
    return 2;
  }
  Pass warm;
  std::vector<double> best;
  for (int rep = 0; rep < opt.reps; ++rep) {
    warm = replay(qps, layout, opt.horizon, true);
    if (best.empty()) best = warm.us;
    for (size_t k = 0; k < best.size(); ++k) best[k] = std::min(best[k], warm.us[k]);
  }
  printWarmTimes(best, opt.reps);
  if (opt.slowest > 0) {
    std::vector<size_t> order(best.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return best[a] > best[b]; });
    std::printf("# slowest warm QPs (index: us, iterations):");
    for (size_t k = 0; k < order.size() && k < static_cast<size_t>(opt.slowest); ++k)
      std::printf(" %zu: %.1f %d;", order[k], best[order[k]], warm.iterations_per_qp[order[k]]);
    std::printf("\n");
  }
  const Pass cold = opt.cold ? replay(qps, layout, opt.horizon, false) : Pass{};
  std::printf("# %s: %zu QPs, horizon %d, %d hard rows (rate rows: %s, corner rows: %s); worst "
              "warm QP #%d, worst cold QP #%d\n",
              opt.file.c_str(), qps.size(), opt.horizon, layout.rows,
              layout.hasRate() ? "yes" : "no", layout.hasCorners() ? "yes" : "no", warm.worst,
              cold.worst);
  for (const auto* hist : {&warm.by_active, &warm.by_iterations}) {
    std::printf(hist == &warm.by_active ? "# QPs by active rows at exit:" : "# QPs by iterations:");
    for (const auto& [value, count] : *hist) std::printf(" %d:%d", value, count);
    std::printf("\n");
  }
  std::printf(
      "qp-replay qps=%zu solved=%d iterations=%ld max_dx=%.3g median_us=%.2f cold_max_dx=%.3g\n",
      qps.size(), warm.solved, warm.iterations, warm.max_dx, median(warm.us), cold.max_dx);
  const bool ok = warm.solved == static_cast<int>(qps.size()) && warm.max_dx <= opt.tol &&
                  (!opt.cold || cold.max_dx <= opt.tol);
  return ok ? 0 : 1;
}
