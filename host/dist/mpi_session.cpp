#include "host/dist/mpi_session.h"

#include <mpi.h>

#include <atomic>
#include <cstdlib>
#include <string>

#include "host/core/error.h"
#include "host/dist/mpi_launch.h"

namespace prt::dist {
namespace {
std::atomic<bool> session_exists{false};
}  // namespace

MpiSession::MpiSession() {
  if (session_exists.exchange(true)) throw InternalError("MpiSession: one per process");
  if (!launched_by_mpi()) return;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  active_ = true;
  if (provided < MPI_THREAD_SERIALIZED)
    throw InputError("mpirun", "the MPI library gives thread level " + std::to_string(provided) +
                                   ", below MPI_THREAD_SERIALIZED, which the bake's worker "
                                   "threads need");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  if (active_) MPI_Finalize();
  session_exists.store(false);
}

void MpiSession::barrier() const {
  if (active_) MPI_Barrier(MPI_COMM_WORLD);
}

void MpiSession::abort(int code) const {
  if (active_) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

}  // namespace prt::dist
