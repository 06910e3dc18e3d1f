// The .glb export of a .cpca file (host/io/gltf_export.h): a small compressed bake exported,
// read back with tinygltf, its per-vertex transfer reconstructed from the exported attributes
// and constants as docs/file-formats.md says an engine should, and compared with
// cpca::reconstruct; the mesh, the layout fields and the atomic write.
#include "host/io/gltf_export.h"

#include "host/core/error.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/mesh/mesh_io.h"
#include "host/mesh/tiny_gltf.h"
#include "tests/test_bake.h"
#include "tests/test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace prt {
namespace {

// The export copies floats; the engine's sum (mean + sum_i w_i basis_i, in float) and
// cpca::reconstruct may round differently: a few float ulps of the largest term.
constexpr float kFloatRounding = 1e-5f;

CpcaFile compressed(TransferKind kind, std::uint32_t channels, std::uint32_t exit_order,
                    std::size_t clusters, int pca) {
  const BakeFile bake = test::random_bake({.kind = kind,
                                           .channels = channels,
                                           .light_order = 3,
                                           .exit_order = exit_order,
                                           .vertices = 40,
                                           .triangles = 40,  // every vertex used
                                           .range = 1.0f,
                                           .random_triangles = false,
                                           .rays = 64,
                                           .bounces = 0},
                                          7);
  cpca::Options o;
  o.clusters = clusters;
  o.pca = pca;
  o.threads = 1;
  cpca::Stats stats;
  const cpca::Model m = compress_bake(bake, o, &stats);
  return make_cpca_file(bake, m, stats, o, false);
}

// Element i (of `width` floats or one integer) of accessor `index`, as an engine reads it.
const unsigned char* element(const tinygltf::Model& g, int index, std::size_t i,
                             std::size_t bytes) {
  const tinygltf::Accessor& a = g.accessors.at(static_cast<std::size_t>(index));
  const tinygltf::BufferView& v = g.bufferViews.at(static_cast<std::size_t>(a.bufferView));
  const std::size_t stride = v.byteStride ? v.byteStride : bytes;
  EXPECT_LE(v.byteOffset + a.byteOffset + i * stride + bytes, v.byteOffset + v.byteLength);
  return g.buffers.at(static_cast<std::size_t>(v.buffer)).data.data() + v.byteOffset +
         a.byteOffset + i * stride;
}
float float_at(const tinygltf::Model& g, int index, std::size_t i) {
  float f;
  std::memcpy(&f, element(g, index, i, 4), 4);
  return f;
}

class GltfExportTest : public test::TempDirTest {
 protected:
  GltfExportTest() : TempDirTest("gltf_export_test") {}

