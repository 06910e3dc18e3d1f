// Tests for host/io/cpca_file.h: .cpca round trips (diffuse grey with uniform n', exit-radiance RGB
// with non-square matrices and adaptive per-cluster n', with and without the reference transfer,
// VQ with max_pca 0, empty), the byte layout docs/file-formats.md documents, every way a file can
// be damaged (truncated at every length, any byte flipped, wrong magic, a .prtb given instead,
// another version, header values out of range, inconsistent payloads, trailing bytes) giving an
// InputError that names the file, the writer's refusals, atomic replacement, make_cpca_file's
// per-vertex errors against a hand computation, export to .npy, and sniff_file_type.
// Models are built by hand (nothing here calls host/cpca/cpca.cpp). Files are written under
// $PRT_TEST_TMP (set by ctest) or the system temporary directory.
#include "host/io/cpca_file.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/core/error.h"
#include "host/io/npy.h"
#include "tests/test_bake.h"
#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::BakeFile;
using prt::CpcaFile;
using prt::InputError;
using prt::TransferKind;
// The shared helpers (tests/test_support.h): files, framing, expected exceptions.
using namespace prt::test;  // NOLINT(google-build-using-namespace)

// ---- The layout, as docs/file-formats.md gives it (the tests check the code agrees) ----------

constexpr std::size_t kOffPayloadBytes = 16;
constexpr std::size_t kOffMeshChecksum = 24;
constexpr std::size_t kOffSeed = 32;
constexpr std::size_t kOffSquaredError = 40;
constexpr std::size_t kOffDataNorm = 48;
constexpr std::size_t kOffRelativeError = 56;
constexpr std::size_t kOffSeconds = 64;
constexpr std::size_t kOffKind = 72;
constexpr std::size_t kOffVertices = 76;
constexpr std::size_t kOffTriangles = 80;
constexpr std::size_t kOffChannels = 84;
constexpr std::size_t kOffLightOrder = 88;
constexpr std::size_t kOffExitOrder = 92;
constexpr std::size_t kOffRows = 96;
constexpr std::size_t kOffCols = 100;
constexpr std::size_t kOffDims = 104;
constexpr std::size_t kOffRays = 108;
constexpr std::size_t kOffBounces = 112;
constexpr std::size_t kOffShadows = 116;
constexpr std::size_t kOffMethod = 120;
constexpr std::size_t kOffAdaptive = 124;
constexpr std::size_t kOffClusters = 128;
constexpr std::size_t kOffMaxPca = 132;
constexpr std::size_t kOffIterations = 136;
constexpr std::size_t kOffHasReference = 140;
constexpr std::size_t kOffUp = 144;  // version 2 on
constexpr std::size_t kOffSuperclusters = 148;  // version 3 on, to kOffMaterialLength
constexpr std::size_t kOffMaxClustersPerDraw = 152;
constexpr std::size_t kOffCoherence = 156;
constexpr std::size_t kOffErrorBeforeCoherence = 164;
constexpr std::size_t kOffOverdrawBeforeCoherence = 172;
constexpr std::size_t kOffAlbedo = 180;  // version 4 on
constexpr std::size_t kOffMaterialLength = 184;
constexpr std::size_t kSuperclusterFieldBytes = kOffAlbedo - kOffSuperclusters;

// Payload size per docs/file-formats.md:
// 56 V + 12 T + 16 K + 4 K (M + 1) D + 4 V M + [4 V D].
std::uint64_t documented_payload(std::uint64_t v, std::uint64_t t, std::uint64_t k, std::uint64_t m,
                                 std::uint64_t d, bool reference) {
  return 56 * v + 12 * t + 16 * k + 4 * k * (m + 1) * d + 4 * v * m + (reference ? 4 * v * d : 0);
}

// ---- Test data ---------------------------------------------------------------------------------

struct Spec {
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t channels = 1, light_order = 3, exit_order = 0, vertices = 7, triangles = 5;
  std::vector<int> pca_count = {2, 2, 2};  // K' = size; max_pca = the largest
  bool adaptive = false;
  bool reference = false;
};

// A bake with random positions, frames, triangles and transfer (tests/test_bake.h).
BakeFile make_bake(const Spec& s, unsigned seed) {
  BakeFile f = random_bake({.kind = s.kind,
                            .channels = s.channels,
                            .light_order = s.light_order,
                            .exit_order = s.exit_order,
                            .vertices = s.vertices,
                            .triangles = s.triangles,
                            .rays = 4096,
                            .bounces = 2,
                            .shadows = seed % 2 == 1,
                            .seed = 99,
                            .options_json = R"({"rays": 4096, "note": "UTF-8 \u00e9"})"},
                           seed);
  f.header.up = "xyz"[seed % 3];  // every axis among the seeds
  return f;
}

