// check_orientation on open meshes, where the validation's signed volume says nothing: an
// outward hemisphere cap is not flagged, the same cap turned inward is, and a flat sheet (which
// sees the sky on both sides) is not flagged either way.
#include "host/pipeline/orientation.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "tests/test_mesh.h"

namespace {

using prt::Mesh;

// More than a hemisphere of a sphere, open at the bottom, facing outward, with frames.
Mesh cap() {
  Mesh m = prt::test::sphere_cap(3, -0.2f);
  prt::compute_frames(m);
  return m;
}

TEST(Orientation, AnInwardOpenCapIsFlaggedAndTheOutwardOneIsNot) {
  Mesh m = cap();
  const prt::pipeline::OrientationCheck out = prt::pipeline::check_orientation(m);
  EXPECT_FALSE(out.likely_inward);
  EXPECT_GT(out.front_escapes, 0.9);  // convex: every normal ray escapes
  EXPECT_EQ(prt::pipeline::orientation_warning(out, "cap.obj"), "");
  prt::flip_winding(m);
  const prt::pipeline::OrientationCheck in = prt::pipeline::check_orientation(m);
  EXPECT_TRUE(in.likely_inward);
  EXPECT_NEAR(in.front_escapes, out.back_escapes, 1e-12);  // the two sides swapped
  EXPECT_NEAR(in.back_escapes, out.front_escapes, 1e-12);
  EXPECT_NE(prt::pipeline::orientation_warning(in, "cap.obj").find("cap.obj: the faces may face"),
            std::string::npos);
}

// Float rays cannot resolve a mesh near 1e-30 or 1e30 as it is; the check traces it rescaled by
// a power of two (host/mesh/mesh_scale.h) and finds the same escapes.
TEST(Orientation, ExtremeScalesGiveTheSameVerdict) {
  Mesh m = cap();
  prt::flip_winding(m);
  const prt::pipeline::OrientationCheck ref = prt::pipeline::check_orientation(m);
  ASSERT_TRUE(ref.likely_inward);
  for (int e : {-100, 100}) {
    Mesh scaled = m;
    for (auto& p : scaled.positions) p *= std::ldexp(1.0f, e);
    const prt::pipeline::OrientationCheck c = prt::pipeline::check_orientation(scaled);
    EXPECT_EQ(c.front_escapes, ref.front_escapes) << "scale 2^" << e;
    EXPECT_EQ(c.back_escapes, ref.back_escapes) << "scale 2^" << e;
  }
}

TEST(Orientation, AFlatSheetIsNotFlaggedEitherWay) {
  Mesh sheet;
  sheet.positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  sheet.triangles = {{0, 1, 2}, {0, 2, 3}};
  prt::compute_frames(sheet);
  for (int flip = 0; flip < 2; ++flip) {
    const prt::pipeline::OrientationCheck c = prt::pipeline::check_orientation(sheet);
    EXPECT_FALSE(c.likely_inward) << flip;
    EXPECT_EQ(c.front_escapes, 1.0);
    EXPECT_EQ(c.back_escapes, 1.0);
    prt::flip_winding(sheet);
  }
}

TEST(Orientation, FlipWindingTurnsTheNormals) {
  Mesh m = cap();
  const std::vector<Eigen::Vector3f> before = m.normals;
  prt::flip_winding(m);
  ASSERT_TRUE(m.has_frames());
  for (std::size_t v = 0; v < before.size(); ++v)
    EXPECT_NEAR(before[v].dot(m.normals[v]), -1.0f, 1e-5f) << v;
  EXPECT_EQ(prt::pipeline::check_orientation(Mesh{}).vertices, 0u);
}

}  // namespace
