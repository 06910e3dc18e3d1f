#include "host/pipeline/footprint.h"

#include <algorithm>
#include <cstdio>

#include "host/core/error.h"
#include "host/io/bake_file.h"
#include "host/io/cpca_file.h"

namespace prt {
namespace {

constexpr std::uint64_t kHeaderBytes = 64 << 10;  // header section, strings and checksums

std::uint64_t mesh_bytes(std::uint64_t vertices, std::uint64_t triangles) {
  return 48 * vertices + 12 * triangles;  // positions and frames, indices (bake_file.h)
}

}  // namespace

Footprint bake_footprint(const Mesh& mesh, const BakeOptions& o) {
  const std::uint64_t V = mesh.positions.size(), T = mesh.triangles.size();
  const int channels = bake_channels(o, mesh);
  std::uint64_t per_vertex = bake_transfer_bytes_per_vertex(o, mesh);
  if (o.material.medium) per_vertex = per_vertex / static_cast<std::uint64_t>(channels) * 3;
  const std::uint64_t transfer = per_vertex * V;
  const std::uint64_t albedo = mesh.has_albedo() ? 12 * V : 0;
  Footprint f;
  f.output_bytes = kHeaderBytes + mesh_bytes(V, T) + albedo + transfer;
  std::uint64_t arrays = o.bounces == 0 ? 1 : o.bounces <= 2 ? 2 : 3;
  if (mesh.has_albedo() && o.bounces > 0) ++arrays;
  std::uint64_t peak = kBakeFixedBytes + mesh_bytes(V, T) + albedo + kBakeBytesPerVertex * V +
                       kBakeBytesPerTriangle * T + arrays * transfer;
  if (channels == 3) peak += transfer / 3;  // the one-channel direct term
  if (o.bounces > 0) peak += kBounceBytesPerTriangle * T;
  f.peak_bytes = peak;
  return f;
}

Footprint compress_footprint(const BakeHeader& h, std::uint64_t prtb_bytes,
                             const cpca::Options& o, bool keep_uncompressed) {
  const std::uint64_t V = h.vertices;
  const std::uint64_t D = cpca_point_dims(h);  // one point per vertex, channels concatenated
  const std::uint64_t transfer = 4 * V * D;
  const std::uint64_t n = static_cast<std::uint64_t>(
      o.adaptive ? (o.pca_max > 0 ? o.pca_max : std::max(1, 2 * o.pca)) : o.pca);
  const std::uint64_t K = std::min<std::uint64_t>(static_cast<std::uint64_t>(o.clusters), V);
  // Means and basis K (1 + n) D, then per vertex its id, weights and error; per cluster its
  // size and error.
  const std::uint64_t model = 4 * (K * (1 + n) * D + V * (2 + n)) + 16 * K;
  Footprint f;
  f.output_bytes = kHeaderBytes + mesh_bytes(V, h.triangles) + model +
                   (keep_uncompressed ? transfer : 0);
  // The .prtb read whole, the model, the output's copy of it, and CPCA's working set (per
  // point its reconstruction error against each cluster searched: one more copy of the data).
  f.peak_bytes = kCompressFixedBytes + prtb_bytes + model + f.output_bytes + transfer;
  return f;
}

std::string byte_size_text(std::uint64_t bytes) {
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB"};
  double v = static_cast<double>(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) v /= 1024, ++u;
  char text[32];
  if (u == 0)
    std::snprintf(text, sizeof text, "%llu bytes", static_cast<unsigned long long>(bytes));
  else
    std::snprintf(text, sizeof text, v >= 10 ? "%.0f %s" : "%.1f %s", v, units[u]);
  return text;
}

void check_footprint(const Footprint& f, const std::string& what, const std::string& output,
                     std::optional<std::uint64_t> disk, std::optional<std::uint64_t> memory,
                     const std::string& memory_option, const std::string& memory_source) {
  if (disk && f.output_bytes > *disk)
    throw InputError(output, what + " writes " + byte_size_text(f.output_bytes) +
                                 " here, but its file system has " + byte_size_text(*disk) +
                                 " free");
  if (memory && f.peak_bytes > *memory)
    throw InputError::value(
        memory_option, what + " needs about " + byte_size_text(f.peak_bytes) +
                           " of memory at its peak (output " + byte_size_text(f.output_bytes) +
                           "), but " + byte_size_text(*memory) + " are available (" +
                           memory_source + ")");
}

}  // namespace prt
