#include "host/dist/compress_fingerprint.h"

#include "host/dist/bake_fingerprint.h"
#include "host/dist/fnv1a.h"

namespace prt::dist {

std::uint64_t compress_options_fingerprint(const cpca::Options& o, const CompressJobOptions& job) {
  Fnv1a h;
  h.value("clusters", static_cast<std::uint64_t>(o.clusters));
  h.value("pca", o.pca);
  h.value("pca_max", o.pca_max);
  h.value("method", static_cast<std::uint32_t>(o.method));
  h.value("adaptive", o.adaptive);
  h.value("target_error", o.target_error);
  h.value("max_iterations", o.max_iterations);
  h.value("lloyd_iterations", o.lloyd_iterations);
  h.value("lbg_sample", static_cast<std::uint64_t>(o.lbg_sample));
  h.value("seed", o.seed);
  h.value("search", static_cast<std::uint32_t>(o.search));
  h.value("keep_uncompressed", job.keep_uncompressed);
  h.value("coherence", job.coherence);
  h.text("per_draw", job.per_draw);
  return h.get();
}

std::uint64_t bake_file_fingerprint(const BakeFile& bake) {
  const BakeHeader& b = bake.header;
  Fnv1a h;
  h.value("version", b.version);
  h.value("kind", static_cast<int>(b.kind));
  const std::uint32_t sizes[7] = {b.vertices,   b.triangles, b.channels, b.light_order,
                                  b.exit_order, b.rays,      b.bounces};
  h.value("sizes", sizes);
  h.value("shadows", b.shadows);
  h.value("up", b.up);
  h.value("albedo", b.albedo);
  h.value("seed", b.seed);
  h.value("mesh_checksum", b.mesh_checksum);
  h.text("material", b.material);
  h.text("projection", b.projection);
  h.text("options_json", b.options_json);
  h.value("mesh", mesh_fingerprint(bake.mesh));
  h.array("mesh.albedo", bake.mesh.albedo);
  h.array("transfer", bake.transfer);
  return h.get();
}

}  // namespace prt::dist
