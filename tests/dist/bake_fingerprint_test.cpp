// The fingerprints the ranks of a shared bake compare (host/dist/bake_fingerprint.h): equal
// inputs agree, and a change to any one field is seen.
#include "host/dist/bake_fingerprint.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "host/core/brdf.h"
#include "host/core/dipole.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"

namespace {

using namespace prt;
using dist::bake_options_fingerprint;
using dist::mesh_fingerprint;

TEST(BakeFingerprint, EqualOptionsAgree) {
  BakeOptions a, b;
  a.vertex_rays = b.vertex_rays = {4, 8, 8};
  EXPECT_EQ(bake_options_fingerprint(a), bake_options_fingerprint(b));
}

TEST(BakeFingerprint, EveryOptionChangesIt) {
  const std::vector<std::pair<std::string, std::function<void(BakeOptions&)>>> changes = {
      {"order", [](BakeOptions& o) { o.order = 6; }},
      {"exit_order", [](BakeOptions& o) { o.exit_order = 3; }},
      {"rays", [](BakeOptions& o) { o.rays = 255; }},
      {"bounces", [](BakeOptions& o) { o.bounces = 1; }},
      {"material.kind", [](BakeOptions& o) { o.material.kind = Material::Kind::Phong; }},
      {"material.exponent", [](BakeOptions& o) { o.material.exponent = 8; }},
      {"material.alpha_x", [](BakeOptions& o) { o.material.alpha_x = 0.2; }},
      {"material.alpha_y", [](BakeOptions& o) { o.material.alpha_y = 0.2; }},
      {"material.albedo", [](BakeOptions& o) { o.material.albedo.z() = 0.5f; }},
      {"material.medium", [](BakeOptions& o) { o.material.medium = Medium(); }},
      {"medium sigma_a",
       [](BakeOptions& o) {
         o.material.medium = Medium();
         o.material.medium->sigma_a.y() = 2;
       }},
      {"kind", [](BakeOptions& o) { o.kind = TransferKind::Exit; }},
      {"shadows", [](BakeOptions& o) { o.shadows = false; }},
      {"projection", [](BakeOptions& o) { o.projection = Projection::Plain; }},
      {"subdivide_to", [](BakeOptions& o) { o.subdivide_to = 1000; }},
      {"device", [](BakeOptions& o) { o.device = "gpu"; }},
      {"seed", [](BakeOptions& o) { o.seed = 2; }},
      {"batch_vertices", [](BakeOptions& o) { o.batch_vertices = 64; }},
      {"vertex_rays",
       [](BakeOptions& o) {
         o.vertex_rays = {4, 8, 16};
       }},
      {"accumulate", [](BakeOptions& o) { o.accumulate = Accumulation::Double; }},
      {"up", [](BakeOptions& o) { o.up = 'y'; }},
      {"irradiance", [](BakeOptions& o) { o.irradiance = true; }},
  };
  BakeOptions base;
  base.vertex_rays = {4, 8, 8};
  const std::uint64_t reference = bake_options_fingerprint(base);
  for (const auto& [name, change] : changes) {
    BakeOptions o = base;
    change(o);
    EXPECT_NE(bake_options_fingerprint(o), reference) << name;
  }
}

TEST(BakeFingerprint, EveryMeshArrayChangesIt) {
  Mesh base = make_sphere(1);
  compute_frames(base);
  const std::uint64_t reference = mesh_fingerprint(base);
  EXPECT_EQ(mesh_fingerprint(base), reference);
  const std::vector<std::pair<std::string, std::function<void(Mesh&)>>> changes = {
      {"position", [](Mesh& m) { m.positions[3].x() += 1e-6f; }},
      {"triangle", [](Mesh& m) { std::swap(m.triangles[2][0], m.triangles[2][1]); }},
      {"normal", [](Mesh& m) { m.normals[1] = -m.normals[1]; }},
      {"tangent", [](Mesh& m) { m.tangents[1] = -m.tangents[1]; }},
      {"bitangent", [](Mesh& m) { m.bitangents[1] = -m.bitangents[1]; }},
      {"no frames", [](Mesh& m) { m.clear_frames(); }},
      {"a vertex less", [](Mesh& m) { m.positions.pop_back(); }},
  };
  for (const auto& [name, change] : changes) {
    Mesh m = base;
    change(m);
    EXPECT_NE(mesh_fingerprint(m), reference) << name;
  }
}

}  // namespace
