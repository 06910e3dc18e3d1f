#include "host/dist/mpi_cpca_share.h"

#include <mpi.h>

#include <algorithm>
#include <climits>
#include <cstdint>
#include <string>

#include "host/core/error.h"

namespace prt::dist {

MpiCpcaShare::MpiCpcaShare(const MpiSession& session)
    : session_(session), failure_("PRT_TEST_FAIL_AFTER_EXCHANGES", "exchanges") {
  if (!session.active()) throw InternalError("MpiCpcaShare: MPI is not initialised");
}

std::vector<cpca::Bytes> MpiCpcaShare::all_gather(const cpca::Bytes& mine) {
  failure_.check(session_.rank(), exchanges_);
  ++exchanges_;
  const int size = session_.size();
  const std::uint64_t length = mine.size();
  std::vector<std::uint64_t> lengths(static_cast<std::size_t>(size));
  MPI_Allgather(&length, 1, MPI_UINT64_T, lengths.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD);
  MPI_Datatype unit;
  MPI_Type_contiguous(static_cast<int>(kGatherUnit), MPI_BYTE, &unit);
  MPI_Type_commit(&unit);
  auto units = [](std::uint64_t bytes) { return (bytes + kGatherUnit - 1) / kGatherUnit; };
  std::vector<int> counts(static_cast<std::size_t>(size)), displs(counts.size());
  std::uint64_t total = 0;
  for (int r = 0; r < size; ++r) {
    const std::uint64_t u = units(lengths[static_cast<std::size_t>(r)]);
    if (u > INT_MAX || total > INT_MAX)
      throw InternalError("MpiCpcaShare: an exchange of " + std::to_string(total + u) +
                          " units of " + std::to_string(kGatherUnit) + " bytes");
    counts[static_cast<std::size_t>(r)] = static_cast<int>(u);
    displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
    total += u;
  }
  cpca::Bytes padded(units(length) * kGatherUnit, 0);
  std::copy(mine.begin(), mine.end(), padded.begin());
  cpca::Bytes all(total * kGatherUnit);
  MPI_Allgatherv(padded.data(), static_cast<int>(units(length)), unit, all.data(), counts.data(),
                 displs.data(), unit, MPI_COMM_WORLD);
  MPI_Type_free(&unit);
  std::vector<cpca::Bytes> out(static_cast<std::size_t>(size));
  for (int r = 0; r < size; ++r) {
    const auto at =
        all.begin() +
        static_cast<std::ptrdiff_t>(
            static_cast<std::uint64_t>(displs[static_cast<std::size_t>(r)]) * kGatherUnit);
    out[static_cast<std::size_t>(r)].assign(
        at, at + static_cast<std::ptrdiff_t>(lengths[static_cast<std::size_t>(r)]));
    if (r != session_.rank())
      received_ += static_cast<double>(lengths[static_cast<std::size_t>(r)]);
  }
  sent_ += static_cast<double>(length);
  return out;
}

}  // namespace prt::dist
