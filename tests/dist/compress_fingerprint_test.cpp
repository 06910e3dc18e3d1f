// The fingerprints the ranks of a shared compression compare (host/dist/compress_fingerprint.h):
// equal inputs agree, a change to any one field is seen, and the thread count is not a field.
#include "host/dist/compress_fingerprint.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"

namespace {

using namespace prt;
using dist::bake_file_fingerprint;
using dist::compress_options_fingerprint;
using dist::CompressJobOptions;

TEST(CompressFingerprint, EqualOptionsAgreeWhateverTheThreads) {
  cpca::Options a, b;
  b.threads = 7;
  EXPECT_EQ(compress_options_fingerprint(a, {}), compress_options_fingerprint(b, {}));
}

TEST(CompressFingerprint, EveryOptionChangesIt) {
  using Change = std::function<void(cpca::Options&, CompressJobOptions&)>;
  const std::vector<std::pair<std::string, Change>> changes = {
      {"clusters", [](cpca::Options& o, CompressJobOptions&) { o.clusters = 65; }},
      {"pca", [](cpca::Options& o, CompressJobOptions&) { o.pca = 7; }},
      {"pca_max", [](cpca::Options& o, CompressJobOptions&) { o.pca_max = 12; }},
      {"method", [](cpca::Options& o, CompressJobOptions&) { o.method = cpca::Method::Static; }},
      {"adaptive", [](cpca::Options& o, CompressJobOptions&) { o.adaptive = true; }},
      {"target_error", [](cpca::Options& o, CompressJobOptions&) { o.target_error = 0.01; }},
      {"max_iterations", [](cpca::Options& o, CompressJobOptions&) { o.max_iterations = 3; }},
      {"lloyd_iterations", [](cpca::Options& o, CompressJobOptions&) { o.lloyd_iterations = 2; }},
      {"lbg_sample", [](cpca::Options& o, CompressJobOptions&) { o.lbg_sample = 32; }},
      {"seed", [](cpca::Options& o, CompressJobOptions&) { o.seed = 2; }},
      {"search",
       [](cpca::Options& o, CompressJobOptions&) { o.search = cpca::Search::Candidates; }},
      {"keep_uncompressed",
       [](cpca::Options&, CompressJobOptions& j) { j.keep_uncompressed = true; }},
      {"coherence", [](cpca::Options&, CompressJobOptions& j) { j.coherence = 0.05; }},
      {"per_draw", [](cpca::Options&, CompressJobOptions& j) { j.per_draw = "auto"; }},
  };
  const std::uint64_t reference = compress_options_fingerprint({}, {});
  for (const auto& [name, change] : changes) {
    cpca::Options o;
    CompressJobOptions j;
    change(o, j);
    EXPECT_NE(compress_options_fingerprint(o, j), reference) << name;
  }
}

TEST(CompressFingerprint, EveryBakeFieldChangesIt) {
  BakeFile base;
  base.mesh = make_sphere(1);
  compute_frames(base.mesh);
  base.header.vertices = static_cast<std::uint32_t>(base.mesh.positions.size());
  base.header.triangles = static_cast<std::uint32_t>(base.mesh.triangles.size());
  base.header.light_order = 2;
  base.header.material = "lambert";
  base.header.projection = "ls";
  base.header.options_json = "{}";
  base.transfer.assign(base.mesh.positions.size() * 4, 0.25f);
  const std::uint64_t reference = bake_file_fingerprint(base);
  EXPECT_EQ(bake_file_fingerprint(base), reference);
  const std::vector<std::pair<std::string, std::function<void(BakeFile&)>>> changes = {
      {"version", [](BakeFile& b) { b.header.version = 1; }},
      {"kind", [](BakeFile& b) { b.header.kind = TransferKind::Exit; }},
      {"channels", [](BakeFile& b) { b.header.channels = 3; }},
      {"exit_order", [](BakeFile& b) { b.header.exit_order = 2; }},
      {"rays", [](BakeFile& b) { b.header.rays = 9; }},
      {"bounces", [](BakeFile& b) { b.header.bounces = 1; }},
      {"shadows", [](BakeFile& b) { b.header.shadows = false; }},
      {"up", [](BakeFile& b) { b.header.up = 'y'; }},
      {"albedo flag", [](BakeFile& b) { b.header.albedo = true; }},
      {"seed", [](BakeFile& b) { b.header.seed = 3; }},
      {"mesh_checksum", [](BakeFile& b) { b.header.mesh_checksum = 1; }},
      {"material", [](BakeFile& b) { b.header.material = "phong:8"; }},
      {"projection", [](BakeFile& b) { b.header.projection = "plain"; }},
      {"options_json", [](BakeFile& b) { b.header.options_json = "{\"rays\": 9}"; }},
      {"position", [](BakeFile& b) { b.mesh.positions[3].x() += 1e-6f; }},
      {"normal", [](BakeFile& b) { b.mesh.normals[1] = -b.mesh.normals[1]; }},
      {"albedo",
       [](BakeFile& b) {
         b.mesh.albedo.assign(b.mesh.positions.size(), Eigen::Vector3f(0.5f, 0.5f, 0.5f));
       }},
      {"transfer", [](BakeFile& b) { b.transfer[17] = 0.5f; }},
  };
  for (const auto& [name, change] : changes) {
    BakeFile b = base;
    change(b);
    EXPECT_NE(bake_file_fingerprint(b), reference) << name;
  }
}

}  // namespace
