// prt bake --auto's compression plan (host/pipeline/compress_auto.h): clusters and PCA vectors.
#include "host/pipeline/compress_auto.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "host/core/error.h"
#include "render/gl/gl_renderer.h"

namespace {

using namespace prt;

// A diffuse bake of `points` vertices, order 4 (16 floats), drawn from 40 clusters, each a
// mean plus a 3-dimensional subspace plus small noise: CPCA with enough clusters and 3 vectors
// reaches the noise floor, fewer clusters need more vectors.
BakeFile synthetic_bake(std::size_t points) {
  BakeFile f;
  f.header.kind = TransferKind::Diffuse;
  f.header.vertices = static_cast<std::uint32_t>(points);
  f.header.channels = 1;
  f.header.light_order = 4;
  const int D = 16;
  std::mt19937 rng(7);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> means(40 * D), basis(40 * 3 * D);
  for (float& x : means) x = g(rng);
  for (float& x : basis) x = 0.5f * g(rng);
  f.transfer.resize(points * D);
  for (std::size_t p = 0; p < points; ++p) {
    const std::size_t c = p % 40;
    const float w[3] = {g(rng), g(rng), g(rng)};
    for (int d = 0; d < D; ++d) {
      float x = means[c * D + d] + 1e-3f * g(rng);
      for (int i = 0; i < 3; ++i) x += w[i] * basis[(c * 3 + i) * D + d];
      f.transfer[p * D + d] = x;
    }
  }
  return f;
}

TEST(CompressAuto, MeetsTheTargetWithTheLeastStorageOfTheCandidates) {
  const BakeFile bake = synthetic_bake(5000);
  const double E = 0.02;
  const pipeline::AutoCompression ac = pipeline::plan_auto_compression(bake, E);
  EXPECT_DOUBLE_EQ(ac.target, (E / 2) * (E / 2));
  ASSERT_EQ(ac.tried.size(), 3u);  // 16, 64, 256 (1024 x 16 > 5000 points)
  EXPECT_LE(ac.stats.relative_error, ac.target * (1 + 1e-6));
  const double kept = cpca::storage_floats(ac.model);
  for (const auto& c : ac.tried) {
    std::cout << "[ measure  ] " << c.clusters << " clusters: mean n' " << c.average_pca
              << ", relative squared error " << c.relative_error << ", " << c.storage_floats
              << " floats" << (c.meets ? "" : " (misses)") << "\n";
    if (c.meets) {
      EXPECT_LE(kept, c.storage_floats) << c.clusters;
    }
  }
  EXPECT_LE(ac.model.max_pca, gl::kMaxRendererPca) << "the file must be drawable";
  ASSERT_EQ(ac.choices.size(), 2u);
  EXPECT_EQ(ac.choices[0].option, "--clusters");
  EXPECT_EQ(ac.choices[0].value, std::to_string(ac.model.clusters));
  EXPECT_NE(ac.choices[0].reason.find("meets"), std::string::npos) << ac.choices[0].reason;
  // A tighter target costs more storage.
  const pipeline::AutoCompression tight = pipeline::plan_auto_compression(bake, 0.002);
  EXPECT_LE(tight.stats.relative_error, tight.target * (1 + 1e-6));
  EXPECT_GT(cpca::storage_floats(tight.model), kept);
}

TEST(CompressAuto, ImpossibleInputNamesTheProblem) {
  EXPECT_THROW(pipeline::plan_auto_compression(synthetic_bake(100), 0.0), InputError);
  EXPECT_THROW(pipeline::plan_auto_compression(synthetic_bake(100), 1.5), InputError);
  BakeFile empty;
  empty.header.light_order = 4;
  EXPECT_THROW(pipeline::plan_auto_compression(empty, 0.02), InputError);
  // A mesh smaller than 16 x 16 points still gets one candidate (one cluster).
  const pipeline::AutoCompression tiny = pipeline::plan_auto_compression(synthetic_bake(100), 0.02);
  ASSERT_EQ(tiny.tried.size(), 1u);
  EXPECT_EQ(tiny.tried[0].clusters, 1u);
}

}  // namespace
