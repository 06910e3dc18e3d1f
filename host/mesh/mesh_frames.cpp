#include "host/mesh/mesh_frames.h"

#include <utility>

#include "host/core/error.h"
#include "host/mesh/mesh_validate.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace prt {

std::vector<Eigen::Vector3f> vertex_normals(const Mesh& mesh) {
  const std::size_t n_vertices = mesh.positions.size();
  std::vector<Eigen::Vector3d> sum(n_vertices, Eigen::Vector3d::Zero());
  // Fallback per vertex: the (unnormalised) normal of its largest incident triangle.
  std::vector<Eigen::Vector3d> largest(n_vertices, Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    PRT_CHECK(t[0] < n_vertices && t[1] < n_vertices && t[2] < n_vertices);
    const Eigen::Vector3d p[3] = {mesh.positions[t[0]].cast<double>(),
                                  mesh.positions[t[1]].cast<double>(),
                                  mesh.positions[t[2]].cast<double>()};
    const Eigen::Vector3d cross = (p[1] - p[0]).cross(p[2] - p[0]);
    const double longest2 = std::max(
        {(p[1] - p[0]).squaredNorm(), (p[2] - p[1]).squaredNorm(), (p[0] - p[2]).squaredNorm()});
    for (int k = 0; k < 3; ++k)
      if (cross.squaredNorm() > largest[t[k]].squaredNorm()) largest[t[k]] = cross;
    if (!(cross.norm() > kDegenerateSine * longest2)) continue;
    const Eigen::Vector3d unit = cross.normalized();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
      // atan2 of |cross| and dot is accurate for angles near 0 and pi, unlike acos.
      const double angle = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
      sum[t[k]] += angle * unit;
    }
  }
  std::vector<Eigen::Vector3f> normals(n_vertices);
  for (std::size_t v = 0; v < n_vertices; ++v) {
    // Relative threshold: a sum this much smaller than its largest possible size (2 pi) is
    // cancellation noise.
    constexpr double kVanishingSum = 1e-12;
    Eigen::Vector3d n = sum[v];
    if (!(n.norm() > kVanishingSum)) n = largest[v];
    if (!(n.norm() > 0.0)) n = Eigen::Vector3d::UnitZ();
    normals[v] = n.normalized().cast<float>();
  }
  return normals;
}

Eigen::Vector3f tangent_for_normal(const Eigen::Vector3f& normal) {
  const Eigen::Vector3d n = normal.cast<double>().normalized();
  Eigen::Vector3d t = Eigen::Vector3d::UnitZ() - n.z() * n;
  if (t.norm() < kPoleSine) t = Eigen::Vector3d::UnitX() - n.x() * n;
  return t.normalized().cast<float>();
}

void flip_winding(Mesh& mesh) {
  for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  if (mesh.has_frames()) compute_frames(mesh);
}

void compute_frames(Mesh& mesh) {
  mesh.normals = vertex_normals(mesh);
  const std::size_t n_vertices = mesh.positions.size();
  mesh.tangents.resize(n_vertices);
  mesh.bitangents.resize(n_vertices);
  for (std::size_t v = 0; v < n_vertices; ++v) {
    const Eigen::Vector3d n = mesh.normals[v].cast<double>();
    const Eigen::Vector3d t = tangent_for_normal(mesh.normals[v]).cast<double>();
    // Re-orthogonalise in double so the float frame is orthonormal to rounding.
    const Eigen::Vector3d t_orth = (t - t.dot(n) * n).normalized();
    mesh.tangents[v] = t_orth.cast<float>();
    mesh.bitangents[v] = n.cross(t_orth).normalized().cast<float>();
  }
}

}  // namespace prt
