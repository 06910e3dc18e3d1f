// Vertex normals and tangent frames (host/mesh/mesh_frames.h).
#include "host/mesh/mesh_frames.h"

#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>

namespace prt {
namespace {

using V = Eigen::Vector3f;

// Frames are built in double and stored as float: a few float ulps.
constexpr float kFrameTolerance = 1e-6f;

double angle_between(const V& a, const V& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

void expect_orthonormal_right_handed(const Mesh& m) {
  ASSERT_TRUE(m.has_frames());
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    const V& n = m.normals[v];
    const V& t = m.tangents[v];
    const V& b = m.bitangents[v];
    ASSERT_NEAR(n.norm(), 1.0f, kFrameTolerance) << v;
    ASSERT_NEAR(t.norm(), 1.0f, kFrameTolerance) << v;
    ASSERT_NEAR(b.norm(), 1.0f, kFrameTolerance) << v;
    ASSERT_NEAR(n.dot(t), 0.0f, kFrameTolerance) << v;
    ASSERT_NEAR(n.dot(b), 0.0f, kFrameTolerance) << v;
    ASSERT_NEAR(t.dot(b), 0.0f, kFrameTolerance) << v;
    ASSERT_LT((t.cross(b) - n).norm(), 2 * kFrameTolerance) << v;  // right-handed
  }
}

// Unique undirected edges of a mesh.
std::set<std::pair<std::uint32_t, std::uint32_t>> edges_of(const Mesh& m) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> e;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) e.insert(std::minmax(t[k], t[(k + 1) % 3]));
  return e;
}

// Checks that across every edge away from the singular set the tangent turns no faster than
// the normal allows. t(n) = normalize(z - n_z n) is the meridian direction of the normal's
// sphere: moving n along a meridian turns t by the same angle, moving it along a parallel turns t
// by cot(theta) times as much (theta the normal's angle from z). So a tangent field that is a
// continuous function of the normal obeys turn(t) <= max(1, cot theta) * turn(n); a jump (a flip,
// a switch of reference axis, a per-vertex choice) breaks it however fine the mesh.
// Returns the number of edges checked.
std::size_t expect_tangent_turn_bounded(const Mesh& m, float max_abs_nz) {
  std::size_t checked = 0;
  for (const auto& [a, b] : edges_of(m)) {
    const float nz = std::max(std::abs(m.normals[a].z()), std::abs(m.normals[b].z()));
    if (nz > max_abs_nz) continue;
    ++checked;
    const double cot = nz / std::sqrt(1.0 - double(nz) * nz);
    // 5% for the chord-versus-arc and finite-step differences; 1e-6 for float rounding.
    const double bound =
        1.05 * std::max(1.0, cot) * angle_between(m.normals[a], m.normals[b]) + 1e-6;
    EXPECT_LE(angle_between(m.tangents[a], m.tangents[b]), bound) << "edge " << a << "-" << b;
  }
  return checked;
}

TEST(MeshFrames, SphereNormalsMatchPositions) {
  double worst[2] = {};
  for (int i = 0; i < 2; ++i) {
    Mesh m = make_sphere(i == 0 ? 2 : 4, 2.0f);
    compute_frames(m);
    for (std::size_t v = 0; v < m.positions.size(); ++v)
      worst[i] = std::max(worst[i], angle_between(m.normals[v], m.positions[v]));
  }
  // The icosphere's one-rings are not quite symmetric, so the angle-weighted normal is off the
  // radius by O(edge length): measured 0.0104 rad at 2 subdivisions and 0.0026 at 4 (edges a
  // quarter as long). A wrong sign or a missing weight is off by far more.
  EXPECT_LT(worst[0], 0.015);
  EXPECT_LT(worst[1], 0.004);
  EXPECT_LT(worst[1], 0.4 * worst[0]);  // converges as the mesh is refined
}

TEST(MeshFrames, FramesAreOrthonormalAndRightHanded) {
  for (const std::string& kind : mesh_kinds()) {
    SCOPED_TRACE(kind);
    Mesh m = make_mesh(kind);
    compute_frames(m);
    expect_orthonormal_right_handed(m);
  }
}

TEST(MeshFrames, TangentFollowsTheDocumentedRule) {
  Mesh m = make_torus();
  compute_frames(m);
  for (std::size_t v = 0; v < m.positions.size(); ++v) {
    EXPECT_LT((m.tangents[v] - tangent_for_normal(m.normals[v])).norm(), kFrameTolerance);
    // Away from the poles the tangent points "uphill": its z is sqrt(1 - n_z^2) >= 0.
    if (std::abs(m.normals[v].z()) < 0.99f) {
      EXPECT_NEAR(m.tangents[v].z(), std::sqrt(1.0f - m.normals[v].z() * m.normals[v].z()), 1e-5f);
    }
  }
  // The singular set: at n = +z and n = -z the tangent is +x.
  EXPECT_LT((tangent_for_normal(V(0, 0, 1)) - V(1, 0, 0)).norm(), kFrameTolerance);
  EXPECT_LT((tangent_for_normal(V(0, 0, -1)) - V(1, 0, 0)).norm(), kFrameTolerance);
  EXPECT_LT((tangent_for_normal(V(0, 1e-9f, 1).normalized()) - V(1, 0, 0)).norm(), kFrameTolerance);
}

