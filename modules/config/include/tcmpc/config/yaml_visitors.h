// YAML adapters for the settings reflection of tcmpc::common (params.h): a reader that
// loads a node into a settings struct and reports unknown keys and wrong types with the
// full dotted key, and a writer that emits the effective values with their units.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "tcmpc/common/params.h"

namespace tcmpc::config {

class YamlReader {
 public:
  YamlReader(const YAML::Node& node, std::string prefix, std::vector<std::string>* errors)
      : node_(node), prefix_(std::move(prefix)), errors_(errors) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) {
      errors_->push_back((prefix_.empty() ? std::string("top level") : prefix_) +
                         ": must be a mapping of keys to values");
    }
  }

  template <class T>
  void operator()(const common::FieldInfo& f, T& value) {
    if (!node_.IsMap()) return;
    seen_.insert(f.key);
    const YAML::Node n = node_[f.key];
    if (!n) return;
    read(join(f.key), n, value);
  }

  template <class S>
  void section(const char* key, S& sub) {
    seen_.insert(key);
    YAML::Node n = node_.IsMap() ? node_[key] : YAML::Node();
    YamlReader r(n, join(key), errors_);
    common::visit(sub, r);
    r.finish();
  }

  void require(bool, const char*, const std::string&) {}

  /// Reports every key of this node that no field consumed.
  void finish() {
    if (!node_.IsMap()) return;
    for (const auto& kv : node_) {
      const std::string k = kv.first.as<std::string>();
      if (!seen_.count(k)) {
        // Name the full dotted key down to the first leaf: "no.such.key", not "no".
        std::string path = join(k.c_str());
        YAML::Node n = kv.second;
        while (n.IsMap() && n.size() > 0) {
          const auto first = n.begin();
          path += "." + first->first.as<std::string>();
          n = first->second;
        }
        errors_->push_back("unknown key '" + path + "'");
      }
    }
  }

 private:
  std::string join(const char* k) const { return prefix_.empty() ? k : prefix_ + "." + k; }
  void typeError(const std::string& key, const YAML::Node& n, const char* want) {
    std::string got;
    if (n.IsScalar()) {
      got = "'" + n.Scalar() + "'";
    } else {
      YAML::Emitter e;
      e << YAML::Flow << n;
      got = e.c_str();
    }
    errors_->push_back(key + " = " + got + ": must be " + want);
  }
  void read(const std::string& key, const YAML::Node& n, double& v) {
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v)) typeError(key, n, "a number");
  }
  void read(const std::string& key, const YAML::Node& n, int& v) {
    if (!n.IsScalar() || !YAML::convert<int>::decode(n, v)) typeError(key, n, "an integer");
  }
  void read(const std::string& key, const YAML::Node& n, bool& v) {
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) typeError(key, n, "true or false");
  }
  void read(const std::string& key, const YAML::Node& n, std::string& v) {
    if (!n.IsScalar()) return typeError(key, n, "a string");
    v = n.Scalar();
  }
  template <class E, std::enable_if_t<common::kHasEnumTable<E>, int> = 0>
  void read(const std::string& key, const YAML::Node& n, E& v) {
    const std::string want = "one of " + common::enumChoices<E>();
    if (!n.IsScalar()) return typeError(key, n, want.c_str());
    const std::optional<E> e = common::enumFromName<E>(n.Scalar());
    if (!e) {
      errors_->push_back(key + " = '" + n.Scalar() + "': must be " + want);
      return;
    }
    v = *e;
  }
  template <int N>
  void read(const std::string& key, const YAML::Node& n, Eigen::Matrix<double, N, 1>& v) {
    const std::string want = "a list of " + std::to_string(N) + " numbers";
    if (!n.IsSequence() || n.size() != static_cast<size_t>(N))
      return typeError(key, n, want.c_str());
    Eigen::Matrix<double, N, 1> tmp;
    for (int i = 0; i < N; ++i)
      if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], tmp[i]))
        return typeError(key, n, want.c_str());
    v = tmp;
  }
  void read(const std::string& key, const YAML::Node& n, std::vector<double>& v) {
    if (!n.IsSequence()) return typeError(key, n, "a list of numbers");
    std::vector<double> tmp(n.size());
    for (size_t i = 0; i < n.size(); ++i)
      if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], tmp[i]))
        return typeError(key, n, "a list of numbers");
    v = tmp;
  }

  YAML::Node node_;
  std::string prefix_;
  std::vector<std::string>* errors_;
  std::set<std::string> seen_;
};

/// Emits the fields as YAML, each with its unit as a comment. Doubles are written in the
/// shortest form that reads back to the same bits (15 digits if enough, else 17), so that
/// a run's config.yaml reproduces the run exactly and still reads 0.3, not 0.29999...
class YamlWriter {
 public:
  explicit YamlWriter(YAML::Emitter* out) : out_(out) {}

  template <class T>
  void operator()(const common::FieldInfo& f, const T& value) {
    *out_ << YAML::Key << f.key << YAML::Value;
    write(value);
    if (f.unit && *f.unit) *out_ << YAML::Comment(f.unit);
  }
  template <class S>
  void section(const char* key, const S& sub) {
    *out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    common::visit(sub, *this);
    *out_ << YAML::EndMap;
  }
  void require(bool, const char*, const std::string&) {}

 private:
  static std::string shortest(double v) {
    char buf[32];
    for (int digits : {15, 16, 17}) {
      std::snprintf(buf, sizeof buf, "%.*g", digits, v);
      if (std::strtod(buf, nullptr) == v) break;
    }
    return buf;
  }
  void write(double v) { *out_ << shortest(v); }
  void write(int v) { *out_ << v; }
  void write(bool v) { *out_ << v; }
  void write(const std::string& v) { *out_ << v; }
  template <class E, std::enable_if_t<common::kHasEnumTable<E>, int> = 0>
  void write(E v) {
    *out_ << common::enumName(v);
  }
  template <int N>
  void write(const Eigen::Matrix<double, N, 1>& v) {
    *out_ << YAML::Flow << YAML::BeginSeq;
    for (int i = 0; i < N; ++i) *out_ << shortest(v[i]);
    *out_ << YAML::EndSeq;
  }
  void write(const std::vector<double>& v) {
    *out_ << YAML::Flow << YAML::BeginSeq;
    for (double x : v) *out_ << shortest(x);
    *out_ << YAML::EndSeq;
  }
  YAML::Emitter* out_;
};

}  // namespace tcmpc::config
