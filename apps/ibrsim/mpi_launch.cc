#include "mpi_launch.h"

#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

namespace ibrsim {

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"}) {
    const char* s = std::getenv(v);
    if (s && std::atoi(s) > 1) return true;
  }
  return false;
}

std::string exec_beside_self(const char* program, char** argv) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "cannot find the running program (/proc/self/exe): " + ec.message();
  const std::string path = (self.parent_path() / program).string();
  argv[0] = const_cast<char*>(path.c_str());
  execv(path.c_str(), argv);
  return path + ": " + std::strerror(errno);
}

}  // namespace ibrsim
