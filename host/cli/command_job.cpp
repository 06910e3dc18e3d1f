#include "host/cli/command_job.h"

#include <cstdlib>
#include <string>

#include "host/cli/commands.h"
#include "host/core/error.h"
#include "host/dist/mpi_launch.h"
#if PRT_HAVE_MPI
#include "host/dist/mpi_job_check.h"
#include "host/dist/mpi_session.h"
#endif

namespace prt::cli {

CommandJob::CommandJob(const char* work) {
#if PRT_HAVE_MPI
  (void)work;
  session_ = std::make_unique<dist::MpiSession>();
  shared_ = session_->active();
  rank_ = session_->rank();
  size_ = session_->size();
  if (!shared_) session_.reset();
#else
  if (dist::launched_by_mpi())
    throw InputError("mpirun", std::string("this prt was built without MPI (PRT_MPI off): it "
                                           "cannot share ") +
                                   work + " between ranks; run it without mpirun");
#endif
}

CommandJob::~CommandJob() = default;

void CommandJob::wait_for_root() const {
#if PRT_HAVE_MPI
  if (shared()) session_->barrier();
#endif
}

void CommandJob::fail(const std::exception_ptr& error) {
#if PRT_HAVE_MPI
  if (shared()) {
    try {
      std::rethrow_exception(error);
    } catch (const dist::JobMismatch&) {
      const int code = root() ? print_error(error) : 1;
      session_->barrier();  // printed before any rank leaves (mpirun then ends the job)
      session_.reset();     // MPI_Finalize
      std::exit(code);
    } catch (...) {
    }
    const int code = print_error(
        error, "rank " + std::to_string(rank()) + " of " + std::to_string(size()) + ": ");
    session_->abort(code);
  }
#endif
  std::rethrow_exception(error);
}

}  // namespace prt::cli
