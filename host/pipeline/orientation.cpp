#include "host/pipeline/orientation.h"

#include <algorithm>
#include <cstdio>
#include <vector>

#include "host/core/error.h"
#include "host/mesh/mesh_scale.h"
#include "host/rays/ray_caster.h"

namespace prt::pipeline {

OrientationCheck check_orientation(const Mesh& input, std::size_t vertices) {
  OrientationCheck c;
  const RangeScaledMesh scaled(input);
  const Mesh& mesh = scaled.mesh();
  const std::size_t V = mesh.positions.size();
  if (V == 0 || mesh.triangles.empty() || vertices == 0) return c;
  if (!mesh.has_frames()) throw InternalError("check_orientation: the mesh has no frames");
  // A few thousand rays: the low-quality hierarchy's slower traversal costs nothing against
  // the build, and the mesh is read in place, so the check holds less than the bake's caster.
  RayCasterOptions ro;
  ro.share_triangles = true;
  ro.share_vertices = true;
  ro.compact = true;
  const RayCaster caster(mesh, ro);
  const std::size_t K = std::min(V, vertices);
  std::vector<Eigen::Vector3f> origins(2 * K), dirs(2 * K);
  for (std::size_t i = 0; i < K; ++i) {
    const std::size_t v = K == V ? i : (i * V) / K;
    const Eigen::Vector3f& n = mesh.normals[v];
    for (int side = 0; side < 2; ++side) {
      const Eigen::Vector3f d = side == 0 ? n : Eigen::Vector3f(-n);
      dirs[2 * i + side] = d;
      origins[2 * i + side] = spawn_origin(mesh.positions[v], d, caster.vertex_errors()[v], d);
    }
  }
  std::vector<std::uint8_t> visible(2 * K, 0);
  caster.occluded(origins.data(), dirs.data(), 2 * K, kSpawnTnear, visible.data());
  std::size_t front = 0, back = 0;
  for (std::size_t i = 0; i < K; ++i) {
    front += visible[2 * i];
    back += visible[2 * i + 1];
  }
  c.vertices = K;
  c.front_escapes = static_cast<double>(front) / static_cast<double>(K);
  c.back_escapes = static_cast<double>(back) / static_cast<double>(K);
  c.likely_inward = c.back_escapes - c.front_escapes > kInwardMargin;
  return c;
}

std::string orientation_warning(const OrientationCheck& c, const std::string& file) {
  if (!c.likely_inward) return "";
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "%s: the faces may face inward: at %zu vertices %.0f%% of the rays against the "
                "normal reach the sky and only %.0f%% of those along it (an inward mesh bakes "
                "nearly black); --flip turns every face",
                file.c_str(), c.vertices, 100 * c.back_escapes, 100 * c.front_escapes);
  return buf;
}

}  // namespace prt::pipeline
