// The run folder (DESIGN section 10): one run's config.yaml, steps.csv, summary.json and
// run.rawlog. A folder never mixes files of two runs: opening it removes the run files an
// earlier run left, and summary.json, the file that says a run is complete, is written to
// a temporary name and renamed into place last.
#pragma once

#include <filesystem>
#include <string>

namespace tcmpc::runner {

class RunFolder {
 public:
  /// The names of the files a run writes into its folder.
  static constexpr const char* kRunFiles[] = {"config.yaml", "steps.csv", "summary.json",
                                              "run.rawlog"};
  /// The folder of run.rawlog's external images (MRPT's <stem>_Images convention).
  static constexpr const char* kImagesDir = "run_Images";

  /// Creates `dir` (and parents) if missing and removes the run files of an earlier run.
  /// @throws std::runtime_error naming the path when it is not a writable folder.
  explicit RunFolder(const std::string& dir);

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path file(const char* name) const { return dir_ / name; }

  /// Writes `text` to name.tmp, then renames it to `name` (atomic on POSIX).
  /// @throws std::runtime_error naming the file on a write error.
  void writeAtomically(const char* name, const std::string& text) const;

 private:
  std::filesystem::path dir_;
};

}  // namespace tcmpc::runner