// A model built by hand: random means, random vectors for rows < n'_k and zero padding above,
// vertex p in cluster p mod K' (so every cluster has a member when V >= K'), random weights for
// i < n'_{c(p)} and zero padding above. The values are not a PCA; the file format does not care.
prt::cpca::Model make_model(std::size_t points, std::size_t dims, const std::vector<int>& counts,
                            unsigned seed) {
  std::mt19937 rng(seed * 7 + 3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  prt::cpca::Model m;
  m.points = points;
  m.dims = dims;
  m.clusters = counts.size();
  m.max_pca = counts.empty() ? 0 : *std::max_element(counts.begin(), counts.end());
  const auto stride = static_cast<std::size_t>(m.max_pca);
  m.pca_count = counts;
  m.means.resize(m.clusters * dims);
  for (float& x : m.means) x = u(rng);
  m.basis.assign(m.clusters * stride * dims, 0.0f);
  for (std::size_t k = 0; k < m.clusters; ++k)
    for (std::size_t i = 0; i < static_cast<std::size_t>(counts[k]); ++i)
      for (std::size_t j = 0; j < dims; ++j) m.basis[(k * stride + i) * dims + j] = u(rng);
  m.weights.assign(points * stride, 0.0f);
  for (std::size_t p = 0; p < points; ++p) {
    const auto k = static_cast<std::uint32_t>(p % m.clusters);
    m.assignment.push_back(k);
    for (std::size_t i = 0; i < static_cast<std::size_t>(counts[k]); ++i)
      m.weights[p * stride + i] = u(rng);
  }
  return m;
}

// Stats with per-cluster figures (sizes from the assignment, made-up errors): copied as given.
prt::cpca::Stats make_stats(const prt::cpca::Model& m) {
  prt::cpca::Stats s;
  s.cluster_size.assign(m.clusters, 0);
  for (std::uint32_t id : m.assignment) ++s.cluster_size[id];
  for (std::size_t k = 0; k < m.clusters; ++k) s.cluster_error.push_back(0.5 + 0.25 * double(k));
  s.squared_error = 12.5;
  s.data_squared_norm = 100.25;
  s.relative_error = 12.5 / 100.25;
  s.iterations = 3;
  s.seconds = 0.75;
  return s;
}

prt::cpca::Options make_options(const Spec& s) {
  prt::cpca::Options o;
  o.clusters = s.pca_count.size() + 1;
  o.pca = 2;
  o.pca_max = 4;
  o.method = prt::cpca::Method::Static;
  o.adaptive = s.adaptive;
  o.seed = 0xfedcba9876543210ull;
  o.threads = 2;
  return o;
}

CpcaFile make_cpca(const Spec& s, unsigned seed = 1) {
  const BakeFile bake = make_bake(s, seed);
  const prt::cpca::Model m =
      make_model(s.vertices, std::size_t{s.channels} * bake.header.rows() * bake.header.cols(),
                 s.pca_count, seed);
  return prt::make_cpca_file(bake, m, make_stats(m), make_options(s), s.reference);
}

// Exit radiance, RGB, 4 x 9 matrices (rows != cols): D = 108; adaptive n' = 0, 4, 1.
Spec exit_rgb(bool reference) {
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 2;
  s.pca_count = {0, 4, 1};
  s.adaptive = true;
  s.reference = reference;
  return s;
}

// A small file for the exhaustive damage tests: V = 3, T = 1, D = 4, K' = 2, n' = 1, 2, with
// reference. Vertex 0 and 2 are in cluster 0 (one vector: weight 1 is padding), vertex 1 in
// cluster 1; basis row 1 of cluster 0 is padding.
Spec small() {
  Spec s;
  s.light_order = 2;
  s.vertices = 3;
  s.triangles = 1;
  s.pca_count = {1, 2};
  s.adaptive = true;
  s.reference = true;
  return s;
}

// Absolute offsets of the payload arrays of a file (docs/file-formats.md order).
struct Offsets {
  std::size_t positions, normals, tangents, bitangents, triangles, means, basis, ids, weights,
      pca_counts, sizes, cluster_errors, vertex_errors, reference, end;
};
Offsets offsets(std::size_t po, std::size_t v, std::size_t t, std::size_t k, std::size_t m,
                std::size_t d, bool reference) {
  Offsets o{};
  o.positions = po;
  o.normals = o.positions + 12 * v;
  o.tangents = o.normals + 12 * v;
  o.bitangents = o.tangents + 12 * v;
  o.triangles = o.bitangents + 12 * v;
  o.means = o.triangles + 12 * t;
  o.basis = o.means + 4 * k * d;
  o.ids = o.basis + 4 * k * m * d;
  o.weights = o.ids + 4 * v;
  o.pca_counts = o.weights + 4 * v * m;
  o.sizes = o.pca_counts + 4 * k;
  o.cluster_errors = o.sizes + 4 * k;
  o.vertex_errors = o.cluster_errors + 8 * k;
  o.reference = o.vertex_errors + 4 * v;
  o.end = o.reference + (reference ? 4 * v * d : 0);
  return o;
}

void expect_same(const CpcaFile& a, const CpcaFile& b, std::uint32_t version = prt::kCpcaVersion) {
  const prt::CpcaHeader &x = a.header, &y = b.header;
  EXPECT_EQ(y.version, version);
  EXPECT_EQ(x.kind, y.kind);
  EXPECT_EQ(x.vertices, y.vertices);
  EXPECT_EQ(x.triangles, y.triangles);
  EXPECT_EQ(x.channels, y.channels);
  EXPECT_EQ(x.light_order, y.light_order);
  EXPECT_EQ(x.exit_order, y.exit_order);
  EXPECT_EQ(x.rays, y.rays);
  EXPECT_EQ(x.bounces, y.bounces);
  EXPECT_EQ(x.shadows, y.shadows);
  EXPECT_EQ(x.up, y.up);
  EXPECT_EQ(x.mesh_checksum, y.mesh_checksum);
  EXPECT_EQ(x.material, y.material);
  EXPECT_EQ(x.projection, y.projection);
  EXPECT_EQ(x.bake_options_json, y.bake_options_json);
  EXPECT_EQ(x.method, y.method);
  EXPECT_EQ(x.adaptive, y.adaptive);
  EXPECT_EQ(x.clusters, y.clusters);
  EXPECT_EQ(x.max_pca, y.max_pca);
  EXPECT_EQ(x.iterations, y.iterations);
  EXPECT_EQ(x.seed, y.seed);
  EXPECT_EQ(std::bit_cast<std::uint64_t>(x.squared_error),
            std::bit_cast<std::uint64_t>(y.squared_error));
  EXPECT_EQ(x.data_squared_norm, y.data_squared_norm);
  EXPECT_EQ(x.relative_error, y.relative_error);
  EXPECT_EQ(x.seconds, y.seconds);
  EXPECT_EQ(x.options_json, y.options_json);
  EXPECT_EQ(x.has_reference, y.has_reference);
  EXPECT_EQ(x.albedo, y.albedo);
  EXPECT_EQ(a.mesh.albedo, b.mesh.albedo);
  EXPECT_EQ(x.superclusters, y.superclusters);
  EXPECT_EQ(x.max_clusters_per_draw, y.max_clusters_per_draw);
  EXPECT_EQ(x.coherence, y.coherence);
  EXPECT_EQ(x.error_before_coherence, y.error_before_coherence);
  EXPECT_EQ(x.overdraw_before_coherence, y.overdraw_before_coherence);
  EXPECT_EQ(a.supercluster_of, b.supercluster_of);
  EXPECT_TRUE(same_bits(a.mesh.positions, b.mesh.positions));
  EXPECT_TRUE(same_bits(a.mesh.normals, b.mesh.normals));
  EXPECT_TRUE(same_bits(a.mesh.tangents, b.mesh.tangents));
  EXPECT_TRUE(same_bits(a.mesh.bitangents, b.mesh.bitangents));
  EXPECT_TRUE(same_bits(a.mesh.triangles, b.mesh.triangles));
  const prt::cpca::Model &m = a.model, &n = b.model;
  EXPECT_EQ(m.points, n.points);
  EXPECT_EQ(m.dims, n.dims);
  EXPECT_EQ(m.clusters, n.clusters);
  EXPECT_EQ(m.max_pca, n.max_pca);
  EXPECT_EQ(m.pca_count, n.pca_count);
  EXPECT_TRUE(same_bits(m.means, n.means));
  EXPECT_TRUE(same_bits(m.basis, n.basis));
  EXPECT_EQ(m.assignment, n.assignment);
  EXPECT_TRUE(same_bits(m.weights, n.weights));
  EXPECT_EQ(a.cluster_size, b.cluster_size);
  EXPECT_TRUE(same_bits(a.cluster_error, b.cluster_error));
  EXPECT_TRUE(same_bits(a.vertex_error, b.vertex_error));
  EXPECT_TRUE(same_bits(a.reference, b.reference));
}

class CpcaFileTest : public prt::test::DamagedFileTest {
 protected:
  CpcaFileTest()
      : DamagedFileTest(
            "cpca_file_test", "damaged.cpca", "read_cpca",
            [](const std::string& p) { prt::read_cpca(p); }, true) {}
  std::string small_file_bytes() {
    const std::string p = path("small.cpca");
    prt::write_cpca(p, make_cpca(small()));
    return read_bytes(p);
  }
};

// ---- Round trips -------------------------------------------------------------------------------

TEST_F(CpcaFileTest, RoundTripDiffuseGreyUniform) {
  const CpcaFile f = make_cpca({});
  EXPECT_EQ(f.header.dims(), 9u);
  EXPECT_FALSE(f.header.has_reference);
  EXPECT_TRUE(f.reference.empty());
  prt::write_cpca(path("d.cpca"), f);
  const CpcaFile g = prt::read_cpca(path("d.cpca"));
  expect_same(f, g);
  EXPECT_EQ(g.model.pca_count, (std::vector<int>{2, 2, 2}));
}

TEST_F(CpcaFileTest, RoundTripExitRgbAdaptiveWithAndWithoutReference) {
  for (bool reference : {true, false}) {
    SCOPED_TRACE(reference ? "with reference" : "without reference");
    const CpcaFile f = make_cpca(exit_rgb(reference), 2);
    EXPECT_EQ(f.header.rows(), 4u);
    EXPECT_EQ(f.header.cols(), 9u);
    EXPECT_EQ(f.header.dims(), 108u);
    EXPECT_EQ(f.header.max_pca, 4u);
    EXPECT_TRUE(f.header.adaptive);
    EXPECT_EQ(f.header.has_reference, reference);
    EXPECT_EQ(f.reference.size(), reference ? 7u * 108 : 0u);
    prt::write_cpca(path("e.cpca"), f);
    const CpcaFile g = prt::read_cpca(path("e.cpca"));
    expect_same(f, g);
    EXPECT_EQ(g.model.pca_count, (std::vector<int>{0, 4, 1}));
    EXPECT_EQ(g.model.dims, 108u);
    EXPECT_EQ(g.model.points, 7u);
    EXPECT_EQ(g.cluster_size, (std::vector<std::uint32_t>{3, 2, 2}));
  }
}

TEST_F(CpcaFileTest, RoundTripVqWithoutVectors) {
  Spec s;
  s.pca_count = {0, 0};
  const CpcaFile f = make_cpca(s, 3);
  EXPECT_EQ(f.header.max_pca, 0u);
  EXPECT_TRUE(f.model.weights.empty());
  prt::write_cpca(path("vq.cpca"), f);
  expect_same(f, prt::read_cpca(path("vq.cpca")));
}

TEST_F(CpcaFileTest, RoundTripEmpty) {
  Spec s;
  s.vertices = 0;
  s.triangles = 0;
  s.pca_count = {};
  BakeFile bake = make_bake(s, 1);
  bake.mesh.clear_frames();
  prt::cpca::Model m;
  m.dims = 9;
  const CpcaFile f = prt::make_cpca_file(bake, m, {}, make_options(s), true);
  EXPECT_EQ(f.header.clusters, 0u);
  EXPECT_EQ(f.header.squared_error, 0.0);
  EXPECT_EQ(f.header.relative_error, 0.0);
  prt::write_cpca(path("empty.cpca"), f);
  const CpcaFile g = prt::read_cpca(path("empty.cpca"));
  expect_same(f, g);
  EXPECT_TRUE(g.mesh.positions.empty());
}

// The bake's up axis is copied into the header, and each axis is stored and read back.
TEST_F(CpcaFileTest, RoundTripEveryUpAxis) {
  for (const auto& [up, code] : {std::pair{'x', 0u}, std::pair{'y', 1u}, std::pair{'z', 2u}}) {
    BakeFile bake = make_bake(small(), 1);
    bake.header.up = up;
    const prt::cpca::Model m = make_model(3, 4, small().pca_count, 1);
    const CpcaFile f = prt::make_cpca_file(bake, m, make_stats(m), make_options(small()), true);
    EXPECT_EQ(f.header.up, up);
    prt::write_cpca(path("up.cpca"), f);
    EXPECT_EQ(get_u32(read_bytes(path("up.cpca")), kOffUp), code) << up;
    expect_same(f, prt::read_cpca(path("up.cpca")));
  }
}

// Version 3, 2 and 1 files (the layouts without the albedo field, then without the supercluster
// and coherence fields, and without the up field too, made here from a version 4 file) still
// read: without a per-vertex albedo, without superclusters, as up = z for version 1, everything
// else as written.
TEST_F(CpcaFileTest, Version1And2FilesRead) {
  for (const Spec& spec : {small(), exit_rgb(true)}) {
    CpcaFile f = make_cpca(spec, 4);
    ASSERT_EQ(f.header.up, 'y');
    prt::write_cpca(path("v4.cpca"), f);
    const std::string v3 =
        prt::test::without_header_fields(read_bytes(path("v4.cpca")), kOffAlbedo, 4, 4, 3);
    EXPECT_EQ(get_u32(v3, 8), 3u);
    write_bytes(path("v3.cpca"), v3);
    expect_same(f, prt::read_cpca(path("v3.cpca")), 3);
    const std::string v2 = prt::test::without_header_fields(v3, kOffSuperclusters,
                                                            kSuperclusterFieldBytes, 4, 2);
    EXPECT_EQ(get_u32(v2, 8), 2u);
    write_bytes(path("v2.cpca"), v2);
    expect_same(f, prt::read_cpca(path("v2.cpca")), 2);
    const std::string v1 = version1_of(v2, kOffUp, 4);
    EXPECT_EQ(get_u32(v1, 8), 1u);
    EXPECT_EQ(get_u32(v1, kOffUp), f.header.material.size());  // the material length moved up
    write_bytes(path("v1.cpca"), v1);
    const CpcaFile g = prt::read_cpca(path("v1.cpca"));
    f.header.up = 'z';
    expect_same(f, g, 1);
  }
}

// A per-vertex albedo (version 4) travels from the bake into the file and back, at the end of
// the payload.
TEST_F(CpcaFileTest, RoundTripWithAlbedo) {
  CpcaFile f = make_cpca(exit_rgb(true), 4);
  for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
    f.mesh.albedo.emplace_back(0.25f, 0.1f * static_cast<float>(v), 1.0f);
  f.header.albedo = true;
  prt::write_cpca(path("a.cpca"), f);
  const std::string b = read_bytes(path("a.cpca"));
  EXPECT_EQ(get_u32(b, kOffAlbedo), 1u);
  const Offsets o = offsets(payload_offset(b), 7, 5, 3, 4, 108, true);
  ASSERT_EQ(b.size(), o.end + 12 * 7 + 4);
  EXPECT_EQ(std::bit_cast<float>(get_u32(b, o.end + 8)), 1.0f);  // vertex 0's blue
  expect_same(f, prt::read_cpca(path("a.cpca")));
}

// Superclusters and the coherence figures (version 3) round-trip; the ids follow the reference
// at the end of the payload.
TEST_F(CpcaFileTest, RoundTripSuperclustersAndCoherence) {
  CpcaFile f = make_cpca(exit_rgb(true), 4);
  f.header.superclusters = 2;
  f.header.max_clusters_per_draw = 2;
  f.header.coherence = 0.05;
  f.header.error_before_coherence = 11.0;
  f.header.overdraw_before_coherence = 1.75;
  f.supercluster_of = {1, 0, 1};
  prt::write_cpca(path("s.cpca"), f);
  const std::string b = read_bytes(path("s.cpca"));
  EXPECT_EQ(get_u32(b, kOffSuperclusters), 2u);
  EXPECT_EQ(get_u32(b, kOffMaxClustersPerDraw), 2u);
  EXPECT_EQ(get_f64(b, kOffCoherence), 0.05);
  EXPECT_EQ(get_f64(b, kOffErrorBeforeCoherence), 11.0);
  EXPECT_EQ(get_f64(b, kOffOverdrawBeforeCoherence), 1.75);
  const Offsets o = offsets(payload_offset(b), 7, 5, 3, 4, 108, true);
  ASSERT_EQ(b.size(), o.end + 12 + 4);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(get_u32(b, o.end + 4 * k), f.supercluster_of[k]);
  expect_same(f, prt::read_cpca(path("s.cpca")));

  // Impossible groupings are refused by the writer, and by the reader (checksums resealed).
  const auto refuse = [&](const std::function<void(CpcaFile&)>& edit, const std::string& needle) {
    CpcaFile g = f;
    edit(g);
    expect_internal_error([&] { prt::write_cpca(path("bad.cpca"), g); }, needle);
  };
  using F = CpcaFile&;
  refuse([](F g) { g.supercluster_of = {0, 2, 1}; }, "supercluster id 2 of cluster 1");
  refuse(
      [](F g) {
        g.supercluster_of = {0, 0, 0};
      },
      "supercluster 0 has 3 clusters, not in [1, 2]");
  refuse([](F g) { g.supercluster_of = {0, 0}; }, "2 supercluster ids, the header needs 3");
  refuse([](F g) { g.header.max_clusters_per_draw = 0; }, "2 superclusters of at most 0");
  refuse([](F g) { g.header.max_clusters_per_draw = 4; }, "2 superclusters of at most 4 clusters");
  refuse([](F g) { g.header.superclusters = 0; }, "max clusters per draw is 2 without");
  refuse([](F g) { g.header.coherence = -1; }, "coherence is -1, negative");
  refuse([](F g) { g.header.overdraw_before_coherence = 0.5; }, "below 1");
  std::string bad = b;
  put_u32(bad, o.end + 4, 5);
  reseal_payload(bad);
  expect_read_error(bad, "invalid .cpca payload: the supercluster id 5 of cluster 1");
  bad = b;
  put_u32(bad, kOffMaxClustersPerDraw, 9);
  reseal_header(bad);
  expect_read_error(bad, "inconsistent .cpca header: 2 superclusters of at most 9 clusters");
}

TEST_F(CpcaFileTest, ReplacesAnExistingFile) {
  prt::write_cpca(path("x.cpca"), make_cpca({}, 1));
  const CpcaFile second = make_cpca(exit_rgb(true), 9);
  prt::write_cpca(path("x.cpca"), second);
  expect_same(second, prt::read_cpca(path("x.cpca")));
  EXPECT_EQ(files(), std::vector<std::string>{"x.cpca"});
}

// ---- The documented byte layout --------------------------------------------------------------

TEST_F(CpcaFileTest, PayloadIsAlignedForEveryStringLength) {
  CpcaFile f = make_cpca(small());
  for (std::size_t n = 0; n < 40; ++n) {
    f.header.options_json.assign(n, 'o');
    prt::write_cpca(path("a.cpca"), f);
    const std::string b = read_bytes(path("a.cpca"));
    EXPECT_EQ(payload_offset(b) % 16, 0u) << n;
    const std::size_t strings_end = kOffMaterialLength + 16 + f.header.material.size() +
                                    f.header.projection.size() + f.header.bake_options_json.size() +
                                    n;
    EXPECT_LT(kPrefix + header_bytes(b) - strings_end, 16u) << n;
    EXPECT_EQ(prt::read_cpca(path("a.cpca")).header.options_json, f.header.options_json);
  }
}

TEST_F(CpcaFileTest, LayoutMatchesTheDocumentation) {
  const CpcaFile f = make_cpca(exit_rgb(true), 4);
  prt::write_cpca(path("l.cpca"), f);
  const std::string b = read_bytes(path("l.cpca"));
  const prt::CpcaHeader& h = f.header;
  EXPECT_EQ(b.substr(0, 8), std::string("PRTCPCA\0", 8));
  EXPECT_EQ(get_u32(b, 8), 4u);
  EXPECT_EQ(get_u32(b, kOffAlbedo), 0u);
  const std::uint64_t payload = documented_payload(7, 5, 3, 4, 108, true);
  EXPECT_EQ(get_u64(b, kOffPayloadBytes), payload);
  EXPECT_EQ(get_u64(b, kOffMeshChecksum), h.mesh_checksum);
  EXPECT_EQ(get_u64(b, kOffSeed), 0xfedcba9876543210ull);
  EXPECT_EQ(get_f64(b, kOffSquaredError), 12.5);
  EXPECT_EQ(get_f64(b, kOffDataNorm), 100.25);
  EXPECT_EQ(get_f64(b, kOffRelativeError), 12.5 / 100.25);
  EXPECT_EQ(get_f64(b, kOffSeconds), 0.75);
  EXPECT_EQ(get_u32(b, kOffKind), 1u);
  EXPECT_EQ(get_u32(b, kOffVertices), 7u);
  EXPECT_EQ(get_u32(b, kOffTriangles), 5u);
  EXPECT_EQ(get_u32(b, kOffChannels), 3u);
  EXPECT_EQ(get_u32(b, kOffLightOrder), 3u);
  EXPECT_EQ(get_u32(b, kOffExitOrder), 2u);
  EXPECT_EQ(get_u32(b, kOffRows), 4u);
  EXPECT_EQ(get_u32(b, kOffCols), 9u);
  EXPECT_EQ(get_u32(b, kOffDims), 108u);
  EXPECT_EQ(get_u32(b, kOffRays), 4096u);
  EXPECT_EQ(get_u32(b, kOffBounces), 2u);
  EXPECT_EQ(get_u32(b, kOffShadows), h.shadows ? 1u : 0u);
  EXPECT_EQ(get_u32(b, kOffMethod), 1u);  // static
  EXPECT_EQ(get_u32(b, kOffAdaptive), 1u);
  EXPECT_EQ(get_u32(b, kOffClusters), 3u);
  EXPECT_EQ(get_u32(b, kOffMaxPca), 4u);
  EXPECT_EQ(get_u32(b, kOffIterations), 3u);
  EXPECT_EQ(get_u32(b, kOffHasReference), 1u);
  EXPECT_EQ(get_u32(b, kOffUp), 1u);  // seed 4: y
  std::size_t at = kOffMaterialLength;
  for (const std::string* s : {&h.material, &h.projection, &h.bake_options_json, &h.options_json}) {
    ASSERT_EQ(get_u32(b, at), s->size());
    EXPECT_EQ(b.substr(at + 4, s->size()), *s);
    at += 4 + s->size();
  }
  const std::size_t hb = header_bytes(b), po = payload_offset(b);
  EXPECT_EQ(po % 16, 0u);
  EXPECT_LT(kPrefix + hb - at, 16u);
  for (; at < kPrefix + hb; ++at) EXPECT_EQ(b[at], '\0');
  EXPECT_EQ(get_u32(b, kPrefix + hb), crc(b, 0, kPrefix + hb));
  ASSERT_EQ(b.size(), po + payload + 4);
  const Offsets o = offsets(po, 7, 5, 3, 4, 108, true);
  ASSERT_EQ(o.end, po + payload);
  const auto expect_array = [&](std::size_t offset, const void* data, std::size_t bytes,
                                const char* name) {
    EXPECT_EQ(std::memcmp(b.data() + offset, data, bytes), 0) << name;
  };
  const prt::cpca::Model& m = f.model;
  expect_array(o.positions, f.mesh.positions.data(), 84, "positions");
  expect_array(o.normals, f.mesh.normals.data(), 84, "normals");
  expect_array(o.tangents, f.mesh.tangents.data(), 84, "tangents");
  expect_array(o.bitangents, f.mesh.bitangents.data(), 84, "bitangents");
  expect_array(o.triangles, f.mesh.triangles.data(), 60, "triangles");
  expect_array(o.means, m.means.data(), 4 * m.means.size(), "means");
  expect_array(o.basis, m.basis.data(), 4 * m.basis.size(), "basis");
  expect_array(o.ids, m.assignment.data(), 28, "ids");
  expect_array(o.weights, m.weights.data(), 4 * 7 * 4, "weights");
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(get_u32(b, o.pca_counts + 4 * k), static_cast<std::uint32_t>(m.pca_count[k]));
    EXPECT_EQ(get_u32(b, o.sizes + 4 * k), f.cluster_size[k]);
    EXPECT_EQ(get_f64(b, o.cluster_errors + 8 * k), f.cluster_error[k]);
  }
  expect_array(o.vertex_errors, f.vertex_error.data(), 28, "vertex errors");
  expect_array(o.reference, f.reference.data(), 4 * 7 * 108, "reference");
  EXPECT_EQ(get_u32(b, o.end), crc(b, po, o.end));
}

