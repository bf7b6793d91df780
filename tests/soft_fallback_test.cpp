// The softened MPC problem is an exact penalty: wherever the hard problem (the same rows
// without slacks) is feasible, the softened one has the same answer. Checked on every QP
// the controller solved in whole flights: the default start, the edge and dropout
// scenarios and 20 seeded envelope starts, for mpc2 and tcmpc (geometric camera).
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "flight_harness.h"
#include "tcmpc/control/mpc.h"
#include "tcmpc/qp/qp.h"

namespace tcmpc {
namespace {

namespace tf = testing_flights;
const std::string kConfigDir = std::string(TCMPC_SOURCE_DIR) + "/config/";

struct Exactness {
  int qps{0};            // QPs solved
  int softened_qps{0};   // ... of which the softened problem was the one used
  int hard_feasible{0};  // ... of which the hard problem is feasible
  int differ{0};         // ... and the softened answer is not the hard one (1e-6)
  double worst{0.0};     // largest |U_soft - U_hard|_inf over those, m/s or rad/s
  // Largest hard multiplier sum over one slack's rows, weighted by the slack's column
  // (|G_s(r, slack)|), as a fraction of that slack's L1 price: exact while below 1.
  double price_fraction{0.0};
};

// Re-solves the hard problem of every softened QP of one flight, cold, without slacks.
Exactness check(const config::AppConfig& cfg) {
  Exactness out;
  qp::Problem p;
  Eigen::VectorXd x;
  qp::Info info;
  tf::fly(cfg, [&](const tf::FrameView& v) {
    if (!v.record.control.has_qp) return;
    const auto& mpc = dynamic_cast<const control::MpcController&>(v.pipeline.controller());
    if (!mpc.lastQp(&p, &x, &info)) return;
    ++out.qps;
    const int n = 4 * mpc.horizon(), m = mpc.rows().rows;
    if (p.H.cols() == n) return;  // the hard problem itself was solved
    ++out.softened_qps;
    qp::Settings qs;
    qs.max_iterations = 10000;
    qp::QpSolver hard(n, m, 0, qs);
    const Eigen::MatrixXd H = p.H.topLeftCorner(n, n), G = p.G.topLeftCorner(m, n);
    const Eigen::VectorXd f = p.f.head(n), w = p.w.head(m);
    if (hard.solve(H, f, G, w) != qp::Status::kSolved) return;
    ++out.hard_feasible;
    const int ns = static_cast<int>(p.H.cols()) - n;
    for (int j = 0; j < ns; ++j) {
      double sum = 0.0;
      for (int r = 0; r < m; ++r) sum += hard.lambda()[r] * std::abs(p.G(r, n + j));
      out.price_fraction = std::max(out.price_fraction, sum / p.f[n + j]);
    }
    const double d = (hard.x() - x.head(n)).cwiseAbs().maxCoeff();
    out.worst = std::max(out.worst, d);
    out.differ += d > 1e-6;
  });
  return out;
}

config::AppConfig flight(const std::string& file, const std::string& controller,
                         std::vector<std::string> sets) {
  sets.push_back("sim.camera_mode=geometric");
  sets.push_back("mission.enabled=false");
  sets.push_back("control.controller=" + controller);
  return config::loadConfig(file, sets);
}

// GIVEN the default, edge and dropout flights and 20 envelope starts, WHEN mpc2 and tcmpc
// fly them (the paper's formulation without and with the rate bound, and the defaults),
// THEN every softened QP whose hard problem is feasible has the hard answer.
TEST(SoftFallback, GivenFlightsWhenTheHardProblemIsFeasibleThenTheSoftenedAnswerIsTheHardOne) {
  std::vector<std::pair<std::string, std::vector<std::string>>> flights = {
      {"", {}}, {kConfigDir + "sim_gate_edge.yaml", {}}, {kConfigDir + "sim_gate_dropout.yaml", {}}};
  for (const tf::Start& s : tf::envelopeStarts(20, 2101)) {
    std::vector<std::string> sets = s.sets();
    sets.push_back("sim.duration=12");
    flights.push_back({"", sets});
  }
  // The paper's formulation (integrator, moment rows, no rate bound), the same with the rate
  // rows (control.mpc.du_max, hard in the softened problem too), and the defaults (the
  // velocity lag, the corner rows with the predicted tilt, the rate bound).
  const std::vector<std::pair<const char*, std::vector<std::string>>> options = {
      {"paper", tf::paperFormulation()},
      {"paper+rate", tf::paperFormulation({"control.mpc.du_max=[0.115,0.115,0.115,0.3]"})},
      {"default", {}}};
  for (const auto& [name, option] : options)
  for (const char* c : {"mpc2", "tcmpc"}) {
    Exactness total;
    for (auto [file, sets] : flights) {
      sets.insert(sets.end(), option.begin(), option.end());
      const Exactness e = check(flight(file, c, sets));
      total.qps += e.qps;
      total.softened_qps += e.softened_qps;
      total.hard_feasible += e.hard_feasible;
      total.differ += e.differ;
      total.worst = std::max(total.worst, e.worst);
      total.price_fraction = std::max(total.price_fraction, e.price_fraction);
    }
    std::printf("%-6s %-10s QPs %d, softened %d, hard-feasible among them %d, answered differently %d "
                "(worst %.3g); largest multiplier sum / L1 price %.3g\n",
                c, name, total.qps, total.softened_qps, total.hard_feasible, total.differ, total.worst,
                total.price_fraction);
    EXPECT_GT(total.softened_qps, 0) << c << ": no softened QP, the test checks nothing";
    EXPECT_EQ(total.differ, 0) << c;
  }
}

}  // namespace
}  // namespace tcmpc
