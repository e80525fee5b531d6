#include <dlfcn.h>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "tuning/internal/pagmo_module.h"

#ifndef FOTUNE_PAGMO_MODULE_BUILD_PATH
#error "FOTUNE_PAGMO_MODULE_BUILD_PATH must name libfotune_pagmo.so in the build tree"
#endif

namespace fotune::tuning::internal {

namespace {

constexpr const char* kModuleName = "libfotune_pagmo.so";

std::vector<std::string> Candidates() {
  std::vector<std::string> out;
  if (const char* env = std::getenv("FOTUNE_PAGMO_MODULE"); env != nullptr && *env != '\0') {
    out.emplace_back(env);
  }
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&Pagmo), &info) != 0 && info.dli_fname != nullptr) {
    std::error_code ec;
    std::filesystem::path self = std::filesystem::canonical(info.dli_fname, ec);
    if (!ec) {
      const std::filesystem::path dir = self.parent_path();
      out.push_back((dir / kModuleName).string());
      out.push_back((dir / ".." / "lib" / "fotune" / kModuleName).lexically_normal().string());
      out.push_back((dir / ".." / ".." / "fotune" / kModuleName).lexically_normal().string());
    }
  }
  out.emplace_back(FOTUNE_PAGMO_MODULE_BUILD_PATH);
  return out;
}

const PagmoApi* Load() {
  std::string tried;
  for (const std::string& path : Candidates()) {
    if (!std::filesystem::exists(path)) {
      tried += fmt::format("\n  {}: no such file", path);
      continue;
    }
    void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      tried += fmt::format("\n  {}: {}", path, dlerror());
      continue;
    }
    using Entry = const PagmoApi* (*)();
    auto entry = reinterpret_cast<Entry>(dlsym(handle, kPagmoApiSymbol));
    const PagmoApi* api = entry != nullptr ? entry() : nullptr;
    if (api != nullptr && api->version == 2) return api;  // the handle stays open
    tried += fmt::format("\n  {}: no {} of version 2", path, kPagmoApiSymbol);
    dlclose(handle);
  }
  throw std::runtime_error(
      fmt::format("cannot load fotune's pagmo2 module ({}; NSGA-II, hypervolumes and the pagmo: "
                  "optimizers need it), tried:{}",
                  kModuleName, tried));
}

}  // namespace

const PagmoApi& Pagmo() {
  static const PagmoApi* api = Load();  // a failed load throws, and the next call tries again
  return *api;
}

}  // namespace fotune::tuning::internal
