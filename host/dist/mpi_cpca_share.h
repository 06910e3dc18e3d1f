// The compression shared by the ranks of an MPI job (host/cpca/cpca_share.h over
// MPI_COMM_WORLD): every rank holds the whole bake, and all_gather is one MPI_Allgather of the
// byte counts and one MPI_Allgatherv of the bytes, in units of kGatherUnit bytes (so that a
// rank's part may exceed 2^31 bytes), each rank's part padded to a whole unit.
//
// Testing hook (host/dist/test_failure.h): rank PRT_TEST_FAIL_RANK fails when it starts
// exchange PRT_TEST_FAIL_AFTER_EXCHANGES + 1 of the job.
#pragma once

#include <cstddef>
#include <vector>

#include "host/cpca/cpca_share.h"
#include "host/dist/mpi_session.h"
#include "host/dist/test_failure.h"

namespace prt::dist {

inline constexpr std::size_t kGatherUnit = 4096;

class MpiCpcaShare final : public cpca::CpcaShare {
 public:
  // Reads the testing hook's variables (InputError naming one that is not an integer).
  explicit MpiCpcaShare(const MpiSession& session);

  int rank() const override { return session_.rank(); }
  int processes() const override { return session_.size(); }
  std::vector<cpca::Bytes> all_gather(const cpca::Bytes& mine) override;

  // The exchanges so far, and the bytes this rank sent and received in them (its own part
  // not counted as received).
  std::size_t exchanges() const { return exchanges_; }
  double bytes_sent() const { return sent_; }
  double bytes_received() const { return received_; }

 private:
  const MpiSession& session_;
  TestFailure failure_;
  std::size_t exchanges_ = 0;
  double sent_ = 0, received_ = 0;
};

}  // namespace prt::dist
