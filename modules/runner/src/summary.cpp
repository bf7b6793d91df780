#include "tcmpc/runner/summary.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace tcmpc::runner {
namespace {

using nlohmann::json;

json orNull(const std::optional<double>& v) {
  if (!v || !std::isfinite(*v)) return nullptr;
  return *v;
}

/// Writes each field under its key; undefined values (empty optionals, non-finite
/// numbers, the empty text of an EmptyIsNull field) are null.
class JsonWriter {
 public:
  explicit JsonWriter(json* out) : out_(out) {}

  template <class T>
  void operator()(const RecordField& f, const T& v) {
    (*out_)[f.key] = value(v);
  }
  void operator()(const RecordField& f, EmptyIsNull<const std::string> t) {
    (*out_)[f.key] = t.text.empty() ? json(nullptr) : json(t.text);
  }
  template <class S>
  void section(const RecordField& f, const S& sub, bool present) {
    if (!present) {
      (*out_)[f.key] = nullptr;
      return;
    }
    json o = json::object();
    JsonWriter w(&o);
    S::fields(sub, w);
    (*out_)[f.key] = std::move(o);
  }

 private:
  template <class T>
  static json value(const T& v) {
    return v;
  }
  static json value(const std::optional<double>& v) { return orNull(v); }
  static json value(const std::optional<bool>& v) { return v ? json(*v) : json(nullptr); }
  static json value(const Eigen::Vector4d& v) { return {v[0], v[1], v[2], v[3]}; }
  static json value(const std::vector<double>& v) {
    json a = json::array();
    for (double x : v) a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
    return a;
  }
  static json value(const std::vector<bool>& v) {
    json a = json::array();
    for (bool x : v) a.push_back(x);
    return a;
  }

  json* out_;
};

/// Reads each field from its key; a missing key or a value of the wrong type is an error
/// naming the (dotted) key.
class JsonReader {
 public:
  JsonReader(const json& in, std::string prefix) : in_(in), prefix_(std::move(prefix)) {}

  template <class T>
  void operator()(const RecordField& f, T& v) {
    read(f.key, at(f.key), v);
  }
  void operator()(const RecordField& f, EmptyIsNull<std::string> t) {
    const json& j = at(f.key);
    if (j.is_null()) {
      t.text.clear();
    } else {
      read(f.key, j, t.text);
    }
  }
  template <class S, class P>
  void section(const RecordField& f, S& sub, P&& present) {
    const json& j = at(f.key);
    const bool here = !j.is_null();
    if constexpr (std::is_same_v<P, bool&>) present = here;
    if (!here) return;
    if (!j.is_object()) fail(f.key, "an object");
    JsonReader r(j, name(f.key) + ".");
    S::fields(sub, r);
  }

