#include "host/dist/bake_fingerprint.h"

#include <cstddef>
#include <cstring>
#include <string_view>
#include <utility>
#include <vector>

#include "host/core/brdf.h"

namespace prt::dist {
namespace {

class Fnv1a {
 public:
  void bytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) {
      h_ ^= p[i];
      h_ *= kPrime;
    }
  }
  // A field: its name, its size and its bytes, so that neighbouring fields cannot trade bytes.
  void field(std::string_view name, const void* data, std::size_t size) {
    bytes(name.data(), name.size());
    const std::uint64_t n = size;
    bytes(&n, sizeof n);
    bytes(data, size);
  }
  template <class T>
  void value(std::string_view name, const T& v) {
    field(name, &v, sizeof v);
  }
  void text(std::string_view name, std::string_view s) { field(name, s.data(), s.size()); }
  template <class T>
  void array(std::string_view name, const std::vector<T>& v) {
    field(name, v.data(), v.size() * sizeof(T));
  }
  std::uint64_t get() const { return h_; }

 private:
  static constexpr std::uint64_t kPrime = 0x100000001b3ULL;
  std::uint64_t h_ = 0xcbf29ce484222325ULL;
};

}  // namespace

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
