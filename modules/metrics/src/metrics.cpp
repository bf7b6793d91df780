#include "tcmpc/metrics/metrics.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <locale>
#include <sstream>
#include <stdexcept>

namespace tcmpc::metrics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int signOf(double v, double deadband) {
  if (v > deadband) return 1;
  if (v < -deadband) return -1;
  return 0;
}

std::ostringstream stream() {
  std::ostringstream os;
  os.imbue(std::locale::classic());
  return os;
}

std::string cell(const Stat& s, int decimals) {
  if (s.n == 0 || !std::isfinite(s.mean)) return "-";
  auto os = stream();
  os << std::fixed << std::setprecision(decimals) << s.mean;
  if (s.n > 1 && std::isfinite(s.stddev)) os << " ± " << s.stddev;
  return os.str();
}

std::string csvNumber(double v) {
  if (!std::isfinite(v)) return "";
  auto os = stream();
  os << std::setprecision(9) << v;
  return os.str();
}

std::string csvText(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

RunMetrics computeRunMetrics(const std::vector<Sample>& samples, const MetricsSettings& settings) {
  MetricsSettings s = settings;
  const auto errors = common::validate(s, "metrics");
  if (!errors.empty()) throw std::invalid_argument(errors.front());

  RunMetrics m;
  double sum_e2 = 0.0;
  double sum_v2 = 0.0;
  double sum_g2 = 0.0;  // of the generated command
  double t0 = 0.0;
  double t_last = 0.0;
  Eigen::Vector4i last_sign = Eigen::Vector4i::Zero();  // last non-zero sign per component
  std::optional<double> below_since;  // start of the current run of samples below threshold
  for (const Sample& x : samples) {
    if (!x.servoing) continue;
    if (m.samples == 0) t0 = x.t;
    t_last = x.t;
    ++m.samples;
    const double e_norm = x.e.norm();
    const double speed = x.u.head<3>().norm();
    sum_e2 += e_norm * e_norm;
    sum_v2 += speed * speed;
    sum_g2 += x.u_generated ? x.u_generated->head<3>().squaredNorm() : speed * speed;
    m.max_speed = std::max(m.max_speed, speed);
    if (!m.convergence_time_s && e_norm < s.convergence_threshold) m.convergence_time_s = x.t - t0;
    if (e_norm < s.convergence_threshold) {
      if (!below_since) below_since = x.t - t0;
    } else {
      below_since.reset();
    }
    for (int i = 0; i < 4; ++i) {
      const int sg = signOf(x.u[i], s.oscillation_deadband);
      if (sg == 0) continue;
      if (last_sign[i] != 0 && sg != last_sign[i]) ++m.sign_changes[i];
      last_sign[i] = sg;
    }
  }
  m.settling_time_s = below_since;
  if (m.samples == 0) {
    m.rmse_error = m.rmse_joint = m.rmse_joint_generated = m.max_speed = kNaN;
    return m;
  }
  const double n = static_cast<double>(m.samples);
  m.rmse_error = std::sqrt(sum_e2 / n);
  m.rmse_joint = std::sqrt(sum_e2 / n + sum_v2 / n);
  m.rmse_joint_generated = std::sqrt(sum_e2 / n + sum_g2 / n);
  m.duration_s = t_last - t0;
  if (m.duration_s > 0.0) m.oscillation_hz = m.sign_changes.cast<double>() / m.duration_s;
  return m;
}

Stat summarize(const std::vector<double>& values) {
  Stat st;
  double sum = 0.0;
  for (double v : values)
    if (std::isfinite(v)) {
      sum += v;
      ++st.n;
    }
  if (st.n == 0) {
    st.mean = st.stddev = kNaN;
    return st;
  }
  st.mean = sum / static_cast<double>(st.n);
  if (st.n < 2) {
    st.stddev = kNaN;
    return st;
  }
  double ss = 0.0;
  for (double v : values)
    if (std::isfinite(v)) ss += (v - st.mean) * (v - st.mean);
  st.stddev = std::sqrt(ss / static_cast<double>(st.n - 1));
  return st;
}

VariantSummary aggregate(const std::string& method, const std::vector<RunMetrics>& runs) {
  VariantSummary v;
  v.method = method;
  v.runs = runs.size();
  std::vector<double> time, settling, rmse_e, rmse_j, speed, osc;
  for (const RunMetrics& r : runs) {
    if (r.convergence_time_s) {
      ++v.converged;
      time.push_back(*r.convergence_time_s);
    }
    if (r.settling_time_s) {
      ++v.settled;
      settling.push_back(*r.settling_time_s);
    }
    rmse_e.push_back(r.rmse_error);
    rmse_j.push_back(r.rmse_joint);
    speed.push_back(r.max_speed);
    osc.push_back(r.samples ? r.oscillation_hz.sum() : kNaN);
  }
  v.convergence_time_s = summarize(time);
  v.settling_time_s = summarize(settling);
  v.rmse_error = summarize(rmse_e);
  v.rmse_joint = summarize(rmse_j);
  v.max_speed = summarize(speed);
  v.oscillation_hz = summarize(osc);
  return v;
}

std::string markdownTable(const std::vector<VariantSummary>& rows) {
  auto os = stream();
  os << "| Method | Time (s) | Settling (s) | RMSE_error | RMSE_joint | Max speed (m/s) "
        "| Oscillation (1/s) | Converged |\n";
  os << "|---|---|---|---|---|---|---|---|\n";
  for (const VariantSummary& r : rows) {
    os << "| " << r.method << " | " << cell(r.convergence_time_s, 3) << " | "
       << cell(r.settling_time_s, 3) << " | " << cell(r.rmse_error, 4) << " | "
       << cell(r.rmse_joint, 4) << " | " << cell(r.max_speed, 3) << " | "
       << cell(r.oscillation_hz, 3) << " | " << r.converged << "/" << r.runs << " |\n";
  }
  return os.str();
}

std::string csvTable(const std::vector<VariantSummary>& rows) {
  auto os = stream();
  os << "method,runs,converged,time_s_mean,time_s_std,settling_s_mean,settling_s_std,"
        "rmse_error_mean,rmse_error_std,"
        "rmse_joint_mean,rmse_joint_std,max_speed_mean,max_speed_std,oscillation_hz_mean,"
        "oscillation_hz_std\n";
  for (const VariantSummary& r : rows) {
    os << csvText(r.method) << ',' << r.runs << ',' << r.converged;
    for (const Stat* s : {&r.convergence_time_s, &r.settling_time_s, &r.rmse_error, &r.rmse_joint,
                          &r.max_speed, &r.oscillation_hz})
      os << ',' << csvNumber(s->mean) << ',' << csvNumber(s->stddev);
    os << '\n';
  }
  return os.str();
}

}  // namespace tcmpc::metrics
