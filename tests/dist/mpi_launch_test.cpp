// Whether a process was started by an MPI launcher (host/dist/mpi_launch.h), from each
// launcher's variable alone.
#include "host/dist/mpi_launch.h"

#include <gtest/gtest.h>

#include <cstdlib>

namespace {

constexpr const char* kVariables[] = {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"};

void clear_all() {
  for (const char* v : kVariables) unsetenv(v);
}

TEST(MpiLaunch, NoLauncherVariableMeansNoLauncher) {
  clear_all();
  EXPECT_FALSE(prt::dist::launched_by_mpi());
}

TEST(MpiLaunch, EachLauncherVariableAloneMeansALauncher) {
  for (const char* v : kVariables) {
    clear_all();
    ASSERT_EQ(setenv(v, "0", 1), 0);
    EXPECT_TRUE(prt::dist::launched_by_mpi()) << v;
  }
  clear_all();
}

}  // namespace