// ---- Damaged files -------------------------------------------------------------------------

TEST_F(CpcaFileTest, EveryTruncationIsReported) {
  const std::string full = small_file_bytes();
  const std::size_t po = payload_offset(full);
  for (std::size_t n = 0; n < full.size(); ++n) {
    const std::string where = n == 0                ? "empty file"
                              : n < 8               ? "inside the 8-byte magic"
                              : n < kPrefix         ? "inside the 16-byte prefix"
                              : n < po              ? "truncated .cpca file inside the header"
                              : n < full.size() - 4 ? "truncated .cpca file inside the payload:"
                                                    : "inside the payload checksum";
    expect_read_error(full.substr(0, n), {where, "truncated"}, "cut at " + std::to_string(n));
  }
  // Expected and actual size, at several offsets.
  for (std::size_t n : {po - 1, po + 10, full.size() - 1})
    expect_read_error(full.substr(0, n), "the file has " + std::to_string(n) + " bytes",
                      "cut at " + std::to_string(n));
  expect_read_error(full.substr(0, po + 10), "expected " + std::to_string(full.size()) +
                                                 " bytes, the file has " + std::to_string(po + 10) +
                                                 " bytes");
  expect_read_error(full.substr(0, 40), "expected at least " + std::to_string(po) + " bytes");
}

