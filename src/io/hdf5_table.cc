#include "io/hdf5_table.h"

#include <dlfcn.h>

#include <filesystem>
#include <mutex>

#include "core/error.h"

namespace ibrsim {

namespace {

using Entry = decltype(&ibrsim_csv_to_hdf5);

struct Plugin {
  Entry entry = nullptr;
  std::string error;  // why it did not open
};

// Opened once, never closed (HDF5 keeps global state until the process ends).
const Plugin& plugin() {
  static Plugin p;
  static std::once_flag once;
  std::call_once(once, [] {
#ifndef IBRSIM_HDF5_PLUGIN
    p.error = "this build has no HDF5 (install libhdf5-dev)";
#else
    std::vector<std::string> candidates;
    Dl_info info;
    if (dladdr(reinterpret_cast<void*>(&hdf5_available), &info) != 0 && info.dli_fname)
      candidates.push_back((std::filesystem::path(info.dli_fname).parent_path() /
                            std::filesystem::path(IBRSIM_HDF5_PLUGIN).filename())
                               .string());
    candidates.push_back(IBRSIM_HDF5_PLUGIN);
    for (const std::string& c : candidates) {
      void* h = dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!h) {
        p.error += (p.error.empty() ? "" : "; ") + std::string(dlerror());
        continue;
      }
      p.entry = reinterpret_cast<Entry>(dlsym(h, "ibrsim_csv_to_hdf5"));
      if (p.entry) return;
      p.error += (p.error.empty() ? "" : "; ") + c + ": no entry point ibrsim_csv_to_hdf5";
    }
    p.error = "the HDF5 writer could not be loaded: " + p.error;
#endif
  });
  return p;
}

}  // namespace

bool hdf5_available() {
  return plugin().entry != nullptr;
}

void csv_to_hdf5(const std::string& csv_path, const std::string& h5_path,
                 const std::vector<bool>& numeric) {
  const Plugin& p = plugin();
  if (!p.entry) throw InputError({h5_path, 0, {}}, "", p.error);
  std::vector<unsigned char> flags(numeric.begin(), numeric.end());
  char path[4096], reason[4096];
  if (p.entry(csv_path.c_str(), h5_path.c_str(), flags.data(), flags.size(), path, reason,
              sizeof path) != 0)
    throw OutputError(path, reason);
}

}  // namespace ibrsim
