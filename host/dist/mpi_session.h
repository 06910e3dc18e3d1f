// MPI for one command: initialised (MPI_Init_thread, MPI_THREAD_SERIALIZED: any thread may
// call MPI, one at a time) when the process was started by an MPI launcher
// (host/dist/mpi_launch.h), else not at all, and then the process is rank 0 of 1. So `prt bake`
// without mpirun never touches the MPI runtime, and under `mpirun -n 1` it is rank 0 of 1
// through the same code as `-n N`.
//
// Failures: MPI's default error handler (MPI_ERRORS_ARE_FATAL) stays, so a failed MPI call ends
// the whole job with the runtime's message. abort() ends every rank (MPI_Abort): the way a rank
// that failed leaves, since the others may be waiting for it in a collective call. Open MPI's
// mpirun also ends the job when a rank dies of a signal or exits with a non-zero status.
#pragma once

namespace prt::dist {

class MpiSession {
 public:
  // One per process (MPI is initialised once): a second is an InternalError.
  MpiSession();
  // MPI_Finalize when this session initialised MPI (a collective call: every rank gets here).
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;

  bool active() const { return active_; }  // MPI initialised
  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  // Every rank waits here for every other (nothing without MPI).
  void barrier() const;
  // Ends every rank of the job with exit status `code` (the process alone without MPI).
  [[noreturn]] void abort(int code) const;

 private:
  bool active_ = false;
  int rank_ = 0, size_ = 1;
};

}  // namespace prt::dist