TEST_F(CpcaFileTest, FlippedHeaderByteIsCorrupted) {
  expect_flipped_header_bytes_rejected(small_file_bytes(),
                                       "corrupted .cpca file: header checksum mismatch");
}

TEST_F(CpcaFileTest, FlippedPayloadByteIsCorrupted) {
  expect_flipped_payload_bytes_rejected(small_file_bytes(),
                                        "corrupted .cpca file: payload checksum mismatch");
}

TEST_F(CpcaFileTest, DamagedPrefixFields) {
  const std::string good = small_file_bytes();
  std::string bad = good;
  bad[3] = 'X';
  expect_read_error(bad, "not a .cpca file (it starts 50 52 54 58 50 43 41 00, not");
  expect_read_error("\x89PNG\r\n\x1a\n and more bytes of an image", "not a .cpca file");
  expect_read_error("PRTC", "truncated .cpca file: 4 bytes, inside the 8-byte magic");
  expect_read_error(std::string("PRTCPCA\0\1\0", 10),
                    "truncated .cpca file: 10 bytes, inside the 16-byte prefix");
  bad = good;
  put_u32(bad, 8, 5);
  expect_read_error(bad,
                    "unsupported .cpca version 5 (this build reads versions 1 to 4; written by "
                    "a newer prt?)");
  put_u32(bad, 8, 0);
  expect_read_error(bad, "unsupported .cpca version 0 (this build reads versions 1 to 4)");
  bad = good;
  put_u32(bad, 12, 0xffffff00u);
  expect_read_error(bad, "corrupted .cpca file: header size");
  put_u32(bad, 12, 8);
  expect_read_error(bad, "corrupted .cpca file: header size 8 is impossible");
  put_u32(bad, 12, static_cast<std::uint32_t>(header_bytes(good) + 16));  // aligned, too long
  expect_read_error(bad, "header checksum mismatch");
}

