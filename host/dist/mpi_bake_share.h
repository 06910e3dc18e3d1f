// The bake shared by the ranks of an MPI job (host/bake/bake_share.h over MPI_COMM_WORLD).
//
// Batches: a counter in an MPI window on rank 0 (MPI_Win_allocate, one passive-target epoch
// for the share's life); a worker that wants a batch adds 1 to it with MPI_Fetch_and_op and
// bakes the batch of the index it got, so a rank with faster devices or cheaper vertices takes
// more batches. The batch size is rank 0's (broadcast by start()), the same on every rank.
// On one node Open MPI keeps the window in shared memory and the fetch never waits for rank 0;
// across nodes without RDMA atomics it may wait until rank 0 next enters MPI (at most one
// batch of its workers).
//
// Exchange: every rank's list of the vertex ranges it baked goes to all (MPI_Allgatherv); then
// each rank's ranges, merged where adjacent and cut into messages of at most kMessageBytes,
// travel straight between the bake's arrays (MPI_Type_create_hindexed, no copy): broadcast
// from their owner to all (to_all), or sent to rank 0 alone. Every rank runs the same sequence
// of calls, computed from the same lists.
//
// Testing hook (host/dist/test_failure.h): rank PRT_TEST_FAIL_RANK fails when it asks for batch
// PRT_TEST_FAIL_AFTER_BATCHES + 1 of the job (counted over every pass).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

#include <mpi.h>

#include "host/bake/bake_share.h"
#include "host/dist/mpi_session.h"
#include "host/dist/test_failure.h"

namespace prt::dist {

// The largest message of an exchange.
inline constexpr std::size_t kMessageBytes = std::size_t{64} << 20;

class MpiBakeShare final : public BakeShare {
 public:
  // Collective. Reads the testing hook's variables (InputError naming one that is not an
  // integer).
  explicit MpiBakeShare(const MpiSession& session);
  // Frees the window (collective) unless an exception is unwinding the stack: a failed rank
  // leaves through MpiSession::abort, and must not wait for ranks that never get here.
  ~MpiBakeShare() override;
  MpiBakeShare(const MpiBakeShare&) = delete;
  MpiBakeShare& operator=(const MpiBakeShare&) = delete;

  void start(std::size_t first, std::size_t last, std::size_t batch) override;
  bool next(std::size_t* begin, std::size_t* end) override;
  void exchange(float* data, std::size_t width, bool to_all) override;
  std::size_t progress(std::size_t local) const override;
  // Assumes every rank runs as many workers as this one.
  std::size_t workers(std::size_t local) const override { return local * session_.size(); }
  int processes() const override { return session_.size(); }

 private:
  void send_ranges(const std::vector<std::pair<std::uint64_t, std::uint64_t>>& ranges, int owner,
                   float* data, std::size_t width, bool to_all) const;

  const MpiSession& session_;
  int uncaught_ = 0;  // std::uncaught_exceptions() at construction
  MPI_Win window_ = MPI_WIN_NULL;
  std::uint64_t* counter_ = nullptr;  // rank 0's window memory
  std::mutex mutex_;                  // one MPI call at a time (MPI_THREAD_SERIALIZED)
  std::size_t first_ = 0, last_ = 0, batch_ = 1;
  // Progress: the vertices of the pass's earlier ranges, and of this one handed out so far.
  std::atomic<std::size_t> pass_base_{0}, seen_{0};
  std::vector<std::pair<std::uint64_t, std::uint64_t>> taken_;  // since the last exchange
  std::size_t batches_taken_ = 0;                               // over the job
  TestFailure failure_;  // checked under mutex_
};

}  // namespace prt::dist
