#include "host/dist/bake_fingerprint.h"

#include <utility>

#include "host/core/brdf.h"
#include "host/dist/fnv1a.h"

namespace prt::dist {

std::uint64_t bake_options_fingerprint(const BakeOptions& o) {
  Fnv1a h;
  h.value("order", o.order);
  h.value("exit_order", o.exit_order);
  h.value("rays", o.rays);
  h.value("bounces", o.bounces);
  const Material& m = o.material;
  h.value("material.kind", static_cast<int>(m.kind));
  h.value("material.exponent", m.exponent);
  h.value("material.alpha_x", m.alpha_x);
  h.value("material.alpha_y", m.alpha_y);
  const float albedo[3] = {m.albedo.x(), m.albedo.y(), m.albedo.z()};
  h.value("material.albedo", albedo);
  h.value("material.medium", m.medium.has_value());
  if (m.medium) {
    const Medium& md = *m.medium;
    const double medium[7] = {md.sigma_s.x(), md.sigma_s.y(), md.sigma_s.z(), md.sigma_a.x(),
                              md.sigma_a.y(), md.sigma_a.z(), md.eta};
    h.value("material.medium.values", medium);
  }
  h.value("kind", static_cast<int>(o.kind));
  h.value("shadows", o.shadows);
  h.value("projection", static_cast<int>(o.projection));
  h.value("subdivide_to", static_cast<std::uint64_t>(o.subdivide_to));
  h.text("device", o.device);
  h.value("seed", o.seed);
  h.value("batch_vertices", static_cast<std::uint64_t>(o.batch_vertices));
  h.array("vertex_rays", o.vertex_rays);
  h.value("accumulate", static_cast<int>(o.accumulate));
  h.value("up", o.up);
  h.value("irradiance", o.irradiance);
  return h.get();
}

std::uint64_t mesh_fingerprint(const Mesh& mesh) {
  Fnv1a h;
  h.array("positions", mesh.positions);
  h.array("triangles", mesh.triangles);
  for (const auto& [name, frames] : {std::pair{"normals", &mesh.normals},
                                     {"tangents", &mesh.tangents},
                                     {"bitangents", &mesh.bitangents}})
    h.array(name, *frames);
  return h.get();
}

}  // namespace prt::dist
