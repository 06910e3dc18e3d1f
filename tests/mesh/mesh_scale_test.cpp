// range_exponent and RangeScaledMesh: meshes inside [2^-20, 2^20] are left as they are (no copy),
// others are scaled by a power of two into [0.5, 1), exactly, frames unchanged.
#include "host/mesh/mesh_scale.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"

namespace {

using prt::Mesh;

Mesh scaled(const Mesh& m, float s) {
  Mesh out = m;
  for (auto& p : out.positions) p *= s;
  return out;
}

float largest(const Mesh& m) {
  float x = 0;
  for (const auto& p : m.positions) x = std::max(x, p.cwiseAbs().maxCoeff());
  return x;
}

TEST(MeshScale, MeshesInsideTheRangeAreLeftAsTheyAre) {
  Mesh sphere = prt::make_sphere(2);
  prt::compute_frames(sphere);
  for (float s : {1.0f, 1e-6f, 1e6f, std::ldexp(1.0f, -prt::kFloatRangeExponent),
                  std::ldexp(1.0f, prt::kFloatRangeExponent)}) {
    const Mesh m = scaled(sphere, s);
    EXPECT_EQ(prt::range_exponent(m), 0) << s;
    const prt::RangeScaledMesh r(m);
    EXPECT_EQ(&r.mesh(), &m) << "no copy at scale " << s;
  }
  EXPECT_EQ(prt::range_exponent(Mesh{}), 0);
  Mesh origin;
  origin.positions = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  EXPECT_EQ(prt::range_exponent(origin), 0);
}

TEST(MeshScale, MeshesOutsideAreScaledExactlyIntoHalfToOne) {
  Mesh sphere = prt::make_sphere(2);
  prt::compute_frames(sphere);
  for (float s : {1e-30f, 1e-15f, 1e-7f, 1e7f, 1e19f, 1e30f, 3e38f, 1e-38f}) {
    const Mesh m = scaled(sphere, s);
    const int k = prt::range_exponent(m);
    ASSERT_NE(k, 0) << s;
    const prt::RangeScaledMesh r(m);
    ASSERT_EQ(r.exponent(), k);
    ASSERT_NE(&r.mesh(), &m);
    const float top = largest(r.mesh());
    EXPECT_GE(top, 0.5f) << s;
    EXPECT_LT(top, 1.0f) << s;
    for (std::size_t v = 0; v < m.positions.size(); ++v)
      for (int i = 0; i < 3; ++i)  // exact: scaling back gives the input
        ASSERT_EQ(std::ldexp(r.mesh().positions[v][i], -k), m.positions[v][i]) << s;
    EXPECT_EQ(r.mesh().triangles, m.triangles);
    EXPECT_EQ(r.mesh().normals, m.normals);
    EXPECT_EQ(r.mesh().tangents, m.tangents);
    EXPECT_EQ(r.mesh().bitangents, m.bitangents);
  }
}

TEST(MeshScale, NonFiniteCoordinatesAreABug) {
  Mesh m = prt::make_sphere(1);
  m.positions[3].y() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(prt::range_exponent(m), prt::InternalError);
}

}  // namespace
