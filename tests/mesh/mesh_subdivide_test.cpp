// Uniform subdivision through OpenMesh (host/mesh/mesh_subdivide.h).
#include "host/mesh/mesh_subdivide.h"

#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"
#include "host/mesh/mesh_validate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace prt {
namespace {

using V = Eigen::Vector3f;
constexpr SubdivisionScheme kSchemes[] = {SubdivisionScheme::Loop, SubdivisionScheme::Butterfly};

std::size_t edge_count(const Mesh& m) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> e;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) e.insert(std::minmax(t[k], t[(k + 1) % 3]));
  return e.size();
}

long euler_characteristic(const Mesh& m) {
  return static_cast<long>(m.positions.size()) - static_cast<long>(edge_count(m)) +
         static_cast<long>(m.triangles.size());
}

// A sphere with `holes` separate triangles removed (like the bunny's base): open, genus 0,
// Euler characteristic 2 - holes.
Mesh holed_sphere(int holes) {
  Mesh m = make_sphere(2);
  // Triangles far apart on the icosphere (the 20 base faces' first children are spread out).
  for (int h = 0; h < holes; ++h) m.triangles.erase(m.triangles.begin() + 16 * 5 * h);
  return m;
}

TEST(MeshSubdivide, PreservesEulerCharacteristicAndReachesTarget) {
  struct Case {
    const char* name;
    Mesh mesh;
    long chi;
  };
  const Case cases[] = {{"sphere", make_sphere(1), 2},
                        {"torus", make_torus(1.0f, 0.4f, 12, 8), 0},
                        {"box", make_box(V(1, 1, 1), 2), 2},
                        {"holed sphere", holed_sphere(3), -1}};
  for (const Case& c : cases) {
    ASSERT_EQ(euler_characteristic(c.mesh), c.chi) << c.name;
    for (SubdivisionScheme scheme : kSchemes) {
      SCOPED_TRACE(std::string(c.name) + " " + to_string(scheme));
      const std::size_t target = 20 * c.mesh.positions.size();
      SubdivisionStats stats;
      const Mesh out = subdivide_to(c.mesh, target, scheme, &stats);
      EXPECT_GE(out.positions.size(), target);
      EXPECT_EQ(stats.vertices_after, out.positions.size());
      EXPECT_EQ(stats.vertices_before, c.mesh.positions.size());
      EXPECT_EQ(out.triangles.size(), c.mesh.triangles.size() << (2 * stats.steps));
      EXPECT_EQ(stats.detached_faces, 0u);
      EXPECT_EQ(euler_characteristic(out), c.chi);
      // Fewest steps: one step less falls short.
      ASSERT_GE(stats.steps, 1u);
      EXPECT_LT(subdivide(c.mesh, stats.steps - 1, scheme).positions.size(), target);
      // Still a clean mesh: same orientation, no new problems.
      const ValidationReport before = validate(c.mesh), after = validate(out);
      EXPECT_EQ(after.closed, before.closed);
      EXPECT_EQ(after.components, before.components);
      EXPECT_FALSE(after.has("inconsistent-orientation"));
      EXPECT_FALSE(after.has("non-manifold-edge"));
      EXPECT_FALSE(after.has("degenerate-face"));
      EXPECT_FALSE(after.has("inward-facing"));
      if (before.closed) {
        EXPECT_GT(after.signed_volume, 0.0);
      }
    }
  }
}

TEST(MeshSubdivide, BoundaryEdgesDoubleEachStep) {
  const Mesh plane = make_plane_occluder();  // two open squares: 160 boundary edges
  for (SubdivisionScheme scheme : kSchemes) {
    SCOPED_TRACE(to_string(scheme));
    const Mesh out = subdivide(plane, 2, scheme);
    const ValidationReport r = validate(out);
    EXPECT_EQ(r.boundary_edges, 4 * validate(plane).boundary_edges);
    EXPECT_EQ(r.issues.size(), 1u) << r.summary();  // still only "boundary-edge"
    EXPECT_EQ(euler_characteristic(out), euler_characteristic(plane));
    // The ground and the occluder stay flat.
    for (const V& p : out.positions) EXPECT_TRUE(p.z() == 0.0f || std::abs(p.z() - 1.0f) < 1e-6f);
  }
}

TEST(MeshSubdivide, ZeroStepsWhenAlreadyLargeEnough) {
  const Mesh sphere = make_sphere(2);
  for (SubdivisionScheme scheme : kSchemes) {
    SubdivisionStats stats;
    const Mesh out = subdivide_to(sphere, sphere.positions.size(), scheme, &stats);
    EXPECT_EQ(stats.steps, 0u);
    EXPECT_EQ(out.positions, sphere.positions);
    EXPECT_EQ(out.triangles, sphere.triangles);
    // One more vertex than there is needs one step: V + E = 162 + 480.
    subdivide_to(sphere, sphere.positions.size() + 1, scheme, &stats);
    EXPECT_EQ(stats.steps, 1u);
    EXPECT_EQ(stats.vertices_after, 162u + 480u);
  }
}

