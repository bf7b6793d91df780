#include "tcmpc/runner/run_folder.h"

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace tcmpc::runner {

RunFolder::RunFolder(const std::string& dir) : dir_(dir) {
  std::error_code ec;
  if (std::filesystem::exists(dir_, ec) && !std::filesystem::is_directory(dir_, ec))
    throw std::runtime_error(dir + ": exists and is not a folder");
  std::filesystem::create_directories(dir_, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create (" + ec.message() + ")");
  for (const char* name : kRunFiles) {
    for (const std::string& f : {std::string(name), std::string(name) + ".tmp"}) {
      std::filesystem::remove(dir_ / f, ec);
      if (ec)
        throw std::runtime_error((dir_ / f).string() +
                                 ": cannot remove the file of an earlier run (" + ec.message() +
                                 ")");
    }
  }
  // The images an earlier --save-images run stored beside its run.rawlog.
  std::filesystem::remove_all(dir_ / kImagesDir, ec);
  if (ec)
    throw std::runtime_error((dir_ / kImagesDir).string() +
                             ": cannot remove the images of an earlier run (" + ec.message() + ")");
}

void RunFolder::writeAtomically(const char* name, const std::string& text) const {
  const std::filesystem::path final_path = dir_ / name;
  const std::filesystem::path tmp = dir_ / (std::string(name) + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, final_path, ec);
  if (ec) throw std::runtime_error(final_path.string() + ": cannot rename (" + ec.message() + ")");
}

}  // namespace tcmpc::runner
