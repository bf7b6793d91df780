#include "tcmpc/compare/gate.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "text.h"

namespace tcmpc::compare {

std::map<std::string, Tolerance> loadTolerances(const std::string& path) {
  const std::string where = "--tolerance " + path;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(where + ": " + e.what());
  }
  if (!root.IsMap()) throw CompareConfigError(where + ": must map metric: {abs, rel}");
  std::map<std::string, Tolerance> t;
  try {
    for (const auto& kv : root) {
      const std::string k = kv.first.as<std::string>();
      const auto& cols = tableColumns();
      if (std::find(cols.begin(), cols.end(), k) == cols.end())
        throw CompareConfigError(where + ": " + k + ": not a table.csv metric");
      if (metric(k).better == Better::kNone)
        throw CompareConfigError(where + ": " + k +
                                 ": has no better direction, the gate cannot check it");
      Tolerance x;
      if (kv.second["abs"]) x.abs = kv.second["abs"].as<double>();
      if (kv.second["rel"]) x.rel = kv.second["rel"].as<double>();
      if (!(x.abs >= 0 && x.rel >= 0))
        throw CompareConfigError(where + ": " + k + ": abs and rel must be >= 0");
      t[k] = x;
    }
  } catch (const YAML::Exception& e) {
    throw CompareConfigError(where + ": " + e.what());
  }
  return t;
}

Baseline loadBaseline(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CompareConfigError("--baseline " + path + ": cannot read");
  std::string line;
  if (!std::getline(in, line) || detail::csvSplit(line) != tableColumns())
    throw CompareConfigError("--baseline " + path +
                             ": not a table.csv of tcmpc-ibvs compare (its header differs)");
  Baseline base;
  const auto& cols = tableColumns();
  while (std::getline(in, line)) {
    const auto f = detail::csvSplit(line);
    std::map<std::string, std::string> m;
    for (size_t i = 0; i < cols.size() && i < f.size(); ++i) m[cols[i]] = f[i];
    base[{m["scenario"], m["variant"]}] = m;
  }
  return base;
}

namespace {

/// How much worse `now` is than `base` in the column's direction (> 0: worse).
double worseBy(const Metric& m, double now, double base) {
  return m.better == Better::kHigher ? base - now : now - base;
}

/// The regression of one column of one row, or "" when within its tolerance.
std::string check(const std::string& who, const std::string& column, const Tolerance& tol,
                  const Row& row, const std::string& base_text) {
  double base_v = 0.0;
  try {
    base_v = std::stod(base_text);
  } catch (const std::exception&) {
    throw CompareConfigError("--baseline: " + who + ": " + column + " = '" + base_text +
                             "' is not a number");
  }
  const auto nv = row.values.find(column);
  if (nv == row.values.end() || !nv->second)
    return who + ": " + column + " is undefined, the baseline had " + base_text;
  const Metric& m = metric(column);
  // As table.csv prints it: the baseline was read back from the same rounding.
  const double now = std::stod(tableText(m, nv->second));
  const double allowed = tol.abs + tol.rel * std::abs(base_v);
  const double worse = worseBy(m, now, base_v);
  if (worse <= allowed + 1e-12) return "";
  char b[256];
  std::snprintf(b, sizeof b,
                "%s: %s %.6g is worse than the baseline %.6g by %.6g (tolerance %.6g = "
                "abs %.6g + rel %.6g)",
                who.c_str(), column.c_str(), now, base_v, worse, allowed, tol.abs, tol.rel);
  return b;
}

}  // namespace

std::vector<std::string> regressions(const std::vector<Row>& rows, const Baseline& base,
                                     const std::map<std::string, Tolerance>& tolerances) {
  std::vector<std::string> out;
  for (const auto& [column, tol] : tolerances) {
    for (const auto& [key, b] : base) {
      const auto it = std::find_if(rows.begin(), rows.end(), [&](const Row& r) {
        return r.scenario == key.first && r.variant == key.second;
      });
      const std::string who = key.second + " on " + key.first;
      if (it == rows.end()) {
        out.push_back(who + ": in the baseline, not in this run");
        continue;
      }
      const auto bv = b.find(column);
      if (bv == b.end() || bv->second.empty()) continue;  // undefined in the baseline
      if (std::string r = check(who, column, tol, *it, bv->second); !r.empty())
        out.push_back(std::move(r));
    }
  }
  return out;
}

}  // namespace tcmpc::compare
