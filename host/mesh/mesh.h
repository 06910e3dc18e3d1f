// The triangle mesh that flows through the pipeline: plain data, no
// OpenMesh types, so that the baker, CPCA and the command line never see the mesh library.
//
// Conventions:
//  - Triangles are counter-clockwise seen from outside: the geometric normal of triangle
//    (a, b, c) is (p_b - p_a) x (p_c - p_a), pointing away from the solid.
//  - Every index in `triangles` is < positions.size().
//  - normals, tangents and bitangents are either all empty (not computed yet) or all of
//    positions.size(); when present they are unit length and (tangent, bitangent, normal) is a
//    right-handed orthonormal frame per vertex (see host/mesh/mesh_frames.h).
//  - albedo is empty (no per-vertex albedo: the material's applies) or of positions.size():
//    the per-vertex linear RGB reflectance alpha_p, each component in [0, 1] (docs/bake.md,
//    "Per-vertex albedo"; host/io/vertex_albedo.h makes it from a file's colours or texture).
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace prt {

// Per-vertex local frame: columns (tangent, bitangent, normal); local direction s maps to the
// world direction frame * s.
using Frame = Eigen::Matrix3f;

struct Mesh {
  std::vector<Eigen::Vector3f> positions;
  std::vector<std::array<std::uint32_t, 3>> triangles;  // counter-clockwise seen from outside
  std::vector<Eigen::Vector3f> normals, tangents,
      bitangents;  // per vertex; empty until compute_frames
  std::vector<Eigen::Vector3f> albedo;  // per vertex, linear RGB; empty: none

  bool has_albedo() const { return !albedo.empty(); }

  bool has_frames() const {
    return !normals.empty() && normals.size() == positions.size() &&
           tangents.size() == positions.size() && bitangents.size() == positions.size();
  }
  // Drops normals, tangents and bitangents (after an edit that invalidates them).
  void clear_frames() {
    normals.clear();
    tangents.clear();
    bitangents.clear();
  }
  // The triangles as 3 T vertex indices, row-major (the layout of the math core's triangle
  // arrays: host/cpca/coherence.h, host/cpca/supercluster.h); null without triangles.
  const std::uint32_t* triangle_indices() const {
    static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t));
    return triangles.empty() ? nullptr : triangles.front().data();
  }
};

}  // namespace prt
