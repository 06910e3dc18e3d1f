#include "host/dist/mpi_job_check.h"

#include <mpi.h>

namespace prt::dist {

void check_same_job(const MpiSession& session, const std::string& verb,
                    const std::vector<JobPart>& parts) {
  const int size = session.size();
  const std::size_t n = parts.size();
  std::vector<std::uint64_t> mine(n);
  for (std::size_t i = 0; i < n; ++i) mine[i] = parts[i].fingerprint;
  std::vector<std::uint64_t> all(n * static_cast<std::size_t>(size));
  MPI_Allgather(mine.data(), static_cast<int>(n), MPI_UINT64_T, all.data(), static_cast<int>(n),
                MPI_UINT64_T, MPI_COMM_WORLD);
  constexpr int kNamed = 8;
  std::string problem;
  for (std::size_t i = 0; i < n; ++i) {
    std::string list;
    int bad = 0;
    for (int r = 1; r < size; ++r)
      if (all[static_cast<std::size_t>(r) * n + i] != all[i] && bad++ < kNamed)
        list += (list.empty() ? "" : ", ") + std::to_string(r);
    if (bad == 0) continue;
    problem += std::string(problem.empty() ? "" : ", and ") + (bad == 1 ? "rank " : "ranks ") +
               list + (bad > kNamed ? ", ..." : "") + " (" + std::to_string(bad) + " of them) " +
               parts[i].differs;
  }
  if (problem.empty()) return;
  throw JobMismatch("the ranks must " + verb + " the same thing, but " + problem +
                    ": start every rank with the same command and input files");
}

}  // namespace prt::dist
