// Settings reflection: every settings struct lists its fields once, with unit and rule,
// in `template <class S, class V> static void fields(S& self, V& v)`, where S is the
// struct itself (loaders fill the fields) or `const` (the writer and the validator only
// read, so they take `const` settings); `common::visit(settings, v)` calls it, and
// `v.section(key, sub)` recurses into a nested struct. Loaders, writers and the
// validator are visitors, so a field can never be loaded but not validated, or written
// but not read. Enum fields are reflected through their name table (enum_names.h).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "tcmpc/common/enum_names.h"

namespace tcmpc::common {

/// Runs visitor v over the fields of a settings struct (S may be const).
template <class S, class V>
void visit(S& settings, V& v) {
  std::remove_const_t<S>::fields(settings, v);
}

/// v with the fewest significant digits, from `min_digits` up to 17, that read back to the
/// same double (17 always do). Non-finite values read nan, inf, -inf.
inline std::string roundTripText(double v, int min_digits) {
  char buf[32];
  for (int digits = min_digits; digits <= 17; ++digits) {
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    if (!std::isfinite(v) || std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

/// A value for a message: 6 significant digits when they read back to the same double,
/// else up to 17, so that "sim.duration = 86400.0001" is not printed as "86400" next to
/// the rule "must be in [0.001, 86400]" it breaks. Non-finite values read nan, inf, -inf.
inline std::string formatValue(double v) { return roundTripText(v, 6); }

/// The rule a field's value must satisfy. Vectors satisfy it element-wise.
struct Rule {
  enum class Kind { kAny, kGreater, kGreaterEq, kLess, kRange, kAboveUpTo, kOneOf };
  Kind kind{Kind::kAny};
  double lo{0.0};
  double hi{0.0};
  std::vector<std::string> choices{};

  static Rule any() { return {}; }
  static Rule gt(double v) { return {Kind::kGreater, v, 0.0, {}}; }
  static Rule ge(double v) { return {Kind::kGreaterEq, v, 0.0, {}}; }
  static Rule lt(double v) { return {Kind::kLess, v, 0.0, {}}; }
  static Rule range(double lo, double hi) { return {Kind::kRange, lo, hi, {}}; }
  /// lo < v <= hi: a positive quantity with a ceiling, e.g. a speed limit (0, 5].
  static Rule aboveUpTo(double lo, double hi) { return {Kind::kAboveUpTo, lo, hi, {}}; }
  static Rule oneOf(std::initializer_list<const char*> c) {
    Rule r{Kind::kOneOf, 0.0, 0.0, {}};
    for (const char* s : c) r.choices.emplace_back(s);
    return r;
  }

  /// Human-readable rule, e.g. "must be > 0", "must be in [1, 100]".
  std::string describe() const {
    std::ostringstream os;
    switch (kind) {
      case Kind::kAny:  // only a non-finite number breaks it
        return "must be a finite number";
      case Kind::kGreater:
        os << "must be > " << lo;
        break;
      case Kind::kGreaterEq:
        os << "must be >= " << lo;
        break;
      case Kind::kLess:
        os << "must be < " << lo;
        break;
      case Kind::kRange:
        os << "must be in [" << lo << ", " << hi << "]";
        break;
      case Kind::kAboveUpTo:
        os << "must be in (" << lo << ", " << hi << "]";
        break;
      case Kind::kOneOf:
        os << "must be one of";
        for (size_t i = 0; i < choices.size(); ++i) os << (i ? ", " : " ") << choices[i];
        break;
    }
    return os.str();
  }

  bool holds(double v) const {
    if (!std::isfinite(v)) return false;
    switch (kind) {
      case Kind::kAny:
        return true;
      case Kind::kGreater:
        return v > lo;
      case Kind::kGreaterEq:
        return v >= lo;
      case Kind::kLess:
        return v < lo;
      case Kind::kRange:
        return v >= lo && v <= hi;
      case Kind::kAboveUpTo:
        return v > lo && v <= hi;
      case Kind::kOneOf:
        return false;
    }
    return false;
  }
  bool holds(const std::string& s) const {
    if (kind != Kind::kOneOf) return true;
    for (const auto& c : choices)
      if (c == s) return true;
    return false;
  }
};

/// Describes one field for visitors: key, unit (for docs and written configs), rule.
struct FieldInfo {
  const char* key;
  const char* unit;
  Rule rule;
};

/// Validator visitor: collects "prefix.key = value: rule" messages for every field
/// whose value breaks its rule. Nested settings are visited with `section()`.
class Validator {
 public:
  explicit Validator(std::string prefix = {}) : prefix_(std::move(prefix)) {}

  template <class T>
  void operator()(const FieldInfo& f, const T& value) {
    check(f, value);
  }
  template <class S>
  void section(const char* key, const S& sub) {
    Validator v(join(key));
    visit(sub, v);
    for (auto& e : v.errors_) errors_.push_back(std::move(e));
  }
  /// A cross-field rule, stated inside `visit()`: every visitor has `require`, only the
  /// validator records it (loaders and writers ignore it).
  void require(bool ok, const char* key, const std::string& message) {
    if (!ok) errors_.push_back(join(key) + ": " + message);
  }
  const std::vector<std::string>& errors() const { return errors_; }

 private:
  std::string join(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  void report(const FieldInfo& f, const std::string& value) {
    errors_.push_back(join(f.key) + " = " + value + ": " + f.rule.describe());
  }
  void check(const FieldInfo& f, double v) {
    if (!f.rule.holds(v)) report(f, formatValue(v));
  }
  void check(const FieldInfo& f, int v) {
    if (!f.rule.holds(static_cast<double>(v))) report(f, std::to_string(v));
  }
  void check(const FieldInfo&, bool) {}
  template <class E, std::enable_if_t<kHasEnumTable<E>, int> = 0>
  void check(const FieldInfo& f, E v) {
    // A loaded enum always has a name; a value cast from an integer may not.
    if (*enumName(v) == '\0')
      errors_.push_back(join(f.key) + " = " + std::to_string(static_cast<long long>(v)) +
                        ": must be one of " + enumChoices<E>());
  }
  void check(const FieldInfo& f, const std::string& v) {
    if (!f.rule.holds(v)) report(f, "'" + v + "'");
  }
  template <int N>
  void check(const FieldInfo& f, const Eigen::Matrix<double, N, 1>& v) {
    for (int i = 0; i < v.size(); ++i)
      if (!f.rule.holds(v[i])) {
        std::ostringstream os;
        os << "[";
        for (int j = 0; j < v.size(); ++j) os << (j ? ", " : "") << formatValue(v[j]);
        os << "]";
        report(f, os.str());
        return;
      }
  }
  void check(const FieldInfo& f, const std::vector<double>& v) {
    for (double x : v)
      if (!f.rule.holds(x)) {
        std::ostringstream os;
        os << "[";
        for (size_t j = 0; j < v.size(); ++j) os << (j ? ", " : "") << formatValue(v[j]);
        os << "]";
        report(f, os.str());
        return;
      }
  }

  std::string prefix_;
  std::vector<std::string> errors_;
};

/// Runs the validator over a settings struct: every field rule and every `require`.
template <class S>
std::vector<std::string> validate(const S& settings, const std::string& prefix = {}) {
  Validator v(prefix);
  visit(settings, v);
  return v.errors();
}

}  // namespace tcmpc::common
