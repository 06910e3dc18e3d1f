#include "host/pipeline/footprint.h"

#include <algorithm>
#include <cstdio>

#include "host/core/error.h"
#include "host/io/bake_file.h"
#include "host/io/cpca_file.h"

namespace prt {
namespace {

constexpr std::uint64_t kHeaderBytes = 64 << 10;  // header section, strings and checksums

}  // namespace

Footprint bake_footprint(const Mesh& mesh, const BakeOptions& o, bool streamed) {
  const std::uint64_t V = mesh.positions.size(), T = mesh.triangles.size();
  // The header the bake will write, for the file's own size formula.
  BakeHeader h;
  h.kind = o.kind;
  h.vertices = static_cast<std::uint32_t>(V);
  h.triangles = static_cast<std::uint32_t>(T);
  h.channels = o.material.medium ? 3 : static_cast<std::uint32_t>(bake_channels(o, mesh));
  h.light_order = static_cast<std::uint32_t>(o.order);
  h.exit_order = static_cast<std::uint32_t>(
      o.kind == TransferKind::Exit ? (o.exit_order > 0 ? o.exit_order : o.order) : 0);
  h.albedo = mesh.has_albedo();
  const std::uint64_t payload = bake_payload_bytes(h);
  const std::uint64_t transfer = sizeof(float) * V * h.channels * h.rows() * h.cols();
  Footprint f;
  f.output_bytes = kHeaderBytes + payload;
  const std::uint64_t bounces = static_cast<std::uint64_t>(o.bounces);
  std::uint64_t arrays = streamed ? std::min<std::uint64_t>(bounces, 3)
                                  : (bounces == 0   ? 1
                                     : bounces <= 2 ? 2
                                                    : 3);
  if (mesh.has_albedo() && bounces > 0) ++arrays;
  // The mesh (and albedo) as the file holds it, the working set, and the transfer arrays.
  std::uint64_t held = arrays * transfer;
  // The one-channel direct term, held with the three-channel array it is spread into (none is
  // held when that array is the streamed output).
  if (h.channels == 3 && (bounces > 0 || !streamed)) held = std::max(held, transfer + transfer / 3);
  const std::uint64_t peak = kBakeFixedBytes + (payload - transfer) + kBakeBytesPerVertex * V +
                             kBakeBytesPerTriangle * T + held;
  f.peak_bytes = peak;
  if (o.kind != TransferKind::Diffuse && bounces > 0)
    f.peak_bytes += kGlossyBounceBytesPerVertex * V;
  return f;
}

Footprint compress_footprint(const BakeHeader& h, const cpca::Options& o, bool keep_uncompressed) {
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
  // The .cpca holds the bake's mesh (and per-vertex albedo) as the .prtb does.
  const std::uint64_t mesh = bake_payload_bytes(h) - transfer;
  f.output_bytes = kHeaderBytes + mesh + model + (keep_uncompressed ? transfer : 0);
  // Compressing: the transfer, per point its squared norm (8 bytes) and its list of the
  // nearest clusters' scores (cpca::kScoreListBytesPerPoint), and the model (CPCA packs the points
  // for its GEMM a chunk at a time). Then the mesh is read, and held with the transfer, the
  // model (which the file takes over) and the per-vertex errors (12 bytes a vertex); the
  // reference, when kept, is the transfer itself.
  const std::uint64_t compressing = (8 + cpca::kScoreListBytesPerPoint) * V;
  const std::uint64_t writing = mesh + 12 * V;
  f.peak_bytes = kCompressFixedBytes + transfer + model + std::max(compressing, writing);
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
