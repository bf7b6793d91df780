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

/// Length (2 to 4) of the UTF-8 multi-byte sequence starting at s[i]: a lead byte followed
/// by its continuation bytes 10xxxxxx, all inside s; 0 when there is none. Overlong forms
/// and surrogates are let through: this recognises UTF-8 text, it does not police it.
inline size_t utf8SequenceLength(const std::string& s, size_t i) {
  const auto c = static_cast<unsigned char>(s[i]);
  const size_t n = (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k)
    if ((static_cast<unsigned char>(s[i + k]) >> 6) != 0x2) return 0;
  return n;
}

/// Text for a message: control bytes and bytes that are not UTF-8 become \xNN, so a key or
/// value from a hostile file or command line cannot garble the terminal, and an invisible
/// byte (a stray BOM, a NUL) shows. Valid UTF-8 stays as it is.
inline std::string printable(const std::string& s) {
  std::string out;
  const auto hex = [&out](unsigned char c) {
    static const char* d = "0123456789ABCDEF";
    out += "\\x";
    out += d[c >> 4];
    out += d[c & 15];
  };
  for (size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7F) {
      hex(c);
      ++i;
      continue;
    }
    if (c < 0x80) {
      out += s[i++];
      continue;
    }
    const size_t n = utf8SequenceLength(s, i);
    if (n == 0) {
      hex(c);
      ++i;
      continue;
    }
    out.append(s, i, n);
    i += n;
  }
  return out;
}

/// Appends `n` in YAML flow form ("[1, [2, 3]]", "{a: 1}", null as "~") to `out`, stopping
/// once `out` is longer than `max_chars`: a hostile value can be megabytes long, or an
/// alias bomb far longer. yaml-cpp's emitter would keep a block-style node in block style.
inline void appendFlow(const YAML::Node& n, size_t max_chars, std::string* out) {
  if (out->size() > max_chars) return;
  if (!n.IsDefined() || n.IsNull()) {
    *out += "~";
  } else if (n.IsScalar()) {
    *out += n.Scalar();
  } else {
    const bool seq = n.IsSequence();
    *out += seq ? "[" : "{";
    bool first = true;
    for (const auto& e : n) {
      if (out->size() > max_chars) break;
      *out += first ? "" : ", ";
      first = false;
      if (seq) {
        appendFlow(e, max_chars, out);
      } else {
        appendFlow(e.first, max_chars, out);
        *out += ": ";
        appendFlow(e.second, max_chars, out);
      }
    }
    *out += seq ? "]" : "}";
  }
}

/// A node as a message shows it: a scalar quoted, anything else in flow form, cut at
/// `max_chars`, null as "(no value)"; printable() either way.
inline std::string describeNode(const YAML::Node& n, size_t max_chars = 60) {
  if (!n.IsDefined() || n.IsNull()) return "(no value)";
  std::string text;
  if (n.IsScalar()) {
    text = "'" + n.Scalar() + "'";
  } else {
    appendFlow(n, max_chars, &text);
  }
  if (text.size() > max_chars) text = text.substr(0, max_chars) + "...";
  return printable(text);
}

/// A mapping key as a name: the scalar's text; keys that are lists, mappings or null are
/// shown in flow form (loadConfig rejects them before any reader sees them).
inline std::string keyName(const YAML::Node& key) {
  if (key.IsScalar()) return key.Scalar();
  std::string text;
  appendFlow(key, 40, &text);
  return text;
}

class YamlReader {
 public:
  YamlReader(const YAML::Node& node, std::string prefix, std::vector<std::string>* errors)
      : node_(node), prefix_(std::move(prefix)), errors_(errors) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) {
      errors_->push_back((prefix_.empty() ? std::string("top level")
                                          : printable(prefix_) + " = " + describeNode(node_)) +
                         ": must be a mapping of keys to values (a section)");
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
      const std::string k = keyName(kv.first);
      if (!seen_.count(k)) {
        // Name the full dotted key down to the first leaf: "no.such.key", not "no".
        errors_->push_back("unknown key '" + printable(firstLeaf(join(k.c_str()), kv.second)) +
                           "'");
      }
    }
  }

 private:
  std::string join(const char* k) const { return prefix_.empty() ? k : prefix_ + "." + k; }
  /// "a.b" + {c: {d: 1}} -> "a.b.c.d". Recursion, not node assignment: assigning one
  /// yaml-cpp node to another rewrites the tree.
  static std::string firstLeaf(const std::string& path, const YAML::Node& n) {
    if (!n.IsMap() || n.size() == 0) return path;
    const auto first = n.begin();
    return firstLeaf(path + "." + keyName(first->first), first->second);
  }
  void typeError(const std::string& key, const YAML::Node& n, const char* want) {
    errors_->push_back(printable(key) + " = " + describeNode(n) + ": must be " + want);
  }
  void read(const std::string& key, const YAML::Node& n, double& v) {
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v)) typeError(key, n, "a number");
  }
  void read(const std::string& key, const YAML::Node& n, int& v) {
    if (n.IsScalar() && YAML::convert<int>::decode(n, v)) return;
    long long wide = 0;
    if (n.IsScalar() && YAML::convert<long long>::decode(n, wide))  // an integer, too large
      return typeError(key, n, "an integer in [-2147483648, 2147483647]");
    typeError(key, n, "an integer");
  }
  void read(const std::string& key, const YAML::Node& n, bool& v) {
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) typeError(key, n, "true or false");
  }
  void read(const std::string& key, const YAML::Node& n, std::string& v) {
    if (n.IsNull()) return typeError(key, n, "a string (write \"\" for an empty one)");
    if (!n.IsScalar()) return typeError(key, n, "a string");
    v = n.Scalar();
  }
  template <class E, std::enable_if_t<common::kHasEnumTable<E>, int> = 0>
  void read(const std::string& key, const YAML::Node& n, E& v) {
    const std::string want = "one of " + common::enumChoices<E>();
    if (!n.IsScalar()) return typeError(key, n, want.c_str());
    const std::optional<E> e = common::enumFromName<E>(n.Scalar());
    if (!e) return typeError(key, n, want.c_str());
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
  static std::string shortest(double v) { return common::roundTripText(v, 15); }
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
