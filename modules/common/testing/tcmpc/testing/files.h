// Test utility: read back what a run wrote (whole files, CSV rows and fields).
#pragma once

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace tcmpc::testing {

/// The bytes of a file ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Writes `text` to `p`, replacing it (by default the stand-in for an earlier run's file).
inline void touch(const std::filesystem::path& p, const std::string& text = "old\n") {
  std::ofstream(p) << text;
}

/// The lines of a text, without their newlines.
inline std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string l; std::getline(ss, l);) out.push_back(l);
  return out;
}

/// The fields of one steps.csv line, split on commas (its quoted fault text has none); a
/// trailing comma is a last, empty field.
inline std::vector<std::string> csvFields(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

/// Every file and folder under `root` (relative path -> its bytes, "" for a folder; a
/// file as root: its name -> its bytes; nothing when root is missing), so that one
/// comparison says an input was not added to, removed from or changed.
inline std::map<std::string, std::string> snapshot(const std::filesystem::path& root) {
  namespace fs = std::filesystem;
  std::map<std::string, std::string> s;
  if (fs::is_regular_file(root)) {
    s[root.filename().string()] = slurp(root);
    return s;
  }
  if (!fs::exists(root)) return s;
  for (const auto& e : fs::recursive_directory_iterator(root))
    s[fs::relative(e.path(), root).string()] = e.is_regular_file() ? slurp(e.path()) : "";
  return s;
}

}  // namespace tcmpc::testing
