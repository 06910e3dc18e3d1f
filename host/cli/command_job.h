// The processes that run one shared command (`prt bake`, `prt compress`): this one alone, or
// the ranks of an MPI job when it was started by mpirun (host/dist/, docs/scale.md). Each rank
// reads its input and checks its options itself; the ranks then compare fingerprints, share
// the work, and rank 0 writes the file and prints the summary while the others wait for it.
#pragma once

#include <exception>
#include <memory>

namespace prt::dist {
class MpiSession;
}

namespace prt::cli {

class CommandJob {
 public:
  // `work` names what the command would share in the message of a prt built without MPI that
  // was started by mpirun ("a bake").
  explicit CommandJob(const char* work);
  ~CommandJob();
  CommandJob(const CommandJob&) = delete;
  CommandJob& operator=(const CommandJob&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool root() const { return rank_ == 0; }
  bool shared() const { return shared_; }  // under mpirun (-n 1 included)
  // The MPI session when shared(), else null (always null without MPI).
  const dist::MpiSession* session() const {
#if PRT_HAVE_MPI
    return session_.get();
#else
    return nullptr;
#endif
  }

  // Every rank waits for rank 0 (its file written, or the job aborted when that failed).
  void wait_for_root() const;
  // A failed command: alone, rethrown (main prints it). Under MPI a mismatch that every rank
  // found (dist::JobMismatch) is printed by rank 0 and ends every rank with status 1; any other
  // failure is printed with its rank and ends the whole job (MPI_Abort), since the other ranks
  // may be waiting for this one.
  [[noreturn]] void fail(const std::exception_ptr& error);

 private:
#if PRT_HAVE_MPI
  std::unique_ptr<dist::MpiSession> session_;
#endif
  bool shared_ = false;
  int rank_ = 0, size_ = 1;
};

}  // namespace prt::cli
