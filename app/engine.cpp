#include "engine.h"

#include <dlfcn.h>

#include <filesystem>
#include <string>

#include "tcmpc/common/error.h"

namespace tcmpc::cli {

namespace {

using EntryPoint = const Engine* (*)(int abi, unsigned long engine_size);

constexpr const char* kLibrary = "libtcmpc-ibvs-engine.so";

/// The engine beside this program (the build puts both in build/bin).
std::string libraryPath() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec)
    throw common::Error(common::ErrorKind::kInternal,
                        "cannot find the flight engine: /proc/self/exe: " + ec.message());
  return (self.parent_path() / kLibrary).string();
}

[[noreturn]] void fail(const std::string& path, const std::string& why) {
  throw common::Error(common::ErrorKind::kInternal,
                      "cannot load the flight engine " + path + ": " + why +
                          " (it is built beside tcmpc-ibvs: cmake --build build)");
}

const Engine& load() {
  const std::string path = libraryPath();
  // RTLD_LAZY as for a program (binding all of its calls up front costs 30 ms);
  // RTLD_LOCAL: its libraries stay its own, and it exports only its entry point.
  void* library = ::dlopen(path.c_str(), RTLD_LAZY | RTLD_LOCAL);
  if (!library) fail(path, ::dlerror());
  const auto entry = reinterpret_cast<EntryPoint>(::dlsym(library, "tcmpc_ibvs_engine"));
  if (!entry) fail(path, "no entry point tcmpc_ibvs_engine");
  const Engine* e = entry(kEngineAbi, sizeof(Engine));
  if (!e) fail(path, "it was built from another version of this program");
  return *e;  // the library stays loaded until the program ends
}

}  // namespace

const Engine& engine() {
  static const Engine& loaded = load();
  return loaded;
}

EngineResources::~EngineResources() {
  if (resources_) engine().delete_resources(resources_);
}

runner::RunResources* EngineResources::get() {
  if (!resources_) resources_ = engine().new_resources();
  return resources_;
}

}  // namespace tcmpc::cli
