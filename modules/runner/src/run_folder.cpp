#include "tcmpc/runner/run_folder.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <mutex>
#include <set>
#include <system_error>

namespace tcmpc::runner {
namespace {

namespace fs = std::filesystem;

/// `inner` is `outer` or lies inside it (both resolved).
bool within(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // a trailing separator
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}

fs::path resolved(const std::string& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) r = fs::absolute(p, ec).lexically_normal();
  return r;
}

/// Takes the folder's lock; the pid of the holder is written into it.
int lockFolder(const fs::path& dir) {
  const fs::path lock = dir / RunFolder::kLockFile;
  const int fd = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(lock.string() + ": cannot create the run folder's lock");
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    char buf[32] = {};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    ::close(fd);
    const std::string pid = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "unknown";
    throw FolderBusy(dir.string() + ": another run is writing into this folder (pid " + pid +
                     "): wait for it, or give another --out");
  }
  const std::string pid = std::to_string(::getpid());
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
    // The pid is for the message of a second writer only: the lock holds without it.
  }
  return fd;
}

std::mutex opened_mutex;
std::set<fs::path> opened_folders;  // resolved

}  // namespace

bool RunFolder::openedByThisProcess(const std::string& dir) {
  std::lock_guard<std::mutex> lock(opened_mutex);
  return opened_folders.count(resolved(dir)) > 0;
}

void checkNotAnInput(const std::string& output, const std::vector<std::string>& inputs,
                     const std::string& what) {
  if (output.empty()) return;
  const fs::path out = resolved(output);
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    const fs::path p = resolved(in);
    if (within(out, p) || within(p, out))
      throw OutputOverlapsInput(what + " " + output + ": " +
                                (out == p ? "is the input " : within(out, p) ? "lies inside the input "
                                                                            : "holds the input ") +
                                in + ", which the run would overwrite or delete: choose another");
  }
}

RunFolder::RunFolder(const std::string& dir, const std::vector<std::string>& inputs) : dir_(dir) {
  checkNotAnInput(dir, inputs, "--out");
  std::error_code ec;
  if (fs::exists(dir_, ec) && !fs::is_directory(dir_, ec))
    throw std::runtime_error(dir + ": exists and is not a folder");
  fs::create_directories(dir_, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create (" + ec.message() + ")");
  lock_fd_ = lockFolder(dir_);
  for (const char* name : kRunFiles) {
    for (const std::string& f : {std::string(name), std::string(name) + ".tmp"}) {
      fs::remove(dir_ / f, ec);
      if (ec) {
        ::close(lock_fd_);
        throw std::runtime_error((dir_ / f).string() +
                                 ": cannot remove the file of an earlier run (" + ec.message() +
                                 ")");
      }
    }
  }
  // The images an earlier --save-images run stored beside its run.rawlog.
  fs::remove_all(dir_ / kImagesDir, ec);
  if (ec) {
    ::close(lock_fd_);
    throw std::runtime_error((dir_ / kImagesDir).string() +
                             ": cannot remove the images of an earlier run (" + ec.message() + ")");
  }
  std::lock_guard<std::mutex> lock(opened_mutex);
  opened_folders.insert(resolved(dir));
}

RunFolder::~RunFolder() {
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
}

void RunFolder::writeAtomically(const char* name, const std::string& text) const {
  writeFileAtomically(dir_, name, text);
}

void writeFileAtomically(const fs::path& dir, const char* name, const std::string& text) {
  const fs::path final_path = dir / name;
  const fs::path tmp = dir / (std::string(name) + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  std::error_code ec;
  fs::rename(tmp, final_path, ec);
  if (ec) throw std::runtime_error(final_path.string() + ": cannot rename (" + ec.message() + ")");
}

}  // namespace tcmpc::runner
