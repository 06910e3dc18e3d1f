// The check that a shared job's ranks run the same thing: each rank's fingerprints of what it
// was given (options, input; host/dist/*_fingerprint.h) against rank 0's.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/dist/mpi_session.h"

namespace prt::dist {

// An error that every rank detects together, with the same message: the ranks can stop
// without MPI_Abort (rank 0 reports it, every rank finalises MPI and exits non-zero).
class JobMismatch : public InputError {
 public:
  explicit JobMismatch(const std::string& problem) : InputError("mpirun", problem) {}
};

// One thing the ranks must agree on: its fingerprint, and what a rank whose fingerprint differs
// did ("got other bake options than rank 0").
struct JobPart {
  std::uint64_t fingerprint = 0;
  std::string differs;
};

// Collective: throws JobMismatch on every rank when any rank's fingerprint of any part differs
// from rank 0's: "the ranks must VERB the same thing, but rank 1 (1 of them) DIFFERS[, and ...]:
// start every rank with the same command and input files", naming up to 8 ranks per part.
void check_same_job(const MpiSession& session, const std::string& verb,
                    const std::vector<JobPart>& parts);

}  // namespace prt::dist