TEST(MeshSubdivide, ButterflyInterpolatesLoopSmooths) {
  const Mesh sphere = make_sphere(1);
  const Mesh b = subdivide(sphere, 2, SubdivisionScheme::Butterfly);
  const Mesh l = subdivide(sphere, 2, SubdivisionScheme::Loop);
  // Original vertices keep their indices; butterfly keeps them in place, Loop pulls them in
  // (Loop's limit surface lies inside the convex control mesh).
  for (std::size_t v = 0; v < sphere.positions.size(); ++v) {
    EXPECT_EQ(b.positions[v], sphere.positions[v]);
    EXPECT_LT(l.positions[v].norm(), 0.999f);
  }
  // New butterfly vertices bulge out towards the sphere, past the flat midpoints (radius
  // cos(edge/2) ~ 0.97 for the 42-vertex icosphere).
  double mean_new = 0;
  for (std::size_t v = sphere.positions.size(); v < b.positions.size(); ++v)
    mean_new += b.positions[v].norm();
  mean_new /= static_cast<double>(b.positions.size() - sphere.positions.size());
  EXPECT_GT(mean_new, 0.98);
}

TEST(MeshSubdivide, NonManifoldFacesAreDetachedNotLost) {
  Mesh m;
  m.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), V(0, -1, 0), V(0, 0, 1)};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};  // edge 0-1 three times
  for (SubdivisionScheme scheme : kSchemes) {
    SubdivisionStats stats;
    ::testing::internal::CaptureStderr();
    const Mesh out = subdivide(m, 1, scheme, &stats);
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");  // OpenMesh's complaint captured
    EXPECT_EQ(stats.detached_faces, 1u);
    EXPECT_EQ(out.triangles.size(), 12u);
    // The fin was subdivided on its own: a second component with copies of vertices 0 and 1
    // (vertex 4, used by the fin only, needed no copy). Butterfly leaves the copies where the
    // originals are; Loop moves each by its own boundary rule, which is the crack the header
    // warns about.
    const ValidationReport r = validate(out);
    EXPECT_EQ(r.components, 2u);
    // 5 vertices + 2 copies, then one new vertex per edge: 7 edges, 0-1 on both sides.
    EXPECT_EQ(out.positions.size(), 5u + 2u + 8u);
    EXPECT_FALSE(r.has("unreferenced-vertex"));
    EXPECT_FALSE(r.has("degenerate-face"));
    const std::size_t coincident =
        r.has("coincident-vertices") ? r.find("coincident-vertices")->count : 0;
    EXPECT_EQ(coincident, scheme == SubdivisionScheme::Butterfly ? 2u : 0u) << r.summary();
  }
}

TEST(MeshSubdivide, HighValenceAndDegenerateStencils) {
  // A flat fan of 64 triangles: its centre has valence 64, beyond Loop's precomputed weights.
  Mesh fan;
  fan.positions.push_back(V(0, 0, 0));
  constexpr int kSpokes = 64;
  for (int i = 0; i < kSpokes; ++i) {
    const float a = 2.0f * 3.14159265f * static_cast<float>(i) / kSpokes;
    fan.positions.push_back(V(std::cos(a), std::sin(a), 0));
  }
  for (std::uint32_t i = 0; i < kSpokes; ++i)
    fan.triangles.push_back({0, 1 + i, 1 + (i + 1) % kSpokes});
  for (SubdivisionScheme scheme : kSchemes) {
    const Mesh out = subdivide(fan, 1, scheme);
    for (const V& p : out.positions) {
      EXPECT_TRUE(std::isfinite(p.norm()));
      EXPECT_EQ(p.z(), 0.0f);
    }
    EXPECT_LT(out.positions[0].norm(), 1e-6f);  // the symmetric centre stays put
  }

  // A "pillow": two triangles glued along all three edges; every vertex is interior with 2
  // neighbours. Loop copes; the butterfly stencils do not exist, which is an InputError.
  Mesh pillow;
  pillow.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0)};
  pillow.triangles = {{0, 1, 2}, {0, 2, 1}};
  EXPECT_EQ(subdivide(pillow, 1, SubdivisionScheme::Loop).triangles.size(), 8u);
  EXPECT_THROW(subdivide(pillow, 1, SubdivisionScheme::Butterfly), InputError);
}

TEST(MeshSubdivide, IsolatedVerticesStayPut) {
  Mesh m = make_sphere(0);
  m.positions.push_back(V(5, 5, 5));  // used by no triangle
  for (SubdivisionScheme scheme : kSchemes) {
    const Mesh out = subdivide(m, 1, scheme);
    EXPECT_EQ(out.positions[12], V(5, 5, 5));
  }
}

TEST(MeshSubdivide, RefusesImpossibleRequests) {
  const Mesh sphere = make_sphere(1);
  EXPECT_THROW(subdivide_to(sphere, kMaxSubdividedVertices + 1, SubdivisionScheme::Loop),
               InputError);
  EXPECT_THROW(subdivide(sphere, 40, SubdivisionScheme::Loop), InputError);
  Mesh points;
  points.positions = {V(0, 0, 0)};
  EXPECT_THROW(subdivide_to(points, 10, SubdivisionScheme::Loop), InputError);
  EXPECT_EQ(subdivide_to(points, 1, SubdivisionScheme::Loop).positions.size(), 1u);
  Mesh bad = sphere;
  bad.triangles[0][0] = 999;
  EXPECT_THROW(subdivide(bad, 1, SubdivisionScheme::Loop), InternalError);
}

TEST(MeshSubdivide, SchemeNames) {
  EXPECT_EQ(parse_subdivision_scheme("loop"), SubdivisionScheme::Loop);
  EXPECT_EQ(parse_subdivision_scheme("butterfly"), SubdivisionScheme::Butterfly);
  try {
    parse_subdivision_scheme("catmull-clark");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'loop' or 'butterfly'"), std::string::npos);
  }
  EXPECT_STREQ(to_string(SubdivisionScheme::Butterfly), "butterfly");
}

}  // namespace
}  // namespace prt