TEST(MeshFrames, TangentsAreContinuousAwayFromTheSingularSet) {
  // |n_z| <= 0.9 keeps the check 26 degrees away from the documented singular set (n = +-z).
  constexpr float kMaxAbsNz = 0.9f;
  Mesh sphere = make_sphere(4);
  compute_frames(sphere);
  EXPECT_GT(expect_tangent_turn_bounded(sphere, kMaxAbsNz), 5000u);
  Mesh torus = make_torus();
  compute_frames(torus);
  EXPECT_GT(expect_tangent_turn_bounded(torus, kMaxAbsNz), 3000u);
  // Neighbours have nearly equal tangents: measured at most 0.15 rad (sphere, edges of 0.06
  // rad) and 0.21 rad (torus, edges of 0.1 rad around the axis).
  double worst = 0.0;
  for (const Mesh* m : {&sphere, &torus})
    for (const auto& [a, b] : edges_of(*m))
      if (std::max(std::abs(m->normals[a].z()), std::abs(m->normals[b].z())) <= kMaxAbsNz)
        worst = std::max(worst, angle_between(m->tangents[a], m->tangents[b]));
  EXPECT_LT(worst, 0.25);
}

TEST(MeshFrames, NearTheSingularSetTheTangentStillTurnsSmoothly) {
  // Closer to the poles the bound grows like cot(theta) but still holds down to the cap of
  // kPoleSine, which no icosphere vertex other than an exact pole falls into.
  Mesh sphere = make_sphere(5);
  compute_frames(sphere);
  EXPECT_GT(expect_tangent_turn_bounded(sphere, 0.999f), 20000u);
}

TEST(MeshFrames, AngleWeightingIgnoresTriangulation) {
  // Every corner of a box is the meeting of three faces at right angles: angle weighting gives
  // (+-1, +-1, +-1)/sqrt(3) whatever the diagonals of the face grids; area weighting would not.
  Mesh box = make_box(V(1, 2, 3), 3);
  compute_frames(box);
  int corners = 0;
  for (std::size_t v = 0; v < box.positions.size(); ++v) {
    const V& p = box.positions[v];
    if (std::abs(std::abs(p.x()) - 1) > 1e-6f || std::abs(std::abs(p.y()) - 2) > 1e-6f ||
        std::abs(std::abs(p.z()) - 3) > 1e-6f)
      continue;
    ++corners;
    const V expected = V(p.x() > 0 ? 1 : -1, p.y() > 0 ? 1 : -1, p.z() > 0 ? 1 : -1).normalized();
    EXPECT_LT((box.normals[v] - expected).norm(), 1e-6f) << p.transpose();
  }
  EXPECT_EQ(corners, 8);
  // Face interiors have exactly the face normal; the top face's tangent is +x (singular set).
  for (std::size_t v = 0; v < box.positions.size(); ++v) {
    const V& p = box.positions[v];
    if (p.z() == 3.0f && std::abs(p.x()) < 1.0f && std::abs(p.y()) < 2.0f) {
      EXPECT_EQ(box.normals[v], V(0, 0, 1));
      EXPECT_LT((box.tangents[v] - V(1, 0, 0)).norm(), kFrameTolerance);
      EXPECT_LT((box.bitangents[v] - V(0, 1, 0)).norm(), kFrameTolerance);
    }
  }
}

TEST(MeshFrames, DegenerateAndIsolatedVertices) {
  Mesh m;
  // A proper triangle, a zero-area one hanging off it, and an unused vertex.
  m.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0), V(2, 0, 0), V(5, 5, 5)};
  m.triangles = {{0, 1, 2}, {0, 1, 3}};
  compute_frames(m);
  expect_orthonormal_right_handed(m);
  // The zero-area triangle adds nothing to vertices 0 and 1.
  EXPECT_LT((m.normals[0] - V(0, 0, 1)).norm(), kFrameTolerance);
  EXPECT_LT((m.normals[1] - V(0, 0, 1)).norm(), kFrameTolerance);
  // Vertex 3 has only the degenerate triangle (whose cross product is exactly 0): +z fallback.
  EXPECT_EQ(m.normals[3], V(0, 0, 1));
  EXPECT_EQ(m.normals[4], V(0, 0, 1));  // unused vertex

  // Two coincident faces of opposite orientation cancel: the largest face's normal is used.
  Mesh sheet;
  sheet.positions = {V(0, 0, 0), V(1, 0, 0), V(0, 1, 0)};
  sheet.triangles = {{0, 1, 2}, {0, 2, 1}};
  compute_frames(sheet);
  expect_orthonormal_right_handed(sheet);
  EXPECT_NEAR(std::abs(sheet.normals[0].z()), 1.0f, kFrameTolerance);
}

TEST(MeshFrames, EmptyMeshAndBadIndices) {
  Mesh empty;
  compute_frames(empty);
  EXPECT_TRUE(empty.normals.empty());
  Mesh bad;
  bad.positions = {V(0, 0, 0)};
  bad.triangles = {{0, 1, 2}};
  EXPECT_THROW(compute_frames(bad), InternalError);
}

}  // namespace
}  // namespace prt
