// The run folder (docs/outputs.md): one run's config.yaml, steps.csv, summary.json,
// run.rawlog and what else it writes. A folder shows one run: opening it takes the
// folder's lock (a second writer is refused), refuses a folder that is, holds or lies
// inside one of the run's inputs, and removes what an earlier run left; summary.json, the
// file that says a run is complete, is written to a temporary name and renamed last.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace tcmpc::runner {

/// An output path that would overwrite or delete one of the run's inputs (exit 2).
class OutputOverlapsInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Another run holds the folder's lock (exit 3).
class FolderBusy : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RunFolder {
 public:
  /// The names of the files a run writes into its folder (autopilot.csv: live sim://).
  static constexpr const char* kRunFiles[] = {"config.yaml", "steps.csv", "summary.json",
                                              "run.rawlog", "autopilot.csv"};
  /// The folder of run.rawlog's external images (MRPT's <stem>_Images convention).
  static constexpr const char* kImagesDir = "run_Images";
  /// The lock file (flock) held while the run writes.
  static constexpr const char* kLockFile = ".tcmpc.lock";

  /// Creates `dir` (and parents) if missing, takes its lock and removes the files of an
  /// earlier run. @param inputs the run's input files and folders ("" entries ignored).
  /// @throws OutputOverlapsInput naming both paths, FolderBusy naming the holder,
  ///         std::runtime_error naming the path when it is not a writable folder.
  explicit RunFolder(const std::string& dir, const std::vector<std::string>& inputs = {});
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path file(const char* name) const { return dir_ / name; }

  /// Writes `text` to name.tmp, then renames it to `name` (atomic on POSIX).
  /// @throws std::runtime_error naming the file on a write error.
  void writeAtomically(const char* name, const std::string& text) const;

  /// True once a RunFolder of this process has opened `dir` (and so removed what earlier
  /// runs left there): what is in it now is this process's.
  static bool openedByThisProcess(const std::string& dir);

 private:
  std::filesystem::path dir_;
  int lock_fd_{-1};
};

/// Writes `text` to dir/name.tmp, then renames it to dir/name (atomic on POSIX).
/// @throws std::runtime_error naming the file on a write error.
void writeFileAtomically(const std::filesystem::path& dir, const char* name,
                         const std::string& text);

/// @throws OutputOverlapsInput when `output` (a file or folder the run writes) is an
/// input, holds one, or lies inside one, compared after resolving links.
/// @param what names the output in the message ("--out", "--dump-qp").
void checkNotAnInput(const std::string& output, const std::vector<std::string>& inputs,
                     const std::string& what);

}  // namespace tcmpc::runner
