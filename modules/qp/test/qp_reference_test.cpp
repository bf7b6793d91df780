// The QP reference set (tests/data/qp_reference, made by scripts/qp_reference.py): seeded
// random QPs and QPs of the recorded N = 10 TC-MPC flight, each solved by cvxopt and
// polished to a KKT point exact to 1e-10. Every one is solved here cold and warm (the
// flight's as the controller warm-starts them) and must give cvxopt's answer: x within
// 1e-9 of it (scaled by max(1, |x*|)), the objective within 1e-9 relative, and the same
// active set where the QP is non-degenerate (its active set is then unique).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "tcmpc/control/mpc.h"
#include "tcmpc/qp/qp.h"

namespace tcmpc::qp {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Json = nlohmann::json;

constexpr double kTol = 1e-9;
constexpr int kFlightHorizon = 10;

struct ReferenceQp {
  std::string name;
  Problem p;
  VectorXd x;
  VectorXd lambda;
  std::vector<int> active;  // sorted
  double objective{0.0};
  bool degenerate{false};
  int warm_from{-1};  // index of the previous frame's QP in the same file, -1 if none
  bool warm_shift{false};
};

// Base64 of little-endian float64 values (the script's exact encoding of the flight data).
std::vector<double> decodeBase64Doubles(const std::string& text) {
  static const std::string kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<unsigned char> bytes;
  unsigned int bits = 0;
  int count = 0;
  for (const char c : text) {
    if (c == '=') break;
    const size_t v = kAlphabet.find(c);
    if (v == std::string::npos) throw std::runtime_error("bad base64 character");
    bits = (bits << 6) | static_cast<unsigned int>(v);
    count += 6;
    if (count >= 8) {
      count -= 8;
      bytes.push_back(static_cast<unsigned char>((bits >> count) & 0xff));
    }
  }
  if (bytes.size() % 8 != 0) throw std::runtime_error("base64 length is not whole doubles");
  std::vector<double> out(bytes.size() / 8);
  for (size_t i = 0; i < out.size(); ++i) {
    std::uint64_t u = 0;
    for (int b = 7; b >= 0; --b) u = (u << 8) | bytes[8 * i + b];
    std::memcpy(&out[i], &u, sizeof(u));
  }
  return out;
}

// A vector: a JSON array of numbers, base64 float64, or a one-column matrix.
VectorXd vectorOf(const Json& j, const Json& structures);

MatrixXd matrixOf(const Json& j, const Json& structures) {
  if (j.contains("structure")) {
    const Json& s = structures.at(j.at("structure").get<size_t>());
    const VectorXd values = vectorOf(j.at("values"), structures);
    const int cols = s.at("cols").get<int>();
    MatrixXd M = MatrixXd::Zero(s.at("rows").get<int>(), cols);
    const bool symmetric = s.at("symmetric").get<bool>();
    const Json& step = s.at("step");
    const Json& slot = s.at("slot");
    long position = -1;
    for (size_t p = 0; p < step.size(); ++p) {
      position += step[p].get<long>();
      const long r = position / cols, c = position % cols;
      M(r, c) = values[slot[p].get<int>()];
      if (symmetric) M(c, r) = M(r, c);
    }
    return M;
  }
  const int rows = j.at("rows").get<int>(), cols = j.at("cols").get<int>();
  const VectorXd data = vectorOf(j.at("data"), structures);
  MatrixXd M = MatrixXd::Zero(rows, cols);
  Eigen::Index k = 0;
  if (j.value("symmetric", false)) {
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c <= r; ++c, ++k) M(r, c) = M(c, r) = data[k];
  } else {
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c, ++k) M(r, c) = data[k];
  }
  if (k != data.size()) throw std::runtime_error("matrix data of the wrong length");
  return M;
}

