// Validation of polygon soups (no files: host/mesh/mesh_io.cpp's file-level checks are in
// mesh_io_test.cpp). Each issue code has a case that produces it with a known count, and a
// clean counterpart that must not.
#include "host/mesh/mesh_validate.h"

#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace prt {
namespace {

using V = Eigen::Vector3f;

// A regular-ish tetrahedron, counter-clockwise seen from outside: volume 1/6.
PolygonSoup tetrahedron() {
  PolygonSoup s;
  s.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), V(0, 0, 1)};
  s.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return s;
}

// Appends a copy of `part` with its indices shifted past `s`'s vertices and positions moved.
void append(PolygonSoup& s, const PolygonSoup& part, const V& offset) {
  const auto base = static_cast<std::int64_t>(s.positions.size());
  for (const V& p : part.positions) s.positions.push_back(p + offset);
  for (auto f : part.faces) {
    for (auto& v : f) v += base;
    s.faces.push_back(f);
  }
}

void flip(PolygonSoup& s) {
  for (auto& f : s.faces) std::reverse(f.begin(), f.end());
}

std::size_t count_of(const ValidationReport& r, const char* code) {
  const ValidationIssue* issue = r.find(code);
  return issue ? issue->count : 0;
}

TEST(MeshValidate, CleanTetrahedronHasNoIssues) {
  const ValidationReport r = validate(tetrahedron());
  EXPECT_TRUE(r.issues.empty()) << r.summary();
  EXPECT_EQ(r.vertices, 4u);
  EXPECT_EQ(r.faces, 4u);
  EXPECT_EQ(r.triangles, 4u);
  EXPECT_EQ(r.edges, 6u);
  EXPECT_EQ(r.components, 1u);
  EXPECT_EQ(r.closed_components, 1u);
  EXPECT_TRUE(r.closed);
  EXPECT_NEAR(r.signed_volume, 1.0 / 6.0, 1e-12);
  EXPECT_FALSE(r.has_fatal());
  EXPECT_FALSE(r.has_warnings());
}

TEST(MeshValidate, EmptySoupIsFatal) {
  const ValidationReport none = validate(PolygonSoup{});
  EXPECT_TRUE(none.has_fatal());
  EXPECT_TRUE(none.has("empty"));
  EXPECT_NE(none.fatal_message().find("no vertices"), std::string::npos);

  PolygonSoup points;
  points.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0)};
  const ValidationReport no_faces = validate(points);
  EXPECT_TRUE(no_faces.has("empty"));
  EXPECT_EQ(no_faces.vertices, 3u);
  EXPECT_NE(no_faces.fatal_message().find("no faces"), std::string::npos);
}

TEST(MeshValidate, NonFiniteCoordinatesAreFatalWithCount) {
  PolygonSoup s = tetrahedron();
  s.positions[1].x() = std::numeric_limits<float>::quiet_NaN();
  s.positions[3].z() = -std::numeric_limits<float>::infinity();
  const ValidationReport r = validate(s);
  EXPECT_TRUE(r.has_fatal());
  EXPECT_EQ(count_of(r, "non-finite-coordinate"), 2u);
  EXPECT_EQ(r.non_finite_vertices, 2u);
  EXPECT_NE(r.fatal_message().find("vertex 1"), std::string::npos) << r.fatal_message();
  // Faces touching a NaN vertex are not misreported as degenerate.
  EXPECT_EQ(r.degenerate_faces, 0u);
}

TEST(MeshValidate, OutOfRangeIndicesAreFatalWithCount) {
  PolygonSoup s = tetrahedron();
  s.faces.push_back({0, 1, 4});   // one past the end
  s.faces.push_back({-1, 0, 1});  // negative
  s.faces.push_back({0, 1, 2});
  const ValidationReport r = validate(s);
  EXPECT_TRUE(r.has_fatal());
  EXPECT_EQ(count_of(r, "index-out-of-range"), 2u);
  EXPECT_NE(r.fatal_message().find("face 4"), std::string::npos) << r.fatal_message();
  EXPECT_NE(r.fatal_message().find("index 4"), std::string::npos) << r.fatal_message();
}

TEST(MeshValidate, DegenerateFacesAreCountedAndDropped) {
  PolygonSoup s = tetrahedron();
  s.positions.push_back(V(0.5f, 0, 0));  // 4: on the edge 0-1
  s.faces.push_back({0, 0, 1});          // repeated index
  s.faces.push_back({0, 1});             // fewer than 3 vertices
  s.faces.push_back({0, 4, 1});          // zero area
  s.faces.push_back({});                 // what a reader-dropped face becomes
  const ValidationReport r = validate(s);
  EXPECT_FALSE(r.has_fatal()) << r.summary();
  EXPECT_EQ(count_of(r, "degenerate-face"), 4u);
  // The dropped faces do not disturb the topology of the rest.
  EXPECT_TRUE(r.closed);
  EXPECT_EQ(r.boundary_edges, 0u);
  // Vertex 4 was used only by a degenerate face.
  EXPECT_EQ(count_of(r, "unreferenced-vertex"), 1u);

  const Mesh m = build_mesh(s);
  EXPECT_EQ(m.triangles.size(), 4u);
  EXPECT_EQ(m.positions.size(), 4u);
}

