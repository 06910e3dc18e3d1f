// The bake with a per-vertex albedo (Mesh::albedo; host/bake/bake.h, docs/bake.md): the own
// vertex's albedo stays out of the transfer, so a grey albedo equal to the uniform --albedo gives
// that bake's payload divided by it (bit for bit without bounces, where the maths is one
// multiply); bounces carry the hit vertices' colour (a red wall tints a white floor after one
// bounce and not before); bad combinations are refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "host/bake/bake.h"
#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/io/bake_file.h"
#include "tests/test_shapes.h"
#include "tests/test_support.h"

namespace {

using namespace prt;
using test::floor_and_wall;

const char* kDevice = "pthread";
// a (x + g) against a x + a g in float: a few roundings apart, relative to the largest value.
constexpr float kFoldRounding = 4e-7f;

BakeOptions options(int bounces, TransferKind kind = TransferKind::Diffuse) {
  BakeOptions o;
  o.order = 3;
  o.rays = 128;
  o.bounces = bounces;
  o.device = kDevice;
  o.kind = kind;
  if (kind != TransferKind::Diffuse) o.material = parse_material("phong:8", {1, 1, 1});
  o.material.albedo = {1, 1, 1};
  return o;
}

TEST(BakeAlbedo, GreyVertexAlbedoIsTheUniformBakeWithoutItsOwnAlbedo) {
  const float a = 0.6f;
  const Mesh plain = floor_and_wall(4);
  Mesh grey = plain;
  grey.albedo.assign(grey.positions.size(), Eigen::Vector3f::Constant(a));
  for (const TransferKind kind : {TransferKind::Diffuse, TransferKind::Exit}) {
    for (const int bounces : {0, 2}) {
      BakeOptions o = options(bounces, kind);
      const BakeFile per_vertex = bake(grey, o);
      o.material.albedo.setConstant(a);
      const BakeFile uniform = bake(plain, o);
      SCOPED_TRACE(std::string(to_string(kind)) + ", bounces " + std::to_string(bounces));
      EXPECT_TRUE(per_vertex.header.albedo);
      EXPECT_FALSE(uniform.header.albedo);
      EXPECT_EQ(per_vertex.mesh.albedo, grey.albedo);
      ASSERT_EQ(per_vertex.header.channels, 1u);
      ASSERT_EQ(per_vertex.transfer.size(), uniform.transfer.size());
      std::size_t differ = 0;
      float largest = 0;  // matrix entries cancel: their rounding follows the largest terms
      for (float x : uniform.transfer) largest = std::max(largest, std::abs(x));
      for (std::size_t i = 0; i < uniform.transfer.size(); ++i) {
        const float folded = a * per_vertex.transfer[i];
        if (bounces == 0)
          differ += folded != uniform.transfer[i];
        else
          EXPECT_NEAR(folded, uniform.transfer[i], kFoldRounding * largest) << i;
      }
      EXPECT_EQ(differ, 0u) << "of " << uniform.transfer.size();
    }
  }
}

TEST(BakeAlbedo, UnitVertexAlbedoGivesTheUnitBakeBitForBit) {
  const Mesh plain = floor_and_wall(3);
  Mesh white = plain;
  white.albedo.assign(white.positions.size(), Eigen::Vector3f::Ones());
  const BakeFile a = bake(white, options(2)), b = bake(plain, options(2));
  EXPECT_EQ(a.transfer, b.transfer);
}

TEST(BakeAlbedo, RedWallTintsTheWhiteFloorAfterOneBounceAndNotBefore) {
  const int n = 6;
  Mesh scene = floor_and_wall(n);
  const std::size_t floor_vertices = static_cast<std::size_t>((n + 1) * (n + 1));
  scene.albedo.assign(scene.positions.size(), Eigen::Vector3f::Constant(0.9f));
  for (std::size_t v = floor_vertices; v < scene.positions.size(); ++v)
    scene.albedo[v] = Eigen::Vector3f(0.9f, 0.1f, 0.1f);
  const std::size_t cols = sh::num_coeffs(3);

  // No bounce: one channel, and the floor's radiance is its own (white) albedo times it.
  const BakeFile direct = bake(scene, options(0));
  ASSERT_EQ(direct.header.channels, 1u);

  const BakeFile bounced = bake(scene, options(1));
  ASSERT_EQ(bounced.header.channels, 3u);
  std::size_t tinted = 0, near_wall = 0;
  for (std::size_t v = 0; v < floor_vertices; ++v) {
    const float* t = bounced.transfer.data() + v * 3 * cols;
    const float red = t[0], green = t[cols], blue = t[2 * cols];
    EXPECT_GE(red, green) << v;
    EXPECT_EQ(green, blue) << v;  // the wall's green and blue are equal, the floor white
    // Where the wall fills much of the sky: x below 0.5.
    if (scene.positions[v].x() < 0.5f) {
      ++near_wall;
      // The bounce adds 0.9 x (the wall's share) to red and 0.1 x to green: red leads by far.
      tinted += red > 1.05f * green;
    }
    // The direct term is in every channel alike: the bounce alone makes the difference.
    EXPECT_GE(green, direct.transfer[v * cols]) << v;
  }
  EXPECT_EQ(tinted, near_wall);
  EXPECT_GT(near_wall, 0u);
}

TEST(BakeAlbedo, BadCombinationsAreRefused) {
  Mesh scene = floor_and_wall(2);
  scene.albedo.assign(scene.positions.size(), Eigen::Vector3f::Constant(0.5f));
  BakeOptions o = options(1);
  o.material.albedo.setConstant(0.8f);
  test::expect_input_error([&] { bake(scene, o); }, "albedo", "per-vertex albedo");
  o.material.albedo.setOnes();
  Mesh short_albedo = scene;
  short_albedo.albedo.pop_back();
  test::expect_input_error([&] { bake(short_albedo, o); }, "mesh", "entries for");
  Mesh bright = scene;
  bright.albedo[3].x() = 1.5f;
  test::expect_input_error([&] { bake(bright, o); }, "mesh", "vertex 3");
  o.material = parse_material("subsurface:skin", {1, 1, 1}, 1.0);
  test::expect_input_error([&] { bake(scene, o); }, "material", "subsurface");
}

}  // namespace
