#include "tcmpc/compare/summary.h"

#include <fstream>
#include <nlohmann/json.hpp>

namespace tcmpc::compare {

const std::vector<RunField>& runFields() {
  using R = RunValues;
  static const std::vector<RunField> f = {
      {"convergence_time_s", &R::convergence_time_s, ReadAs::kNumber},
      {"settling_time_s", &R::settling_time_s, ReadAs::kNumber},
      {"rmse_error", &R::rmse_error, ReadAs::kNumber},
      {"rmse_joint", &R::rmse_joint, ReadAs::kNumber},
      {"oscillation_hz", &R::oscillation_hz, ReadAs::kMeanOfList},
      {"input_violations", &R::input_violations, ReadAs::kNumber},
      {"state_violations", &R::state_violations, ReadAs::kNumber},
      {"tag_out_of_view_frames", &R::tag_out_of_view_frames, ReadAs::kNumber},
      {"softened_steps", &R::softened_steps, ReadAs::kNumber},
      {"frames_coasted", &R::frames_coasted, ReadAs::kNumber},
      {"qp_solve_us_median", &R::qp_solve_us_median, ReadAs::kWhenTimed},
      {"qp_solve_us_p99", &R::qp_solve_us_p99, ReadAs::kWhenTimed},
      {"gate_crossed", &R::gate_crossed, ReadAs::kWhenTraverse},
  };
  return f;
}

const char* summaryKey(RunValue member) {
  for (const RunField& f : runFields())
    if (f.member == member) return f.key;
  return "";
}

namespace {

std::optional<double> number(const nlohmann::json& s, const char* key) {
  if (!s.contains(key) || !s[key].is_number()) return std::nullopt;
  return s[key].get<double>();
}

std::optional<double> read(const nlohmann::json& s, const RunField& f) {
  switch (f.read) {
    case ReadAs::kNumber:
      return number(s, f.key);
    case ReadAs::kMeanOfList: {
      if (!s.contains(f.key) || !s[f.key].is_array() || s[f.key].empty()) return std::nullopt;
      double m = 0;
      for (const auto& x : s[f.key]) {
        if (!x.is_number()) return std::nullopt;
        m += x.get<double>();
      }
      return m / static_cast<double>(s[f.key].size());
    }
    case ReadAs::kWhenTimed: {
      const auto v = number(s, f.key);
      if (number(s, "qp_solves").value_or(0.0) > 0.0 && v.value_or(0.0) > 0.0) return v;
      return std::nullopt;
    }
    case ReadAs::kWhenTraverse: {
      const bool traversed = s.contains("phase_times") && s["phase_times"].is_object() &&
                             s["phase_times"].contains("traverse") &&
                             !s["phase_times"]["traverse"].is_null();
      if (!traversed || !s.contains(f.key) || !s[f.key].is_boolean()) return std::nullopt;
      return s[f.key].get<bool>() ? 1.0 : 0.0;
    }
  }
  return std::nullopt;
}

}  // namespace

std::optional<RunValues> parseRunValues(const std::string& text) {
  const nlohmann::json s = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!s.is_object()) return std::nullopt;  // also a parse error (discarded)
  RunValues v;
  for (const RunField& f : runFields()) v.*f.member = read(s, f);
  return v;
}

std::optional<RunValues> readRunValues(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return std::nullopt;
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parseRunValues(text);
}

bool succeeded(const RunValues& v) {
  return v.settling_time_s.has_value() && v.gate_crossed.value_or(1.0) != 0.0;
}

}  // namespace tcmpc::compare
