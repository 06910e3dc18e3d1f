// A random but valid prt::BakeFile for the tests that need one (tests/io/bake_file_test.cpp,
// tests/io/cpca_file_test.cpp, tests/render/cpu/shading_test.cpp, tests/render/gl/gl_renderer_test.cpp): random
// positions, random right-handed orthonormal frames, triangles and transfer, with the header
// fields each test wants. Header-only; kept apart from tests/test_support.h so that file stays
// free of format types.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <random>
#include <string>

#include "host/io/bake_file.h"

namespace prt::test {

// What random_bake builds. The material follows the kind (lambert for diffuse, phong:32
// otherwise) and the projection is always "ls".
struct RandomBake {
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t channels = 1, light_order = 3, exit_order = 0, vertices = 7, triangles = 5;
  float range = 2.0f;            // positions and transfer uniform in [-range, range]
  bool random_triangles = true;  // random indices; otherwise (t, t+1, t+2) mod vertices
  std::uint32_t rays = 4096, bounces = 2;
  bool shadows = true;
  std::uint64_t seed = 0;  // the header's seed field (not the generator's)
  std::string options_json = "{}";
};

// The bake described by `r`, its random values drawn from std::mt19937(seed): per vertex the
// position then the frame (a normalised Gaussian quaternion), then the triangles (when random),
// then the transfer.
inline BakeFile random_bake(const RandomBake& r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-r.range, r.range);
  std::normal_distribution<float> g;
  BakeFile f;
  BakeHeader& h = f.header;
  h.kind = r.kind;
  h.vertices = r.vertices;
  h.triangles = r.triangles;
  h.channels = r.channels;
  h.light_order = r.light_order;
  h.exit_order = r.exit_order;
  h.rays = r.rays;
  h.bounces = r.bounces;
  h.shadows = r.shadows;
  h.seed = r.seed;
  h.material = r.kind == TransferKind::Diffuse ? "lambert" : "phong:32";
  h.projection = "ls";
  h.options_json = r.options_json;
  for (std::uint32_t v = 0; v < r.vertices; ++v) {
    f.mesh.positions.emplace_back(u(rng), u(rng), u(rng));
    const Eigen::Quaternionf q = Eigen::Quaternionf(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Eigen::Matrix3f m = q.toRotationMatrix();
    f.mesh.tangents.push_back(m.col(0));
    f.mesh.bitangents.push_back(m.col(1));
    f.mesh.normals.push_back(m.col(2));
  }
  std::uniform_int_distribution<std::uint32_t> index(0, r.vertices ? r.vertices - 1 : 0);
  for (std::uint32_t t = 0; t < r.triangles; ++t) {
    if (r.random_triangles)
      f.mesh.triangles.push_back({index(rng), index(rng), index(rng)});
    else
      f.mesh.triangles.push_back({t % r.vertices, (t + 1) % r.vertices, (t + 2) % r.vertices});
  }
  h.mesh_checksum = mesh_checksum(f.mesh);
  f.transfer.resize(std::size_t{r.vertices} * r.channels * h.rows() * h.cols());
  for (float& x : f.transfer) x = u(rng);
  return f;
}

}  // namespace prt::test
