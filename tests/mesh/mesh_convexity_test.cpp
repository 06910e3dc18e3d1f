// Tests of host/mesh/mesh_convexity.h: convex generated meshes are proven shadow-free at any scale
// and position and with split seams; every way of failing a condition is caught and named
// (a dent, a second part, a torus, an open mesh, an inside-out sphere, a normal outside its
// cone, a stray vertex, degenerate and non-manifold triangles); and the proof agrees with
// brute force (max over all vertices of n_v . (p_u - p_v)) on meshes small enough for it.
#include "host/mesh/mesh_convexity.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <chrono>
#include <ctime>
#include <cmath>
#include <iostream>
#include <string>

#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "tests/test_shapes.h"

namespace prt {
namespace {

using V = Eigen::Vector3f;

Mesh framed(Mesh m) {
  compute_frames(m);
  return m;
}

// Brute force of the property itself: the largest height of any vertex above any vertex's
// tangent plane, relative to the bounding-box diagonal. O(V^2).
double worst_height_above_tangent_planes(const Mesh& m) {
  Eigen::Vector3d lo = m.positions[0].cast<double>(), hi = lo;
  for (const V& p : m.positions) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  double worst = -1e300;
  for (std::size_t v = 0; v < m.positions.size(); ++v)
    for (const V& q : m.positions)
      worst = std::max(worst, m.normals[v].cast<double>().dot((q - m.positions[v]).cast<double>()));
  return worst / (hi - lo).norm();
}

void expect_failure(const Mesh& m, const std::string& word) {
  const SelfShadowProof r = prove_no_self_shadowing(m);
  EXPECT_FALSE(r.proven) << r.reason;
  EXPECT_NE(r.reason.find(word), std::string::npos) << "reason: " << r.reason;
}

TEST(MeshConvexity, ConvexGeneratedMeshesAreProven) {
  for (const Mesh& m :
       {make_sphere(0), make_sphere(2), make_sphere(5, 3.0f), make_box(V::Ones(), 1),
        make_box(V(1.0f, 0.2f, 3.0f), 8), make_box(V::Ones(), 16)}) {
    const Mesh f = framed(m);
    const SelfShadowProof r = prove_no_self_shadowing(f);
    EXPECT_TRUE(r.proven) << m.positions.size() << " vertices: " << r.reason;
    EXPECT_NE(r.reason.find("convex"), std::string::npos);
    // The property itself, by brute force: nothing above any tangent plane beyond rounding.
    if (m.positions.size() < 3000) {
      EXPECT_LT(worst_height_above_tangent_planes(f), 1e-7);
    }
  }
}

// Scale and position do not matter (the tolerance is relative to the diagonal); a far-away
// mesh is still proven while its flat faces are flat to float rounding.
TEST(MeshConvexity, ProofIsScaleAndTranslationInvariant) {
  for (float s : {1e-3f, 1e3f})
    for (const V& shift : {V(0, 0, 0), V(5, -3, 2)}) {
      for (Mesh m : {make_sphere(3), make_box(V(1.0f, 0.5f, 0.25f), 4)}) {
        for (V& p : m.positions) p = s * (p + shift);
        const SelfShadowProof r = prove_no_self_shadowing(framed(m));
        EXPECT_TRUE(r.proven) << "scale " << s << ": " << r.reason;
      }
    }
}

// OBJ files split vertices along seams (same position, separate indices): welded, the mesh is
// still closed. Here every triangle of a box gets its own three vertices (a triangle soup)
// with its face's normal (hard edges), and the sphere is cut along a meridian.
TEST(MeshConvexity, SplitSeamsAreWelded) {
  Mesh box = make_box(V::Ones(), 3);
  Mesh soup;
  for (const auto& t : box.triangles) {
    const auto base = static_cast<std::uint32_t>(soup.positions.size());
    const V n = (box.positions[t[1]] - box.positions[t[0]])
                    .cross(box.positions[t[2]] - box.positions[t[0]])
                    .normalized();
    for (std::uint32_t i : t) {
      soup.positions.push_back(box.positions[i]);
      soup.normals.push_back(n);
    }
    soup.triangles.push_back({base, base + 1, base + 2});
  }
  const SelfShadowProof r = prove_no_self_shadowing(soup);
  EXPECT_TRUE(r.proven) << r.reason;

  Mesh sphere = framed(make_sphere(3));
  for (auto& t : sphere.triangles)
    for (std::uint32_t& i : t)
      if (sphere.positions[i].y() > 0 && sphere.positions[i].x() >= 0) {  // a copy per use
        sphere.positions.push_back(sphere.positions[i]);
        sphere.normals.push_back(sphere.normals[i]);
        i = static_cast<std::uint32_t>(sphere.positions.size() - 1);
      }
  const SelfShadowProof rs = prove_no_self_shadowing(sphere);
  EXPECT_TRUE(rs.proven) << rs.reason;
}

TEST(MeshConvexity, DentIsConcave) {
  const Mesh dented = framed(test::dented_sphere(6, 55, 0.03f));
  ASSERT_EQ(dented.positions.size(), 40962u);
  expect_failure(dented, "concave");
}

TEST(MeshConvexity, SecondPartAboveIsNotProven) {
  expect_failure(framed(test::sphere_with_satellite(4)), "2 connected components");
}

TEST(MeshConvexity, TorusIsNotASphere) { expect_failure(framed(make_torus()), "V - E + F = 0"); }

TEST(MeshConvexity, OpenPlaneWithOccluderIsNotProven) {
  expect_failure(framed(make_plane_occluder()), "open");
}

TEST(MeshConvexity, InsideOutSphereIsConcave) {
  Mesh m = make_sphere(3);
  for (auto& t : m.triangles) std::swap(t[1], t[2]);
  expect_failure(framed(m), "concave");
  // One flipped triangle: its edges run the same way as its neighbours'.
  Mesh one = make_sphere(3);
  std::swap(one.triangles[7][1], one.triangles[7][2]);
  expect_failure(framed(one), "twice in one direction");
}

// A convex mesh whose shading normal at one vertex leans 60 degrees: that tangent plane cuts
// the mesh, and rays just above it do hit the sphere.
TEST(MeshConvexity, NormalOutsideItsConeIsCaught) {
  Mesh m = framed(make_sphere(3));
  const V n = m.normals[5];
  const V t = m.tangents[5];
  m.normals[5] = (0.5f * n + 0.866f * t).normalized();
  expect_failure(m, "tangent plane of vertex 5");
  EXPECT_GT(worst_height_above_tangent_planes(m), 0.01);
}

TEST(MeshConvexity, StrayDegenerateAndNonManifoldInputIsNotProven) {
  {
    Mesh m = framed(make_sphere(2));
    m.positions.emplace_back(0, 0, 0);  // a vertex inside, on no triangle
    m.normals.emplace_back(0, 0, 1);
    expect_failure(m, "vertex 162 is on no triangle");
  }
  {
    Mesh m = framed(make_sphere(2));
    m.triangles.push_back({0, 0, 1});
    expect_failure(m, "same position");
  }
  {
    // A third triangle on an edge, in the direction one of its two triangles has.
    Mesh m = framed(make_sphere(2));
    const auto t = m.triangles[0];
    m.positions.push_back(0.5f * (m.positions[t[0]] + m.positions[t[1]]));
    m.normals.push_back(m.normals[t[0]]);
    m.triangles.push_back({t[0], t[1], static_cast<std::uint32_t>(m.positions.size() - 1)});
    expect_failure(m, "non-manifold");
  }
  {
    Mesh m;
    m.normals = {};
    EXPECT_FALSE(prove_no_self_shadowing(m).proven);
  }
  Mesh no_normals = make_sphere(1);
  EXPECT_THROW(prove_no_self_shadowing(no_normals), InternalError);
}

// Two touching tetrahedra sharing one vertex: every edge has two triangles, but the shared
// vertex has two fans.
TEST(MeshConvexity, TwoConesAtOneVertexAreCaught) {
  Mesh m;
  m.positions = {V(0, 0, 0),  V(1, 0, 1),   V(-1, 1, 1),  V(-1, -1, 1),
                 V(1, 0, -1), V(-1, 1, -1), V(-1, -1, -1)};
  m.triangles = {{0, 2, 1}, {0, 3, 2}, {0, 1, 3}, {1, 2, 3},
                 {0, 4, 5}, {0, 5, 6}, {0, 6, 4}, {4, 6, 5}};
  compute_frames(m);
  expect_failure(m, "more than one fan");
}

// Agreement with brute force (the property itself, which is weaker than convexity: the proof
// is conservative) on dented and bumped spheres: whenever the proof holds, no vertex is above
// any vertex's tangent plane; and the deep dents, where brute force finds vertices well above
// a tangent plane (rays that really hit the mesh), are not proven.
TEST(MeshConvexity, ProofImpliesTheBruteForceProperty) {
  int shadowed = 0;
  for (float depth : {-0.05f, 0.0f, 1e-3f, 0.02f, 0.1f, 0.3f}) {
    const Mesh m = framed(test::dented_sphere(4, 30, depth));
    const SelfShadowProof r = prove_no_self_shadowing(m);
    const double worst = worst_height_above_tangent_planes(m);
    if (r.proven) {
      EXPECT_LE(worst, 2 * kConvexityTolerance) << depth;
    }
    if (worst > 1e-4) {
      ++shadowed;
      EXPECT_FALSE(r.proven) << depth;
    }
    std::cout << "[ measure  ] dent depth " << depth << ": proven " << r.proven
              << ", brute-force worst height " << worst << " of the diagonal\n";
  }
  EXPECT_GE(shadowed, 1);
}

// Size: a 655,362-vertex sphere; the time is printed, not asserted.
TEST(MeshConvexity, LargeSphere) {
  const Mesh m = framed(make_sphere(8));
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  const SelfShadowProof r = prove_no_self_shadowing(m);
  const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(r.proven) << r.reason;
  std::cout << "[ measure  ] " << m.positions.size() << " vertices: " << s << " s wall, " << cpu
            << " s CPU\n";
}

}  // namespace
}  // namespace prt