  // Writes `file` as a .cpca, reads it back, exports it, loads the .glb with tinygltf.
  tinygltf::Model round_trip(const CpcaFile& file, CpcaFile* read) {
    write_cpca(path("in.cpca"), file);
    *read = read_cpca(path("in.cpca"));
    export_cpca_gltf(*read, path("out.glb"));
    tinygltf::TinyGLTF loader;
    loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int,
                             const unsigned char*, int, void*) { return true; },
                          nullptr);
    tinygltf::Model g;
    std::string err, warn;
    EXPECT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, path("out.glb"))) << err;
    EXPECT_EQ(files(), (std::vector<std::string>{"in.cpca", "out.glb"}));
    return g;
  }

  // The checks every export passes: mesh, layout, and the reconstruction.
  void expect_reproduces(const CpcaFile& file) {
    CpcaFile f;
    const tinygltf::Model g = round_trip(file, &f);
    ASSERT_EQ(g.meshes.size(), 1u);
    ASSERT_EQ(g.meshes[0].primitives.size(), 1u);
    const tinygltf::Primitive& prim = g.meshes[0].primitives[0];
    EXPECT_EQ(prim.mode, TINYGLTF_MODE_TRIANGLES);
    const std::size_t V = f.mesh.positions.size();
    const auto attribute = [&](const std::string& name) {
      const auto it = prim.attributes.find(name);
      EXPECT_NE(it, prim.attributes.end()) << name;
      return it == prim.attributes.end() ? -1 : it->second;
    };
    // Every vertex attribute's elements start on 4-byte boundaries (glTF 2.0, 3.6.2.4).
    for (const auto& [name, index] : prim.attributes) {
      const tinygltf::Accessor& a = g.accessors.at(static_cast<std::size_t>(index));
      const tinygltf::BufferView& v = g.bufferViews.at(static_cast<std::size_t>(a.bufferView));
      EXPECT_EQ((v.byteOffset + a.byteOffset) % 4, 0u) << name;
      const int size =
          tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(a.componentType)) *
          tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
      EXPECT_EQ((v.byteStride ? v.byteStride : static_cast<std::size_t>(size)) % 4, 0u) << name;
      EXPECT_EQ(a.count, V) << name;
    }
    // The mesh, bit for bit.
    for (std::size_t p = 0; p < V; ++p)
      for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(float_at(g, attribute("POSITION"), 3 * p + static_cast<std::size_t>(c)),
                  f.mesh.positions[p][c]);
        EXPECT_EQ(float_at(g, attribute("NORMAL"), 3 * p + static_cast<std::size_t>(c)),
                  f.mesh.normals[p][c]);
        EXPECT_EQ(float_at(g, attribute("TANGENT"), 4 * p + static_cast<std::size_t>(c)),
                  f.mesh.tangents[p][c]);
        EXPECT_EQ(float_at(g, attribute("_BITANGENT"), 3 * p + static_cast<std::size_t>(c)),
                  f.mesh.bitangents[p][c]);
      }
    for (std::size_t t = 0; t < f.mesh.triangles.size(); ++t)
      for (std::size_t k = 0; k < 3; ++k) {
        std::uint32_t index;
        std::memcpy(&index, element(g, prim.indices, 3 * t + k, 4), 4);
        EXPECT_EQ(index, f.mesh.triangles[t][k]);
      }

    // The layout, from the mesh's extras.
    ASSERT_TRUE(g.meshes[0].extras.Has("prt_cpca"));
    const tinygltf::Value& x = g.meshes[0].extras.Get("prt_cpca");
    EXPECT_EQ(x.Get("layout_version").GetNumberAsInt(), kGltfCpcaLayoutVersion);
    EXPECT_EQ(x.Get("kind").Get<std::string>(), to_string(f.header.kind));
    const std::size_t C = static_cast<std::size_t>(x.Get("channels").GetNumberAsInt());
    const std::size_t R = static_cast<std::size_t>(x.Get("rows").GetNumberAsInt());
    const std::size_t N = static_cast<std::size_t>(x.Get("cols").GetNumberAsInt());
    const std::size_t K = static_cast<std::size_t>(x.Get("clusters").GetNumberAsInt());
    const std::size_t M = static_cast<std::size_t>(x.Get("max_pca").GetNumberAsInt());
    EXPECT_EQ(C, f.header.channels);
    EXPECT_EQ(R, f.header.rows());
    EXPECT_EQ(N, std::size_t{f.header.light_order} * f.header.light_order);
    EXPECT_EQ(K, f.model.clusters);
    EXPECT_EQ(M, static_cast<std::size_t>(f.model.max_pca));
    ASSERT_EQ(x.Get("pca_counts").ArrayLen(), K);
    for (std::size_t k = 0; k < K; ++k)
      EXPECT_EQ(x.Get("pca_counts").Get(static_cast<int>(k)).GetNumberAsInt(),
                f.model.pca_count[k]);
    EXPECT_EQ(x.Get("means_index").Get<std::string>(),
              "((k * channels + c) * rows + r) * cols + j");
    EXPECT_EQ(x.Get("basis_index").Get<std::string>(),
              "(((k * max_pca + i) * channels + c) * rows + r) * cols + j");
    const int means = x.Get("means").GetNumberAsInt();
    const int basis = x.Get("basis").GetNumberAsInt();
    EXPECT_EQ(g.accessors.at(static_cast<std::size_t>(means)).count, K * C * R * N);
    ASSERT_EQ(x.Get("weight_attributes").ArrayLen(), (M + 3) / 4);

    // The engine's reconstruction: x~[c][r][j] = mean_k[c][r][j] + sum_i w^i basis_k,i[c][r][j].
    const int cluster = attribute("_CLUSTER");
    const bool short_ids = g.accessors.at(static_cast<std::size_t>(cluster)).componentType ==
                           TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
    EXPECT_TRUE(short_ids);  // K <= 65536 here
    const std::size_t D = C * R * N;
    std::vector<float> expected(D);
    float worst = 0.0f;
    for (std::size_t p = 0; p < V; ++p) {
      std::uint16_t id16;
      std::memcpy(&id16, element(g, cluster, p, 2), 2);
      const std::size_t k = id16;
      ASSERT_EQ(k, f.model.assignment[p]);
      std::vector<float> w(M);
      for (std::size_t i = 0; i < M; ++i) {
        const int a =
            attribute(x.Get("weight_attributes").Get(static_cast<int>(i / 4)).Get<std::string>());
        w[i] = float_at(g, a, 4 * p + i % 4);
      }
      cpca::reconstruct(f.model, p, expected.data());
      for (std::size_t c = 0; c < C; ++c)
        for (std::size_t r = 0; r < R; ++r)
          for (std::size_t j = 0; j < N; ++j) {
            float t = float_at(g, means, ((k * C + c) * R + r) * N + j);
            for (std::size_t i = 0; i < M; ++i)
              t += w[i] * float_at(g, basis, (((k * M + i) * C + c) * R + r) * N + j);
            const float e = expected[(c * R + r) * N + j];
            EXPECT_NEAR(t, e, kFloatRounding * std::max(1.0f, std::abs(e))) << p << " " << c;
            worst = std::max(worst, std::abs(t - e));
          }
    }
    EXPECT_LT(worst, kFloatRounding);

    // The export is a mesh input too (host/mesh/mesh_gltf.h): the same positions and triangles.
    const LoadedMesh back = load_mesh(path("out.glb"));
    EXPECT_EQ(back.mesh.positions, f.mesh.positions);
    EXPECT_EQ(back.mesh.triangles, f.mesh.triangles);
  }
};

TEST_F(GltfExportTest, DiffuseRgbTransferIsReproduced) {
  expect_reproduces(compressed(TransferKind::Diffuse, 3, 0, 4, 3));
}

TEST_F(GltfExportTest, ExitMatricesAreReproducedWithMoreThanFourWeights) {
  const CpcaFile f = compressed(TransferKind::Exit, 1, 2, 3, 6);
  ASSERT_GT(f.model.max_pca, 4);  // two weight attributes, the second zero padded
  expect_reproduces(f);
}

TEST_F(GltfExportTest, UnwritableTargetLeavesNothing) {
  const CpcaFile f = compressed(TransferKind::Diffuse, 1, 0, 2, 1);
  expect_unwritable_targets_leave_nothing(
      "glb", [&](const std::string& target) { export_cpca_gltf(f, target); });
}

}  // namespace
}  // namespace prt