TEST_F(CpcaFileTest, BakeFileIsNamedAsSuch) {
  BakeFile bake = make_bake({}, 1);
  prt::write_bake(path("b.prtb"), bake);
  expect_input_error([&] { prt::read_cpca(path("b.prtb")); }, path("b.prtb"),
                     "not a .cpca file: it is a .prtb bake file");
}

TEST_F(CpcaFileTest, TrailingBytesAreRejected) {
  const std::string good = small_file_bytes();
  expect_read_error(good + "x", {"corrupted .cpca file: expected " + std::to_string(good.size()) +
                                     " bytes, the file has " + std::to_string(good.size() + 1),
                                 "1 unexpected bytes after the payload checksum"});
  expect_read_error(good + std::string(100, '\0'), "100 unexpected bytes");
}

// Header values out of range, in files whose header checksum is right (a buggy writer).
TEST_F(CpcaFileTest, HeaderValuesOutOfRange) {
  const std::string good = small_file_bytes();
  struct Case {
    std::size_t at;
    std::uint32_t value;
    std::string needle;
  };
  const Case cases[] = {
      {kOffMethod, 3, "unknown method 3 (0 vq, 1 static, 2 iterative)"},
      {kOffAdaptive, 2, "adaptive is 2, not 0 or 1"},
      {kOffHasReference, 7, "has_reference is 7, not 0 or 1"},
      {kOffShadows, 2, "shadows is 2, not 0 or 1"},
      {kOffUp, 3, "up axis 3 is not 0 (x), 1 (y) or 2 (z)"},
      {kOffUp, 0xffffffffu, "up axis 4294967295 is not 0 (x), 1 (y) or 2 (z)"},
      {kOffAlbedo, 2, "albedo is 2, not 0 or 1"},
      {kOffAlbedo, 1, "payload size"},
      {kOffClusters, 4, "4 clusters for 3 vertices"},
      {kOffClusters, 0, "0 clusters for 3 vertices"},
      {kOffClusters, 1, "payload size"},
      {kOffMaxPca, 65, "max_pca 65 is more than 64"},
      {kOffMaxPca, 3, "payload size"},
      {kOffHasReference, 0, "payload size"},
      {kOffDims, 5, "has 1 x 4 matrices and 4 dims, the header says 1 x 4 and 5"},
      {kOffRows, 2, "the header says 2 x 4 and 4"},
      {kOffCols, 9, "the header says 1 x 9 and 4"},
      {kOffChannels, 3, "has 1 x 4 matrices and 12 dims, the header says 1 x 4 and 4"},
      {kOffChannels, 2, "channels is 2, not 1 or 3"},
      {kOffKind, 7, "unknown transfer kind 7"},
      {kOffLightOrder, 0, "light order 0 is outside [1, 64]"},
      {kOffExitOrder, 1, "exit order 1 of a diffuse bake must be 0"},
      {kOffVertices, 4, "payload size"},
      {kOffTriangles, 2, "payload size"},
      {kOffMaterialLength, 0x7fffffff, "more than the 1048576 allowed"},
      {kOffMaterialLength, 1000, "runs past the end of the"},
  };
  for (const Case& c : cases) {
    std::string bad = good;
    put_u32(bad, c.at, c.value);
    reseal_header(bad);
    expect_read_error(bad, {"inconsistent .cpca header: ", c.needle},
                      "offset " + std::to_string(c.at) + " = " + std::to_string(c.value));
  }
  const std::pair<std::size_t, double> figures[] = {
      {kOffSquaredError, std::numeric_limits<double>::quiet_NaN()},
      {kOffDataNorm, std::numeric_limits<double>::infinity()},
      {kOffRelativeError, -1.0},
      {kOffSeconds, -0.5}};
  const char* figure_needles[] = {"squared error is nan, not finite",
                                  "data squared norm is inf, not finite",
                                  "relative error is -1, negative", "seconds is -0.5, negative"};
  for (std::size_t i = 0; i < std::size(figures); ++i) {
    std::string bad = good;
    put_f64(bad, figures[i].first, figures[i].second);
    reseal_header(bad);
    expect_read_error(bad, {"inconsistent .cpca header: ", figure_needles[i]});
  }
  std::string bad = good;
  put_u64(bad, kOffPayloadBytes, get_u64(good, kOffPayloadBytes) + 4);
  reseal_header(bad);
  expect_read_error(bad, "payload size");
  // A nonzero padding byte: lengthen the options until the header section ends in padding.
  {
    CpcaFile f = make_cpca(small());
    std::string padded;
    for (int n = 0; n < 16; ++n, f.header.options_json += ' ') {
      prt::write_cpca(path("padded.cpca"), f);
      padded = read_bytes(path("padded.cpca"));
      if (kPrefix + header_bytes(padded) >
          kOffMaterialLength + 16 + f.header.material.size() + f.header.projection.size() +
              f.header.bake_options_json.size() + f.header.options_json.size())
        break;
    }
    const std::size_t last = kPrefix + header_bytes(padded) - 1;
    ASSERT_EQ(padded[last], '\0');
    padded[last] = 1;
    reseal_header(padded);
    expect_read_error(padded, "nonzero padding byte at " + std::to_string(last));
  }
  // Counts whose payload exceeds 2^64 bytes: K = V = 2^32 - 1, M = 64, D = 3 x 4096 x 4096.
  bad = good;
  put_u32(bad, kOffKind, 1);
  put_u32(bad, kOffVertices, 0xffffffffu);
  put_u32(bad, kOffClusters, 0xffffffffu);
  put_u32(bad, kOffMaxPca, 64);
  put_u32(bad, kOffChannels, 3);
  put_u32(bad, kOffLightOrder, 64);
  put_u32(bad, kOffExitOrder, 64);
  put_u32(bad, kOffRows, 4096);
  put_u32(bad, kOffCols, 4096);
  put_u32(bad, kOffDims, 3 * 4096 * 4096);
  reseal_header(bad);
  expect_read_error(bad, "the counts need a payload of more than 2^64 bytes");
  // Consistent counts for a much larger file: reported as truncated, without allocating it.
  bad = good;
  const std::uint64_t big = documented_payload(1000000, 1, 2, 2, 4, true);
  put_u32(bad, kOffVertices, 1000000);
  put_u64(bad, kOffPayloadBytes, big);
  reseal_header(bad);
  expect_read_error(bad, {"truncated .cpca file inside the payload: expected " +
                          std::to_string(payload_offset(good) + big + 4) + " bytes"});
  // The mesh checksum in the header must be that of the stored mesh.
  bad = good;
  put_u64(bad, kOffMeshChecksum, get_u64(good, kOffMeshChecksum) ^ 1);
  reseal_header(bad);
  expect_read_error(bad, "inconsistent .cpca file: the header's mesh checksum");
}

