// check_orientation on open meshes, where the validation's signed volume says nothing: an
// outward hemisphere cap is not flagged, the same cap turned inward is, and a flat sheet (which
// sees the sky on both sides) is not flagged either way.
#include "host/pipeline/orientation.h"

#include <gtest/gtest.h>

#include <array>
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
