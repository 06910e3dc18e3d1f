#include "host/dist/mpi_bake_job.h"

#include <mpi.h>

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace prt::dist {

void check_same_bake(const MpiSession& session, std::uint64_t options_fingerprint,
                     std::uint64_t mesh_fingerprint) {
  check_same_job(session, "bake",
                 {{options_fingerprint, "got other bake options than rank 0"},
                  {mesh_fingerprint,
                   "read another mesh than rank 0 (after --flip and --subdivide-to)"}});
}

void reduce_bake_stats(const MpiSession& session, BakeStats& stats) {
  const std::uint64_t rays = stats.rays;
  std::uint64_t all_rays = 0;
  MPI_Reduce(&rays, &all_rays, 1, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
  const double sums[2] = {stats.ray_seconds, stats.integrate_seconds};
  double all_sums[2] = {0, 0};
  MPI_Reduce(sums, all_sums, 2, MPI_DOUBLE, MPI_SUM, 0, MPI_COMM_WORLD);
  const double longest[2] = {stats.seconds, stats.setup_seconds};
  double all_longest[2] = {0, 0};
  MPI_Reduce(longest, all_longest, 2, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
  // The devices: each rank's as JSON text, gathered to rank 0.
  nlohmann::json devices = nlohmann::json::array();
  for (const BakeDeviceStats& d : stats.devices)
    devices.push_back({d.name, d.batches, d.vertices, d.integrate_seconds});
  const std::string text = devices.dump();
  const int length = static_cast<int>(text.size());
  const int size = session.size();
  std::vector<int> lengths(static_cast<std::size_t>(size)), displs(lengths.size());
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  int total = 0;
  for (int r = 0; r < size; ++r) {
    displs[r] = total;
    total += lengths[r];
  }
  std::string all_text(session.root() ? static_cast<std::size_t>(total) : 0, '\0');
  MPI_Gatherv(text.data(), length, MPI_CHAR, all_text.data(), lengths.data(), displs.data(),
              MPI_CHAR, 0, MPI_COMM_WORLD);
  if (!session.root()) return;
  stats.rays = all_rays;
  stats.ray_seconds = all_sums[0];
  stats.integrate_seconds = all_sums[1];
  stats.seconds = all_longest[0];
  stats.setup_seconds = all_longest[1];
  stats.devices.clear();
  for (int r = 0; r < size; ++r)
    for (const auto& d : nlohmann::json::parse(all_text.substr(displs[r], lengths[r]))) {
      BakeDeviceStats ds;
      ds.name = "rank " + std::to_string(r) + ": " + d[0].get<std::string>();
      ds.batches = d[1].get<std::size_t>();
      ds.vertices = d[2].get<std::size_t>();
      ds.integrate_seconds = d[3].get<double>();
      stats.devices.push_back(ds);
    }
}

}  // namespace prt::dist
