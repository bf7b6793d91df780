#include "tcmpc/compare/summary.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace tcmpc::compare {
namespace {
std::optional<double> count(int v) { return static_cast<double>(v); }
}  // namespace


const std::vector<RunField>& runFields() {
  using R = RunValues;
  using S = const runner::RunSummary&;
  static const std::vector<RunField> f = {
      {"convergence_time_s", &R::convergence_time_s, ReadAs::kNumber,
       [](S s) { return s.convergence_time_s; }},
      {"settling_time_s", &R::settling_time_s, ReadAs::kNumber,
       [](S s) { return s.settling_time_s; }},
      {"rmse_error", &R::rmse_error, ReadAs::kNumber, [](S s) { return s.rmse_error; }},
      {"rmse_joint", &R::rmse_joint, ReadAs::kNumber, [](S s) { return s.rmse_joint; }},
      {"rmse_joint_generated", &R::rmse_joint_generated, ReadAs::kNumber,
       [](S s) { return s.rmse_joint_generated; }},
      {"oscillation_hz", &R::oscillation_hz, ReadAs::kMeanOfList,
       [](S s) { return std::optional<double>(s.oscillation_hz.mean()); }},
      {"input_violations", &R::input_violations, ReadAs::kNumber,
       [](S s) { return count(s.input_violations); }},
      {"state_violations", &R::state_violations, ReadAs::kNumber,
       [](S s) { return count(s.state_violations); }},
      {"tag_out_of_view_frames", &R::tag_out_of_view_frames, ReadAs::kNumber,
       [](S s) { return count(s.tag_out_of_view_frames); }},
      {"softened_steps", &R::softened_steps, ReadAs::kNumber,
       [](S s) { return count(s.softened_steps); }},
      {"frames_coasted", &R::frames_coasted, ReadAs::kNumber,
       [](S s) { return count(s.frames_coasted); }},
      {"qp_solve_us_median", &R::qp_solve_us_median, ReadAs::kWhenTimed,
       [](S s) { return std::optional<double>(s.qp_solve_us_median); }},
      {"qp_solve_us_p99", &R::qp_solve_us_p99, ReadAs::kWhenTimed,
       [](S s) { return std::optional<double>(s.qp_solve_us_p99); }},
      {"gate_crossed", &R::gate_crossed, ReadAs::kWhenTraverse,
       [](S s) {
         return s.gate_crossed ? std::optional<double>(*s.gate_crossed ? 1.0 : 0.0) : std::nullopt;
       }},
  };
  return f;
}

const char* summaryKey(RunValue member) {
  for (const RunField& f : runFields())
    if (f.member == member) return f.key;
  return "";
}

namespace {

/// The value of one field of a run's summary, read the way its ReadAs says.
std::optional<double> read(const runner::RunSummary& s, const RunField& f) {
  switch (f.read) {
    case ReadAs::kNumber:
      return f.get(s);
    case ReadAs::kMeanOfList:
      return f.get(s);  // the getter takes the mean
    case ReadAs::kWhenTimed: {
      const auto v = f.get(s);
      if (s.qp_solves > 0 && v.value_or(0.0) > 0.0) return v;
      return std::nullopt;
    }
    case ReadAs::kWhenTraverse:
      if (!s.phase_times.traverse) return std::nullopt;
      return f.get(s);
  }
  return std::nullopt;
}

}  // namespace

std::optional<RunValues> parseRunValues(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return std::nullopt;  // also a parse error (discarded)
  runner::RunSummary s;
  try {
    s = runner::RunSummary::fromJson(j);
  } catch (const std::invalid_argument&) {
    return std::nullopt;  // not a summary this program writes: a failed run
  }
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