VectorXd vectorOf(const Json& j, const Json& structures) {
  if (j.is_object()) return matrixOf(j, structures).col(0);
  std::vector<double> v;
  if (j.is_string()) {
    v = decodeBase64Doubles(j.get<std::string>());
  } else {
    for (const Json& e : j) v.push_back(e.get<double>());
  }
  return Eigen::Map<const VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

ReferenceQp referenceOf(const Json& q, const Json& structures) {
  ReferenceQp r;
  r.name = q.at("name").get<std::string>();
  r.p.H = matrixOf(q.at("H"), structures);
  r.p.f = vectorOf(q.at("f"), structures);
  r.p.G = matrixOf(q.at("G"), structures);
  r.p.w = vectorOf(q.at("w"), structures);
  r.p.A = matrixOf(q.at("A"), structures);
  r.p.b = vectorOf(q.at("b"), structures);
  r.x = vectorOf(q.at("x"), structures);
  r.lambda = VectorXd::Zero(r.p.G.rows());
  const VectorXd values = vectorOf(q.at("lambda").at("values"), structures);
  const Json& rows = q.at("lambda").at("rows");
  for (size_t i = 0; i < rows.size(); ++i) r.lambda[rows[i].get<int>()] = values[i];
  r.active = q.at("active").get<std::vector<int>>();
  std::sort(r.active.begin(), r.active.end());
  r.objective = q.at("objective").get<double>();
  r.degenerate = q.at("degenerate").get<bool>();
  r.warm_from = q.at("warm_from").get<int>();
  r.warm_shift = q.at("warm_shift").get<bool>();
  return r;
}

std::vector<ReferenceQp> loadReferenceSet(const std::string& file) {
  std::ifstream in(std::string(TCMPC_SOURCE_DIR) + "/tests/data/qp_reference/" + file);
  if (!in) throw std::runtime_error("cannot open " + file);
  const Json j = Json::parse(in);
  if (j.at("format") != "tcmpc-qp-reference-1") throw std::runtime_error(file + ": format");
  std::vector<ReferenceQp> out;
  for (const Json& q : j.at("qps")) out.push_back(referenceOf(q, j.at("structures")));
  return out;
}

// Parsed once per process (gtest_discover_tests runs each test in its own).
const std::vector<ReferenceQp>& randomSet() {
  static const std::vector<ReferenceQp> set = loadReferenceSet("random.json");
  return set;
}
const std::vector<ReferenceQp>& flightSet() {
  static const std::vector<ReferenceQp> set = loadReferenceSet("flight_n10.json");
  return set;
}

std::vector<int> sortedActiveSet(const QpSolver& s) {
  std::vector<int> a(s.activeSet().data(), s.activeSet().data() + s.activeSet().size());
  std::sort(a.begin(), a.end());
  return a;
}

// Largest differences from the reference over a pass, printed for the record.
struct Agreement {
  double dx{0.0};
  double dobjective{0.0};
  void print(const char* what) const {
    std::printf("%s: max scaled |x - x_ref| = %.2e, max relative objective difference = %.2e\n",
                what, dx, dobjective);
  }
};

// The solve just done by `s` against the reference: status, x, objective, active set.
void expectReferenceAnswer(const ReferenceQp& r, const QpSolver& s, Agreement* agreement) {
  ASSERT_EQ(s.info().status, Status::kSolved) << r.name;
  const double dx =
      (s.x() - r.x).lpNorm<Eigen::Infinity>() / std::max(1.0, r.x.lpNorm<Eigen::Infinity>());
  const double dobj =
      std::abs(s.info().objective - r.objective) / std::max(1.0, std::abs(r.objective));
  EXPECT_LE(dx, kTol) << r.name;
  EXPECT_LE(dobj, kTol) << r.name;
  if (!r.degenerate) {
    EXPECT_EQ(sortedActiveSet(s), r.active) << r.name;
  }
  agreement->dx = std::max(agreement->dx, dx);
  agreement->dobjective = std::max(agreement->dobjective, dobj);
}

void expectColdAnswers(const std::vector<ReferenceQp>& set, const char* what) {
  Agreement agreement;
  for (const ReferenceQp& r : set) {
    QpSolver s(int(r.p.H.rows()), int(r.p.G.rows()), int(r.p.A.rows()));
    s.solve(r.p);
    expectReferenceAnswer(r, s, &agreement);
  }
  agreement.print(what);
}

TEST(QpReference, RandomSetColdMatchesCvxopt) {
  ASSERT_EQ(randomSet().size(), 40u);
  expectColdAnswers(randomSet(), "random, cold");
}

// A random QP has no controller to say where to start: the warm set is the reference active
// set less its last row, plus the inactive row with the smallest slack, so that the warm
// start has a row to add and one to drop.
TEST(QpReference, RandomSetWarmMatchesCvxopt) {
  Agreement agreement;
  for (const ReferenceQp& r : randomSet()) {
    std::vector<int> warm(r.active.begin(), r.active.end() - (r.active.empty() ? 0 : 1));
    const VectorXd slack = r.p.w - r.p.G * r.x;
    int closest_inactive = -1;
    for (int i = 0; i < int(slack.size()); ++i)
      if (!std::binary_search(r.active.begin(), r.active.end(), i) &&
          (closest_inactive < 0 || slack[i] < slack[closest_inactive]))
        closest_inactive = i;
    if (closest_inactive >= 0) warm.push_back(closest_inactive);
    QpSolver s(int(r.p.H.rows()), int(r.p.G.rows()), int(r.p.A.rows()));
    s.setWarmStart(Eigen::Map<const Eigen::VectorXi>(warm.data(), Eigen::Index(warm.size())));
    s.solve(r.p, WarmStart::kActiveSet);
    EXPECT_EQ(s.info().warm_started, !warm.empty()) << r.name;
    expectReferenceAnswer(r, s, &agreement);
  }
  agreement.print("random, warm");
}

TEST(QpReference, FlightSetColdMatchesCvxopt) {
  ASSERT_GE(flightSet().size(), 20u);
  expectColdAnswers(flightSet(), "flight, cold");
}

// The tcmpc row layout whose hard row count and rate rows match the flight's hard QPs (as
// qp_replay finds it): the warm start shifts rows with it.
control::MpcRowLayout flightLayout(const std::vector<ReferenceQp>& set) {
  for (const ReferenceQp& r : set) {
    if (r.p.H.rows() != 4 * kFlightHorizon) continue;
    for (const control::InputSet input :
         {control::InputSet::kBox, control::InputSet::kSpeedPolytope})
      for (const bool rate : {true, false})
        for (const bool corners : {true, false}) {
          const control::MpcRowLayout l = control::MpcRowLayout::of(
              control::MpcVariant::kTerminal, kFlightHorizon, input, rate, corners);
          if (l.rows != r.p.G.rows()) continue;
          if (rate && !(r.p.G(l.rate_upper, 0) == 1.0 && r.p.G(l.rate_upper + 4, 0) == -1.0))
            continue;
          return l;
        }
  }
  throw std::runtime_error("no tcmpc row layout fits the flight's hard QPs");
}

// Warm start as MpcController: the previous frame's active set (the reference's: ours must
// equal it), shifted by one stage after a hard QP and in place after a softened one, rows
// beyond this QP's dropped. QPs whose previous frame is not in the set are left to the
// cold test.
TEST(QpReference, FlightSetWarmAsTheControllerMatchesCvxopt) {
  const std::vector<ReferenceQp>& set = flightSet();
  const control::MpcRowLayout layout = flightLayout(set);
  Agreement agreement;
  int warm_solves = 0;
  for (const ReferenceQp& r : set) {
    if (r.warm_from < 0) continue;
    std::vector<int> warm;
    for (const int row : set.at(size_t(r.warm_from)).active) {
      const int moved = r.warm_shift ? layout.shiftedOneStage(row) : row;
      if (moved >= 0 && moved < r.p.G.rows()) warm.push_back(moved);
    }
    QpSolver s(int(r.p.H.rows()), int(r.p.G.rows()));
    s.setWarmStart(Eigen::Map<const Eigen::VectorXi>(warm.data(), Eigen::Index(warm.size())));
    s.solve(r.p, WarmStart::kActiveSet);
    EXPECT_FALSE(s.info().warm_start_rejected) << r.name;
    expectReferenceAnswer(r, s, &agreement);
    ++warm_solves;
  }
  EXPECT_GE(warm_solves, 10);
  agreement.print("flight, warm as the controller");
}

}  // namespace
}  // namespace tcmpc::qp