// Payload values no valid writer produces, in files whose checksums are right.
TEST_F(CpcaFileTest, InvalidPayloadValues) {
  const std::string good = small_file_bytes();
  const Offsets o = offsets(payload_offset(good), 3, 1, 2, 2, 4, true);
  ASSERT_EQ(o.end + 4, good.size());
  ASSERT_EQ(get_u32(good, o.ids), 0u);
  ASSERT_EQ(get_u32(good, o.ids + 4), 1u);
  ASSERT_EQ(get_u32(good, o.ids + 8), 0u);
  const auto with_u32 = [&](std::size_t at, std::uint32_t value) {
    std::string bad = good;
    put_u32(bad, at, value);
    reseal_payload(bad);
    return bad;
  };
  const auto with_f32 = [&](std::size_t at, float value) {
    return with_u32(at, std::bit_cast<std::uint32_t>(value));
  };
  const auto with_f64 = [&](std::size_t at, double value) {
    std::string bad = good;
    put_f64(bad, at, value);
    reseal_payload(bad);
    return bad;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const std::string invalid = "invalid .cpca payload: ";
  expect_read_error(with_u32(o.ids + 4, 2),
                    {invalid, "the cluster id 2 of vertex 1 is not below the 2 clusters"});
  expect_read_error(with_u32(o.pca_counts, 3),
                    {invalid, "cluster 0 has n' = 3 PCA vectors, not in [0, max_pca = 2]"});
  expect_read_error(with_u32(o.pca_counts + 4, 0),
                    {invalid, "basis vector 0 of cluster 1 (n' = 0) is padding"});
  // Basis row 1 of cluster 0 (n' = 1) is padding: element 2 at ((0 * 2 + 1) * 4 + 2).
  expect_read_error(with_f32(o.basis + 4 * 6, 0.5f),
                    {invalid,
                     "basis vector 1 of cluster 0 (n' = 1) is padding but its element 2 "
                     "is 0.5, not zero"});
  // Weight 1 of vertex 2 (cluster 0, n' = 1) is padding.
  expect_read_error(with_f32(o.weights + 4 * 5, 0.25f),
                    {invalid,
                     "weight 1 of vertex 2 (cluster 0, n' = 1) is padding but is 0.25, "
                     "not zero"});
  expect_read_error(with_u32(o.sizes, 5),
                    {invalid, "the size of cluster 0 is 5, but 2 vertices have that cluster id"});
  expect_read_error(with_f32(o.means + 4 * 7, nan),
                    {invalid,
                     "1 of 8 mean values are NaN or infinite (the first at cluster 1, "
                     "element 3)"});
  expect_read_error(with_f32(o.basis + 4 * 13, -inf),
                    "1 of 16 basis values are NaN or infinite (the first at cluster 1, vector 1, "
                    "element 1)");
  expect_read_error(with_f32(o.weights + 4 * 2, nan),
                    "1 of 6 weight values are NaN or infinite (the first at vertex 1, weight 0)");
  expect_read_error(with_f64(o.cluster_errors + 8, std::numeric_limits<double>::infinity()),
                    "1 of 2 cluster error values are NaN or infinite (the first at cluster 1)");
  expect_read_error(with_f32(o.vertex_errors + 8, nan),
                    "1 of 3 vertex error values are NaN or infinite (the first at vertex 2)");
  expect_read_error(with_f32(o.reference + 4 * 9, inf),
                    "1 of 12 reference values are NaN or infinite (the first at vertex 2, "
                    "element 1)");
  expect_read_error(with_f32(o.vertex_errors + 4, -1.0f), "the error of vertex 1 is -1, negative");
  expect_read_error(with_f64(o.cluster_errors, -0.5), "the error of cluster 0 is -0.5, negative");
  expect_read_error(with_f32(o.positions + 4, inf),
                    {invalid, "the position of vertex 0 is not finite"});
  expect_read_error(with_f32(o.normals, 2.0f), "is not a right-handed orthonormal frame");
  expect_read_error(with_u32(o.triangles + 4, 3),
                    "triangle 0 has vertex index 3, not below the 3 vertices");
  // A changed position passes its CRC here, but not the header's mesh checksum.
  expect_read_error(with_f32(o.positions, 0.125f),
                    "inconsistent .cpca file: the header's mesh checksum");
}

TEST_F(CpcaFileTest, MissingFileOrDirectory) {
  expect_input_error([&] { prt::read_cpca(path("missing.cpca")); }, path("missing.cpca"),
                     "cannot open");
  expect_input_error([&] { prt::read_cpca(dir_.string()); }, dir_.string(), "is a directory");
}

// ---- The writer's refusals ---------------------------------------------------------------------

TEST_F(CpcaFileTest, WriteRejectsInconsistentFiles) {
  const std::string p = path("bad.cpca");
  const auto refuse = [&](const std::function<void(CpcaFile&)>& edit, const std::string& needle) {
    CpcaFile f = make_cpca(exit_rgb(true));
    edit(f);
    expect_internal_error([&] { prt::write_cpca(p, f); }, needle);
  };
  using F = CpcaFile&;
  refuse([](F f) { f.model.pca_count.pop_back(); }, "2 n' counts, the header needs 3");
  refuse([](F f) { f.model.means.pop_back(); }, "323 mean values, the header needs 324");
  refuse([](F f) { f.model.basis.pop_back(); }, "basis values, the header needs 1296");
  refuse([](F f) { f.model.assignment.pop_back(); }, "6 cluster ids, the header needs 7");
  refuse([](F f) { f.model.weights.pop_back(); }, "27 weights, the header needs 28");
  refuse([](F f) { f.cluster_size.pop_back(); }, "2 cluster sizes, the header needs 3");
  refuse([](F f) { f.cluster_error.push_back(0); }, "4 cluster errors, the header needs 3");
  refuse([](F f) { f.vertex_error.pop_back(); }, "6 vertex errors, the header needs 7");
  refuse([](F f) { f.reference.pop_back(); }, "755 reference values, the header needs 756");
  refuse([](F f) { f.header.has_reference = false; }, "756 reference values, the header needs 0");
  refuse([](F f) { f.model.points = 8; }, "the model has 8 points");
  refuse([](F f) { f.model.dims = 9; }, "the model has 7 points of 9 dims");
  refuse([](F f) { f.model.max_pca = 5; }, "max_pca 5; the header says");
  refuse([](F f) { f.header.clusters = 2; }, "3 clusters and max_pca 4; the header says 7, 108, 2");
  refuse([](F f) { f.model.assignment[4] = 3; }, "the cluster id 3 of vertex 4 is not below");
  refuse([](F f) { f.model.pca_count[2] = 5; }, "cluster 2 has n' = 5 PCA vectors");
  refuse([](F f) { f.model.pca_count[2] = -1; }, "cluster 2 has n' = -1 PCA vectors");
  refuse([](F f) { f.model.basis[(2 * 4 + 3) * 108 + 7] = 1e-30f; },
         "basis vector 3 of cluster 2 (n' = 1) is padding but its element 7 is 1e-30");
  refuse([](F f) { f.model.weights[0 * 4 + 0] = 1.0f; },  // vertex 0 is in cluster 0, n' = 0
         "weight 0 of vertex 0 (cluster 0, n' = 0) is padding");
  refuse([](F f) { f.model.means[5] = std::numeric_limits<float>::quiet_NaN(); },
         "invalid model: 1 of 324 mean values are NaN");
  refuse([](F f) { f.model.weights[4 * 1] = std::numeric_limits<float>::infinity(); },
         "weight values are NaN or infinite (the first at vertex 1, weight 0)");
  refuse([](F f) { f.vertex_error[2] = std::numeric_limits<float>::quiet_NaN(); },
         "vertex error values are NaN");
  refuse([](F f) { f.vertex_error[2] = -1; }, "the error of vertex 2 is -1, negative");
  refuse([](F f) { f.cluster_error[1] = std::numeric_limits<double>::infinity(); },
         "cluster error values are NaN");
  refuse([](F f) { f.reference[10] = std::numeric_limits<float>::quiet_NaN(); },
         "reference values are NaN or infinite (the first at vertex 0, element 10)");
  refuse([](F f) { ++f.cluster_size[0]; }, "the size of cluster 0 is 4, but 3 vertices");
  refuse([](F f) { f.header.mesh_checksum ^= 1; }, "mesh_checksum");
  refuse([](F f) { f.header.up = 'w'; }, "up axis 'w' (code 119) is not x, y or z");
  refuse([](F f) { f.mesh.clear_frames(); }, "no normals, tangents and bitangents");
  refuse([](F f) { f.mesh.normals[3] *= 2.0f; }, "frame (tangent, bitangent, normal) of vertex 3");
  refuse([](F f) { f.header.method = static_cast<prt::cpca::Method>(7); }, "unknown method 7");
  refuse([](F f) { f.header.squared_error = std::numeric_limits<double>::quiet_NaN(); },
         "invalid header: squared error is nan");
  refuse([](F f) { f.header.material = std::string("a\0b", 3); }, "material contains a NUL");
  refuse([](F f) { f.header.options_json.assign(prt::kMaxBakeStringBytes + 1, 'x'); },
         "options is 1048577 bytes");
  refuse([](F f) { f.header.max_pca = 65; }, "max_pca 65 is more than 64");
  EXPECT_TRUE(files().empty());
}

// ---- Atomic replacement ------------------------------------------------------------------------

TEST_F(CpcaFileTest, FailedWriteKeepsTheExistingFile) {
  const std::string p = path("good.cpca");
  prt::write_cpca(p, make_cpca({}));
  const std::string before = read_bytes(p);

  CpcaFile refused = make_cpca(exit_rgb(true));
  refused.model.means[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(prt::write_cpca(p, refused), prt::InternalError);
  EXPECT_EQ(read_bytes(p), before);

  // The write fails part way (file size limit; SIGXFSZ ignored): temporary removed, old kept.
  const CpcaFile big = make_cpca(exit_rgb(true));
  ASSERT_NO_FATAL_FAILURE(expect_cut_write_keeps_target(
      p, before, [&] { prt::write_cpca(p, big); }));  // the file is about 10 KB
  expect_same(make_cpca({}), prt::read_cpca(p));
}

// A directory without write permission, a parent that is a file, a missing parent, and a
// non-empty directory in the way of the rename: each refused, nothing left behind.
TEST_F(CpcaFileTest, UnwritableDirectoryLeavesNothing) {
  const CpcaFile f = make_cpca({});
  expect_unwritable_targets_leave_nothing("cpca",
                                          [&](const std::string& p) { prt::write_cpca(p, f); });
}

// ---- make_cpca_file ----------------------------------------------------------------------------

// Three vertices of a grey order-2 diffuse bake (D = 4), two clusters, max_pca 1:
//   cluster 0: mean (1, 0, 0, 0), one vector (0, 1, 0, 0); cluster 1: mean (0, 0.5, 0, 0), n' 0.
//   vertex 0 (cluster 0, w = 2):  x = (1, 2, 0, 0.5),  x~ = (1, 2, 0, 0),     error 0.25
//   vertex 1 (cluster 1):         x = (0, 0.5, 3, 0),  x~ = (0, 0.5, 0, 0),   error 9
//   vertex 2 (cluster 0, w = -1): x = (2, -1, 0, 0),   x~ = (1, -1, 0, 0),    error 1
// |x|^2: 5.25, 9.25, 5; total error 10.25 of 19.5; cluster errors 1.25 and 9, sizes 2 and 1.
TEST(MakeCpcaFile, VertexErrorIsTheHandComputedReconstructionError) {
  Spec s;
  s.light_order = 2;
  s.vertices = 3;
  s.triangles = 1;
  BakeFile bake = make_bake(s, 5);
  bake.transfer = {1, 2, 0, 0.5f, /**/ 0, 0.5f, 3, 0, /**/ 2, -1, 0, 0};
  prt::cpca::Model m;
  m.points = 3;
  m.dims = 4;
  m.clusters = 2;
  m.max_pca = 1;
  m.pca_count = {1, 0};
  m.means = {1, 0, 0, 0, /**/ 0, 0.5f, 0, 0};
  m.basis = {0, 1, 0, 0, /**/ 0, 0, 0, 0};
  m.assignment = {0, 1, 0};
  m.weights = {2, 0, -1};
  prt::cpca::Options options;
  options.method = prt::cpca::Method::Iterative;
  options.seed = 42;

  // Stats without per-cluster figures: everything recomputed.
  prt::cpca::Stats empty;
  empty.iterations = 4;
  empty.seconds = 1.5;
  const CpcaFile f = prt::make_cpca_file(bake, m, empty, options, false);
  EXPECT_EQ(f.vertex_error, (std::vector<float>{0.25f, 9.0f, 1.0f}));
  EXPECT_EQ(f.cluster_size, (std::vector<std::uint32_t>{2, 1}));
  EXPECT_EQ(f.cluster_error, (std::vector<double>{1.25, 9.0}));
  EXPECT_EQ(f.header.squared_error, 10.25);
  EXPECT_EQ(f.header.data_squared_norm, 19.5);
  EXPECT_EQ(f.header.relative_error, 10.25 / 19.5);
  EXPECT_EQ(f.header.iterations, 4u);
  EXPECT_EQ(f.header.seconds, 1.5);
  EXPECT_TRUE(f.reference.empty());
  EXPECT_FALSE(f.header.has_reference);

  // Stats with per-cluster figures: copied, vertex errors still computed.
  prt::cpca::Stats given;
  given.cluster_size = {2, 1};
  given.cluster_error = {1.5, 8.5};
  given.squared_error = 10.0;
  given.data_squared_norm = 20.0;
  given.relative_error = 0.5;
  const CpcaFile g = prt::make_cpca_file(bake, m, given, options, true);
  EXPECT_EQ(g.vertex_error, (std::vector<float>{0.25f, 9.0f, 1.0f}));
  EXPECT_EQ(g.cluster_error, (std::vector<double>{1.5, 8.5}));
  EXPECT_EQ(g.header.squared_error, 10.0);
  EXPECT_EQ(g.header.data_squared_norm, 20.0);
  EXPECT_EQ(g.header.relative_error, 0.5);
  EXPECT_TRUE(g.header.has_reference);
  EXPECT_TRUE(same_bits(g.reference, bake.transfer));
}

// A random exit RGB model: every vertex error equals a direct double-precision evaluation of
// |x_p - (x_0 + sum_{i < n'} w_i x_i)|^2, and the header copies the bake and the options.
TEST(MakeCpcaFile, RandomModelErrorsAndHeaderFields) {
  const Spec s = exit_rgb(false);
  const BakeFile bake = make_bake(s, 8);
  const prt::cpca::Model m = make_model(7, 108, s.pca_count, 8);
  const prt::cpca::Options options = make_options(s);
  const CpcaFile f = prt::make_cpca_file(bake, m, {}, options, false);
  ASSERT_EQ(f.vertex_error.size(), 7u);
  std::vector<double> cluster(3, 0.0);
  for (std::size_t p = 0; p < 7; ++p) {
    const std::size_t k = m.assignment[p];
    double e = 0;
    for (std::size_t j = 0; j < 108; ++j) {
      double r = m.means[k * 108 + j];
      for (std::size_t i = 0; i < static_cast<std::size_t>(m.pca_count[k]); ++i)
        r += double{m.weights[p * 4 + i]} * m.basis[(k * 4 + i) * 108 + j];
      const double d = bake.transfer[p * 108 + j] - r;
      e += d * d;
    }
    EXPECT_EQ(f.vertex_error[p], static_cast<float>(e)) << p;
    cluster[k] += e;
  }
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_NEAR(f.cluster_error[k], cluster[k], 1e-9 * cluster[k]) << k;
  const prt::CpcaHeader& h = f.header;
  EXPECT_EQ(h.kind, TransferKind::Exit);
  EXPECT_EQ(h.vertices, 7u);
  EXPECT_EQ(h.triangles, 5u);
  EXPECT_EQ(h.channels, 3u);
  EXPECT_EQ(h.light_order, 3u);
  EXPECT_EQ(h.exit_order, 2u);
  EXPECT_EQ(h.rays, bake.header.rays);
  EXPECT_EQ(h.bounces, bake.header.bounces);
  EXPECT_EQ(h.shadows, bake.header.shadows);
  EXPECT_EQ(h.up, 'z');  // seed 8
  EXPECT_EQ(h.up, bake.header.up);
  EXPECT_EQ(h.mesh_checksum, bake.header.mesh_checksum);
  EXPECT_EQ(h.material, bake.header.material);
  EXPECT_EQ(h.projection, bake.header.projection);
  EXPECT_EQ(h.bake_options_json, bake.header.options_json);
  EXPECT_EQ(h.method, prt::cpca::Method::Static);
  EXPECT_TRUE(h.adaptive);
  EXPECT_EQ(h.clusters, 3u);
  EXPECT_EQ(h.max_pca, 4u);
  EXPECT_EQ(h.seed, options.seed);
  EXPECT_EQ(h.options_json,
            "{\"clusters\": 4, \"pca\": 2, \"pca_max\": 4, \"method\": \"static\", "
            "\"adaptive\": true, \"target_error\": 0, \"max_iterations\": 20, "
            "\"lloyd_iterations\": 8, \"seed\": 18364758544493064720, \"threads\": 2}");
  EXPECT_TRUE(same_bits(f.mesh.positions, bake.mesh.positions));
  EXPECT_TRUE(same_bits(f.model.means, m.means));
}

// The overload that takes the bake and the model over makes the same file as the one that
// copies them, with and without the reference, and leaves the bake empty.
TEST_F(CpcaFileTest, TakingTheBakeOverMakesTheCopiesFile) {
  const Spec s = exit_rgb(false);
  const prt::cpca::Options options = make_options(s);
  for (const bool keep : {false, true}) {
    SCOPED_TRACE(keep ? "with the reference" : "without the reference");
    BakeFile bake = make_bake(s, 9);
    prt::cpca::Model m = make_model(7, 108, s.pca_count, 9);
    const prt::cpca::Stats st = make_stats(m);
    prt::write_cpca(path("copied.cpca"), prt::make_cpca_file(bake, m, st, options, keep));
    const std::vector<float> transfer = bake.transfer;
    const CpcaFile taken = prt::make_cpca_file(std::move(bake), std::move(m), st, options, keep);
    prt::write_cpca(path("taken.cpca"), taken);
    EXPECT_EQ(read_bytes(path("taken.cpca")), read_bytes(path("copied.cpca")));
    EXPECT_TRUE(bake.transfer.empty());  // NOLINT(bugprone-use-after-move): left empty, said so
    EXPECT_TRUE(bake.mesh.positions.empty() && bake.mesh.triangles.empty());
    EXPECT_TRUE(same_bits(taken.reference, keep ? transfer : std::vector<float>{}));
  }
}

TEST(MakeCpcaFile, RejectsAModelThatDoesNotMatchTheBake) {
  const Spec s = exit_rgb(false);
  const BakeFile bake = make_bake(s, 8);
  const prt::cpca::Model good = make_model(7, 108, s.pca_count, 8);
  const prt::cpca::Options options = make_options(s);
  const auto refuse = [&](const std::function<void(prt::cpca::Model&, prt::cpca::Stats&)>& edit,
                          const std::string& needle) {
    prt::cpca::Model m = good;
    prt::cpca::Stats st = make_stats(good);
    edit(m, st);
    expect_internal_error([&] { prt::make_cpca_file(bake, m, st, options, true); }, needle);
  };
  using M = prt::cpca::Model&;
  using S = prt::cpca::Stats&;
  refuse([](M m, S) { m.dims = 36; },
         "the model has 7 points of 36 dims, the bake 7 vertices of 108");
  refuse([](M m, S) { m.points = 6; }, "the model has 6 points");
  refuse([](M m, S) { m.weights.pop_back(); }, "27 weights, the header needs 28");
  refuse([](M m, S) { m.assignment[1] = 3; }, "the cluster id 3 of vertex 1 is not below the 3");
  refuse([](M m, S) { m.pca_count[0] = 5; }, "cluster 0 has n' = 5");
  refuse([](M, S st) { st.cluster_error.pop_back(); }, "2 cluster errors, the model 3 clusters");
  refuse([](M, S st) { st.cluster_size[0] = 1; }, "the size of cluster 0 is 1, but 3 vertices");
  BakeFile short_bake = bake;
  short_bake.transfer.pop_back();
  expect_internal_error([&] { prt::make_cpca_file(short_bake, good, {}, options, false); },
                        "755 transfer values");
}

// ---- Export ------------------------------------------------------------------------------------

TEST_F(CpcaFileTest, ExportNpyShapesAndContents) {
  for (bool reference : {true, false}) {
    SCOPED_TRACE(reference ? "with reference" : "without reference");
    const CpcaFile f = make_cpca(exit_rgb(reference), 5);
    const std::string out = path(reference ? "npy/ref" : "npy/noref");
    const std::vector<prt::NpyExport> written = prt::export_cpca_npy(f, out);
    std::vector<std::string> names = {"positions.npy",  "normals.npy",     "tangents.npy",
                                      "bitangents.npy", "indices.npy",     "cluster_ids.npy",
                                      "weights.npy",    "means.npy",       "basis.npy",
                                      "pca_counts.npy", "vertex_error.npy"};
    if (reference) names.push_back("reference.npy");
    ASSERT_EQ(written.size(), names.size());
    const std::vector<std::uint32_t> counts = {0, 4, 1};
    // Per file: its data, its shape, whether it is <u4.
    using Shape = std::vector<std::size_t>;
    const struct {
      const void* data;
      Shape shape;
      bool u4;
    } expected[] = {{f.mesh.positions.data(), {7, 3}, false},
                    {f.mesh.normals.data(), {7, 3}, false},
                    {f.mesh.tangents.data(), {7, 3}, false},
                    {f.mesh.bitangents.data(), {7, 3}, false},
                    {f.mesh.triangles.data(), {5, 3}, true},
                    {f.model.assignment.data(), {7}, true},
                    {f.model.weights.data(), {7, 4}, false},
                    {f.model.means.data(), {3, 3, 4, 9}, false},
                    {f.model.basis.data(), {3, 4, 3, 4, 9}, false},
                    {counts.data(), {3}, true},
                    {f.vertex_error.data(), {7}, false},
                    {f.reference.data(), {7, 3, 4, 9}, false}};
    for (std::size_t i = 0; i < names.size(); ++i) {
      SCOPED_TRACE(names[i]);
      EXPECT_EQ(written[i].path, (fs::path(out) / names[i]).string());
      const prt::npy::Array a = prt::npy::read(written[i].path);
      EXPECT_EQ(a.dtype, expected[i].u4 ? "<u4" : "<f4");
      EXPECT_EQ(a.dtype, written[i].dtype);
      EXPECT_EQ(a.shape, written[i].shape);
      EXPECT_EQ(a.shape, expected[i].shape);
      ASSERT_FALSE(a.bytes.empty());
      EXPECT_EQ(std::memcmp(a.bytes.data(), expected[i].data, a.bytes.size()), 0);
    }
    // One element by index: means[cluster 2, channel 1, row 3, col 7].
    const std::vector<float> means = prt::npy::read((fs::path(out) / "means.npy").string()).f32();
    EXPECT_EQ(means[((2 * 3 + 1) * 4 + 3) * 9 + 7], f.model.means[2 * 108 + (1 * 4 + 3) * 9 + 7]);
    std::sort(names.begin(), names.end());
    EXPECT_EQ(files(out), names);  // and no temporary files
  }
  write_bytes(path("file"), "x");
  expect_input_error([&] { prt::export_cpca_npy(make_cpca({}), path("file")); }, path("file"),
                     "cannot create directory");
  CpcaFile bad = make_cpca({});
  bad.vertex_error.pop_back();
  expect_internal_error([&] { prt::export_cpca_npy(bad, path("npy/bad")); }, "vertex errors");
}

// ---- sniff_file_type ---------------------------------------------------------------------------

TEST_F(CpcaFileTest, SniffFileType) {
  prt::write_bake(path("a.prtb"), make_bake({}, 1));
  prt::write_cpca(path("a.cpca"), make_cpca({}));
  EXPECT_EQ(prt::sniff_file_type(path("a.prtb")), "prtb");
  EXPECT_EQ(prt::sniff_file_type(path("a.cpca")), "cpca");
  write_bytes(path("short"), std::string("PRTCPCA", 7));  // the magic without its NUL
  EXPECT_EQ(prt::sniff_file_type(path("short")), "");
  write_bytes(path("empty"), "");
  EXPECT_EQ(prt::sniff_file_type(path("empty")), "");
  write_bytes(path("text.txt"), "PRTCPCA is a magic string, and this is a text file\n");
  EXPECT_EQ(prt::sniff_file_type(path("text.txt")), "");
  write_bytes(path("bakeish"), std::string("PRTBAKE\1", 8));
  EXPECT_EQ(prt::sniff_file_type(path("bakeish")), "");
  expect_input_error([&] { prt::sniff_file_type(path("missing")); }, path("missing"),
                     "cannot open");
  expect_input_error([&] { prt::sniff_file_type(dir_.string()); }, dir_.string(),
                     "is a directory, not a regular file");
}

}  // namespace
