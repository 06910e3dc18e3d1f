#include "host/dist/mpi_launch.h"

#include <cstdlib>
#include <initializer_list>

namespace prt::dist {

bool launched_by_mpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(name) != nullptr) return true;
  return false;
}

}  // namespace prt::dist
