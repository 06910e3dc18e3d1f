#include "host/dist/mpi_bake_share.h"

#include <algorithm>
#include <exception>
#include <string>

#include "host/core/error.h"

namespace prt::dist {
namespace {

using Ranges = std::vector<std::pair<std::uint64_t, std::uint64_t>>;

constexpr int kExchangeTag = 18;

// Sorted, adjacent ranges merged.
Ranges merged(Ranges r) {
  std::sort(r.begin(), r.end());
  Ranges out;
  for (const auto& x : r) {
    if (!out.empty() && out.back().second == x.first)
      out.back().second = x.second;
    else
      out.push_back(x);
  }
  return out;
}

}  // namespace

MpiBakeShare::MpiBakeShare(const MpiSession& session)
    : session_(session),
      uncaught_(std::uncaught_exceptions()),
      failure_("PRT_TEST_FAIL_AFTER_BATCHES", "batches") {
  if (!session.active()) throw InternalError("MpiBakeShare: MPI is not initialised");
  const MPI_Aint bytes = session.root() ? MPI_Aint(sizeof(std::uint64_t)) : 0;
  MPI_Win_allocate(bytes, sizeof(std::uint64_t), MPI_INFO_NULL, MPI_COMM_WORLD, &counter_,
                   &window_);
  if (session.root()) *counter_ = 0;
  MPI_Win_lock_all(MPI_MODE_NOCHECK, window_);
  MPI_Barrier(MPI_COMM_WORLD);  // the counter is set before anyone reads it
}

MpiBakeShare::~MpiBakeShare() {
  if (std::uncaught_exceptions() > uncaught_) return;  // leaving for MpiSession::abort
  MPI_Win_unlock_all(window_);
  MPI_Win_free(&window_);
}

void MpiBakeShare::start(std::size_t first, std::size_t last, std::size_t batch) {
  std::lock_guard<std::mutex> lock(mutex_);
  // Every rank has taken its last batch of the previous range before the counter restarts.
  MPI_Barrier(MPI_COMM_WORLD);
  if (session_.root()) {
    const std::uint64_t zero = 0;
    MPI_Accumulate(&zero, 1, MPI_UINT64_T, 0, 0, 1, MPI_UINT64_T, MPI_REPLACE, window_);
    MPI_Win_flush(0, window_);
  }
  // After the reset on rank 0: no rank leaves the broadcast before rank 0 enters it.
  std::uint64_t agreed = std::max<std::size_t>(1, batch);
  MPI_Bcast(&agreed, 1, MPI_UINT64_T, 0, MPI_COMM_WORLD);
  pass_base_ += last_ - first_;
  seen_ = 0;
  first_ = first;
  last_ = last;
  batch_ = static_cast<std::size_t>(agreed);
}

bool MpiBakeShare::next(std::size_t* begin, std::size_t* end) {
  std::lock_guard<std::mutex> lock(mutex_);
  failure_.check(session_.rank(), batches_taken_);
  const std::uint64_t one = 1;
  std::uint64_t index = 0;
  MPI_Fetch_and_op(&one, &index, MPI_UINT64_T, 0, 0, MPI_SUM, window_);
  MPI_Win_flush(0, window_);
  if (index >= (last_ - first_ + batch_ - 1) / batch_) return false;
  *begin = first_ + static_cast<std::size_t>(index) * batch_;
  *end = std::min(last_, *begin + batch_);
  taken_.emplace_back(*begin, *end);
  ++batches_taken_;
  seen_ = std::max<std::size_t>(seen_, *end - first_);
  return true;
}

std::size_t MpiBakeShare::progress(std::size_t local) const {
  return std::max(local, pass_base_.load() + seen_.load());
}

void MpiBakeShare::send_ranges(const Ranges& ranges, int owner, float* data, std::size_t width,
                               bool to_all) const {
  if (!to_all && owner == 0) return;  // rank 0's own vertices are in place
  const int me = session_.rank();
  if (!to_all && me != owner && me != 0) return;
  const std::size_t vertex_bytes = width * sizeof(float);
  const std::size_t per_message = std::max<std::size_t>(1, kMessageBytes / vertex_bytes);
  std::vector<int> lengths;
  std::vector<MPI_Aint> offsets;
  std::size_t in_message = 0;
  auto flush = [&] {
    if (lengths.empty()) return;
    MPI_Datatype type;
    MPI_Type_create_hindexed(static_cast<int>(lengths.size()), lengths.data(), offsets.data(),
                             MPI_FLOAT, &type);
    MPI_Type_commit(&type);
    if (to_all)
      MPI_Bcast(data, 1, type, owner, MPI_COMM_WORLD);
    else if (me == owner)
      MPI_Send(data, 1, type, 0, kExchangeTag, MPI_COMM_WORLD);
    else
      MPI_Recv(data, 1, type, owner, kExchangeTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    MPI_Type_free(&type);
    lengths.clear();
    offsets.clear();
    in_message = 0;
  };
  for (auto [b, e] : ranges) {
    while (b < e) {
      const std::size_t n = std::min<std::size_t>(e - b, per_message - in_message);
      lengths.push_back(static_cast<int>(n * width));
      offsets.push_back(static_cast<MPI_Aint>(b * vertex_bytes));
      in_message += n;
      b += n;
      if (in_message == per_message) flush();
    }
  }
  flush();
}

void MpiBakeShare::exchange(float* data, std::size_t width, bool to_all) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int size = session_.size();
  const Ranges mine = merged(taken_);
  std::vector<std::uint64_t> flat;
  for (const auto& [b, e] : mine) {
    flat.push_back(b);
    flat.push_back(e);
  }
  const int count = static_cast<int>(flat.size());
  std::vector<int> counts(size), displs(size);
  MPI_Allgather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  int total = 0;
  for (int r = 0; r < size; ++r) {
    displs[r] = total;
    total += counts[r];
  }
  std::vector<std::uint64_t> all(static_cast<std::size_t>(total));
  MPI_Allgatherv(flat.data(), count, MPI_UINT64_T, all.data(), counts.data(), displs.data(),
                 MPI_UINT64_T, MPI_COMM_WORLD);
  for (int r = 0; r < size; ++r) {
    Ranges theirs;
    for (int i = 0; i < counts[r]; i += 2)
      theirs.emplace_back(all[static_cast<std::size_t>(displs[r] + i)],
                          all[static_cast<std::size_t>(displs[r] + i + 1)]);
    send_ranges(theirs, r, data, width, to_all);
  }
  taken_.clear();
  pass_base_ = 0;
  seen_ = 0;
  first_ = last_ = 0;
}

}  // namespace prt::dist
