#include "app/run/cluster.hpp"

#include <dlfcn.h>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace biasreg::app {

bool launched_by_mpi() {
  // Open MPI's mpirun, then the PMI and PMIx launchers (MPICH's hydra, Slurm).
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

std::unique_ptr<Cluster> join_cluster() {
  if (!launched_by_mpi()) return nullptr;
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates;
  if (const char* path = std::getenv("BIASREG_MPI_PLUGIN")) candidates.emplace_back(path);
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) {
    candidates.push_back(exe.parent_path() / "libbiasreg_mpi.so");  // the build tree
    candidates.push_back(exe.parent_path().parent_path() / "lib" / "biasreg" /
                         "libbiasreg_mpi.so");  // an install
  }
  std::string tried;
  for (const fs::path& candidate : candidates) {
    if (!fs::exists(candidate, error)) {
      tried += fmt::format("\n  {}: not there", candidate.string());
      continue;
    }
    // RTLD_GLOBAL: Open MPI's own components resolve symbols of libmpi.
    void* handle = ::dlopen(candidate.c_str(), RTLD_NOW | RTLD_GLOBAL);
    if (handle == nullptr) {
      tried += fmt::format("\n  {}: {}", candidate.string(), ::dlerror());
      continue;
    }
    using Join = Cluster* (*)();
    const auto join = reinterpret_cast<Join>(::dlsym(handle, "biasreg_join_mpi"));
    if (join == nullptr) {
      tried += fmt::format("\n  {}: no biasreg_join_mpi", candidate.string());
      continue;
    }
    return std::unique_ptr<Cluster>(join());  // the plugin stays loaded
  }
  throw std::runtime_error(
      "started by an MPI launcher, but this biasreg has no MPI support (build it with Open MPI "
      "installed: apt-get install libopenmpi-dev openmpi-bin):" +
      tried);
}

}  // namespace biasreg::app