TEST(MeshValidate, ThinButRealTriangleIsNotDegenerate) {
  PolygonSoup s;
  // Height 1e-4 over a unit base: a sliver, but its normal is well defined in float.
  s.positions = {V(0, 0, 0), V(1, 0, 0), V(0.5f, 1e-4f, 0)};
  s.faces = {{0, 1, 2}};
  const ValidationReport r = validate(s);
  EXPECT_FALSE(r.has("degenerate-face")) << r.summary();
  EXPECT_EQ(r.triangles, 1u);
}

TEST(MeshValidate, AllFacesDegenerateIsFatal) {
  PolygonSoup s;
  s.positions = {V(0, 0, 0), V(1, 0, 0), V(2, 0, 0)};
  s.faces = {{0, 1, 2}, {0, 0, 1}};
  const ValidationReport r = validate(s);
  EXPECT_TRUE(r.has("no-valid-face"));
  EXPECT_TRUE(r.has_fatal());
  EXPECT_THROW(build_mesh(s), InternalError);
}

TEST(MeshValidate, BoundaryEdgesOfAnOpenMesh) {
  PolygonSoup s = tetrahedron();
  s.faces.pop_back();  // open the tetrahedron: the removed face's 3 edges become boundary
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "boundary-edge"), 3u);
  EXPECT_EQ(r.boundary_edges, 3u);
  EXPECT_FALSE(r.closed);
  EXPECT_EQ(r.closed_components, 0u);
  EXPECT_FALSE(r.has("inward-facing"));  // no volume for an open surface
  EXPECT_FALSE(r.has_fatal());
}

TEST(MeshValidate, EdgeSharedByThreeFacesIsNonManifold) {
  PolygonSoup s;
  s.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), V(0, -1, 0), V(0, 0, 1)};
  s.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};  // edge 0-1 three times
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "non-manifold-edge"), 1u);
  EXPECT_EQ(r.non_manifold_edges, 1u);
  EXPECT_FALSE(r.closed);
  // Non-manifold faces are kept, not dropped.
  EXPECT_EQ(build_mesh(s).triangles.size(), 3u);
}

TEST(MeshValidate, NeighboursWithOppositeOrientationAreInconsistent) {
  PolygonSoup s;
  s.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), V(1, 1, 0)};
  s.faces = {{0, 1, 2}, {1, 2, 3}};  // both traverse 1 -> 2
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "inconsistent-orientation"), 1u);
  EXPECT_EQ(r.inconsistent_edges, 1u);
  EXPECT_FALSE(r.has("non-manifold-edge"));  // reported once, under the specific code
  EXPECT_EQ(count_of(r, "boundary-edge"), 4u);

  PolygonSoup ok = s;
  ok.faces[1] = {2, 1, 3};
  EXPECT_FALSE(validate(ok).has("inconsistent-orientation"));
}

TEST(MeshValidate, FlippedClosedMeshFacesInward) {
  PolygonSoup s = tetrahedron();
  flip(s);
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "inward-facing"), 1u);
  EXPECT_NEAR(r.signed_volume, -1.0 / 6.0, 1e-12);
  EXPECT_FALSE(r.has("inconsistent-orientation"));
  EXPECT_FALSE(r.has_fatal());
}

TEST(MeshValidate, InwardComponentIsFoundBesideAnOutwardOne) {
  // Volume is judged per component: a flipped small part is not hidden by a large outward one.
  PolygonSoup s;
  PolygonSoup big = tetrahedron();
  for (V& p : big.positions) p *= 10.0f;
  append(s, big, V(0, 0, 0));
  PolygonSoup small = tetrahedron();
  flip(small);
  append(s, small, V(20, 0, 0));
  const ValidationReport r = validate(s);
  EXPECT_EQ(r.components, 2u);
  EXPECT_EQ(r.closed_components, 2u);
  EXPECT_EQ(count_of(r, "inward-facing"), 1u);
  EXPECT_NEAR(r.signed_volume, 1000.0 / 6.0 - 1.0 / 6.0, 1e-9);
}

TEST(MeshValidate, InconsistentClosedComponentGetsNoVolumeVerdict) {
  PolygonSoup s = tetrahedron();
  std::reverse(s.faces[0].begin(), s.faces[0].end());
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "inconsistent-orientation"), 3u);
  EXPECT_FALSE(r.has("inward-facing"));
  EXPECT_EQ(r.signed_volume, 0.0);
}