 private:
  std::string name(const char* key) const { return prefix_ + key; }
  [[noreturn]] void fail(const char* key, const char* want) const {
    throw std::invalid_argument("summary.json: " + name(key) + ": must be " + want);
  }
  const json& at(const char* key) const {
    const auto it = in_.find(key);
    if (it == in_.end())
      throw std::invalid_argument("summary.json: " + name(key) + ": missing");
    return *it;
  }
  void read(const char* key, const json& j, std::string& v) const {
    if (!j.is_string()) fail(key, "a string");
    v = j.get<std::string>();
  }
  void read(const char* key, const json& j, bool& v) const {
    if (!j.is_boolean()) fail(key, "true or false");
    v = j.get<bool>();
  }
  void read(const char* key, const json& j, int& v) const {
    if (!j.is_number_integer()) fail(key, "an integer");
    v = j.get<int>();
  }
  void read(const char* key, const json& j, uint64_t& v) const {
    if (!j.is_number_unsigned() && !(j.is_number_integer() && j.get<int64_t>() >= 0))
      fail(key, "a count");
    v = j.get<uint64_t>();
  }
  template <class T, std::enable_if_t<std::is_same_v<T, std::size_t> &&
                                          !std::is_same_v<std::size_t, uint64_t>,
                                      int> = 0>
  void read(const char* key, const json& j, T& v) const {
    uint64_t u = 0;
    read(key, j, u);
    v = static_cast<T>(u);
  }
  void read(const char* key, const json& j, double& v) const {
    if (j.is_null()) {
      v = std::numeric_limits<double>::quiet_NaN();  // a non-finite value was written null
      return;
    }
    if (!j.is_number()) fail(key, "a number");
    v = j.get<double>();
  }
  void read(const char* key, const json& j, std::optional<double>& v) const {
    if (j.is_null()) {
      v.reset();
      return;
    }
    if (!j.is_number()) fail(key, "a number or null");
    v = j.get<double>();
  }
  void read(const char* key, const json& j, std::optional<bool>& v) const {
    if (j.is_null()) {
      v.reset();
      return;
    }
    if (!j.is_boolean()) fail(key, "true, false or null");
    v = j.get<bool>();
  }
  void read(const char* key, const json& j, std::vector<bool>& v) const {
    if (!j.is_array()) fail(key, "an array of true and false");
    v.clear();
    for (const json& x : j) {
      if (!x.is_boolean()) fail(key, "an array of true and false");
      v.push_back(x.get<bool>());
    }
  }
  void read(const char* key, const json& j, std::vector<double>& v) const {
    if (!j.is_array()) fail(key, "an array of numbers");
    v.clear();
    for (const json& x : j) {
      if (!x.is_null() && !x.is_number()) fail(key, "an array of numbers or null");
      v.push_back(x.is_null() ? std::numeric_limits<double>::quiet_NaN() : x.get<double>());
    }
  }
  void read(const char* key, const json& j, Eigen::Vector4d& v) const {
    if (!j.is_array() || j.size() != 4) fail(key, "an array of 4 numbers");
    for (int i = 0; i < 4; ++i) {
      if (!j[static_cast<size_t>(i)].is_number()) fail(key, "an array of 4 numbers");
      v[i] = j[static_cast<size_t>(i)].get<double>();
    }
  }

  const json& in_;
  std::string prefix_;
};

/// One markdown row per key: `| key | unit | meaning |`.
class DocWriter {
 public:
  explicit DocWriter(std::ostringstream* out, std::string prefix = {})
      : out_(out), prefix_(std::move(prefix)) {}

  template <class T>
  void operator()(const RecordField& f, const T&) {
    row(f);
  }
  template <class S>
  void section(const RecordField& f, const S& sub, bool) {
    row(f);
    DocWriter w(out_, prefix_ + f.key + ".");
    S::fields(sub, w);
  }

 private:
  void row(const RecordField& f) {
    *out_ << "| `" << prefix_ << f.key << "` | " << f.unit << " | " << f.meaning << " |\n";
  }
  std::ostringstream* out_;
  std::string prefix_;
};

}  // namespace

void RunSummary::deriveRates() {
  detection_rate.reset();
  if (frames_read > 0 && frames > 0)
    detection_rate = static_cast<double>(detected_frames) / frames;
  servo_detection_rate.reset();
  if (servo_frames > 0)
    servo_detection_rate = static_cast<double>(servo_detected_frames) / servo_frames;
}

json RunSummary::toJson() const {
  RunSummary derived = *this;  // the rates always follow the counts
  derived.deriveRates();
  json j = json::object();
  JsonWriter w(&j);
  fields(static_cast<const RunSummary&>(derived), w);
  return j;
}

RunSummary RunSummary::fromJson(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("summary.json: must be a JSON object");
  RunSummary s;
  JsonReader r(j, "");
  fields(s, r);
  return s;
}

std::string summaryKeysMarkdown() {
  std::ostringstream os;
  os << "| key | unit | meaning |\n|---|---|---|\n";
  DocWriter w(&os);
  const RunSummary s;
  RunSummary::fields(s, w);
  return os.str();
}

}  // namespace tcmpc::runner