TEST(MeshValidate, BowtieVertexIsNonManifold) {
  PolygonSoup s;
  append(s, tetrahedron(), V(0, 0, 0));
  append(s, tetrahedron(), V(0, 0, -1));  // its apex, vertex 7, lands on (0, 0, 0)...
  // ...weld it to the first tetrahedron's vertex 0 so that the two touch at one vertex.
  for (auto& f : s.faces)
    for (auto& v : f)
      if (v == 7) v = 0;
  s.positions.pop_back();  // vertex 7 was the last
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "non-manifold-vertex"), 1u) << r.summary();
  EXPECT_EQ(r.components, 1u);
  EXPECT_TRUE(r.closed);
  EXPECT_FALSE(r.has("non-manifold-edge"));
}

TEST(MeshValidate, ComponentsAndCoincidentVertices) {
  PolygonSoup s;
  append(s, tetrahedron(), V(0, 0, 0));
  append(s, tetrahedron(), V(1, 0, 0));  // its vertex 0 sits on the first's vertex 1
  const ValidationReport r = validate(s);
  EXPECT_EQ(r.components, 2u);  // a shared position is not a shared vertex
  EXPECT_EQ(count_of(r, "coincident-vertices"), 1u) << r.summary();
  EXPECT_TRUE(r.closed);
}

TEST(MeshValidate, UnreferencedVerticesAreDroppedKeepingOrder) {
  PolygonSoup s = tetrahedron();
  s.positions.insert(s.positions.begin(), V(9, 9, 9));  // unused vertex 0
  for (auto& f : s.faces)
    for (auto& v : f) ++v;
  const ValidationReport r = validate(s);
  EXPECT_EQ(count_of(r, "unreferenced-vertex"), 1u);
  const Mesh m = build_mesh(s);
  ASSERT_EQ(m.positions.size(), 4u);
  EXPECT_EQ(m.positions[0], V(0, 0, 0));
  EXPECT_EQ(m.positions[3], V(0, 0, 1));
  EXPECT_EQ(m.triangles[0], (std::array<std::uint32_t, 3>{0, 2, 1}));
}

TEST(MeshValidate, PolygonsAreTriangulatedAlongTheBetterDiagonal) {
  PolygonSoup s;
  // A quad whose corner 1 is almost on the line 0-2: the fan from 0 would make a sliver
  // (0, 1, 2); the split along 1-3 does not.
  s.positions = {V(0, 0, 0), V(1, 1e-3f, 0), V(2, 0, 0), V(1, 1, 0)};
  s.faces = {{0, 1, 2, 3}};
  const ValidationReport r = validate(s);
  EXPECT_EQ(r.polygons, 1u);
  EXPECT_EQ(r.triangles, 2u);
  const Mesh m = build_mesh(s);
  ASSERT_EQ(m.triangles.size(), 2u);
  for (const auto& t : m.triangles) {
    const V n =
        (m.positions[t[1]] - m.positions[t[0]]).cross(m.positions[t[2]] - m.positions[t[0]]);
    EXPECT_GT(n.z(), 0.5f);  // both counter-clockwise from +z, neither a sliver
  }
  // Pentagon: 3 triangles, total area preserved.
  PolygonSoup p;
  p.positions = {V(0, 0, 0), V(2, 0, 0), V(3, 1, 0), V(1, 2, 0), V(-1, 1, 0)};
  p.faces = {{0, 1, 2, 3, 4}};
  const Mesh pm = build_mesh(p);
  ASSERT_EQ(pm.triangles.size(), 3u);
  double area = 0;
  for (const auto& t : pm.triangles)
    area += 0.5 * (pm.positions[t[1]] - pm.positions[t[0]])
                      .cross(pm.positions[t[2]] - pm.positions[t[0]])
                      .z();
  EXPECT_NEAR(area, 5.0, 1e-6);  // shoelace area of the pentagon
}

TEST(MeshValidate, FatalIssuesComeFirstAndSummaryListsAll) {
  PolygonSoup s = tetrahedron();
  s.faces.pop_back();            // warning: boundary
  s.faces.push_back({0, 1, 9});  // fatal: out of range
  const ValidationReport r = validate(s);
  ASSERT_GE(r.issues.size(), 2u);
  EXPECT_EQ(r.issues.front().severity, Severity::Fatal);
  EXPECT_EQ(r.issues.front().code, "index-out-of-range");
  const std::string text = r.summary();
  EXPECT_NE(text.find("error:"), std::string::npos);
  EXPECT_NE(text.find("warning:"), std::string::npos);
  EXPECT_NE(text.find("[boundary-edge]"), std::string::npos);
}

TEST(MeshValidate, MeshOverloadAgreesWithSoup) {
  const Mesh sphere = make_sphere(2);
  const ValidationReport r = validate(sphere);
  EXPECT_TRUE(r.issues.empty()) << r.summary();
  EXPECT_EQ(r.vertices, sphere.positions.size());
  EXPECT_EQ(r.triangles, sphere.triangles.size());
  EXPECT_TRUE(r.closed);
  EXPECT_GT(r.signed_volume, 0.0);
}

}  // namespace
}  // namespace prt
