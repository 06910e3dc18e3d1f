// Generated meshes (host/mesh/mesh_gen.h): counts, closure, outward orientation, and the closed-form
// solid angles of the plane-occluder scene checked against rays cast at its own triangles.
#include "host/mesh/mesh_gen.h"

#include "host/core/error.h"
#include "host/mesh/mesh_validate.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>

namespace prt {
namespace {

using V = Eigen::Vector3f;
constexpr double kPi = std::numbers::pi;

long euler_characteristic(const Mesh& m) {
  std::set<std::pair<std::uint32_t, std::uint32_t>> e;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) e.insert(std::minmax(t[k], t[(k + 1) % 3]));
  return static_cast<long>(m.positions.size()) - static_cast<long>(e.size()) +
         static_cast<long>(m.triangles.size());
}

void expect_clean_closed(const Mesh& m, long chi) {
  const ValidationReport r = validate(m);
  EXPECT_TRUE(r.issues.empty()) << r.summary();
  EXPECT_TRUE(r.closed);
  EXPECT_EQ(r.components, 1u);
  EXPECT_GT(r.signed_volume, 0.0);  // outward
  EXPECT_EQ(euler_characteristic(m), chi);
}

TEST(MeshGen, SphereCountsRadiusAndOrientation) {
  for (int s = 0; s <= 4; ++s) {
    SCOPED_TRACE(s);
    const Mesh m = make_sphere(s, 1.5f);
    const std::size_t scale = std::size_t{1} << (2 * s);
    EXPECT_EQ(m.positions.size(), 10 * scale + 2);
    EXPECT_EQ(m.triangles.size(), 20 * scale);
    for (const V& p : m.positions) EXPECT_NEAR(p.norm(), 1.5f, 1e-6f);
    expect_clean_closed(m, 2);
    // Every face faces away from the centre, not just the total.
    for (const auto& t : m.triangles) {
      const V n =
          (m.positions[t[1]] - m.positions[t[0]]).cross(m.positions[t[2]] - m.positions[t[0]]);
      EXPECT_GT(n.dot(m.positions[t[0]]), 0.0f);
    }
  }
  // The inscribed polyhedron approaches the ball's volume from below.
  const double v = validate(make_sphere(4)).signed_volume;
  EXPECT_LT(v, 4.0 / 3.0 * kPi);
  EXPECT_GT(v, 0.99 * 4.0 / 3.0 * kPi);
}

TEST(MeshGen, BoxCountsAndVolume) {
  for (int n : {1, 2, 5}) {
    SCOPED_TRACE(n);
    const Mesh m = make_box(V(1, 2, 3), n);
    EXPECT_EQ(m.positions.size(), static_cast<std::size_t>(6 * n * n + 2));
    EXPECT_EQ(m.triangles.size(), static_cast<std::size_t>(12 * n * n));
    expect_clean_closed(m, 2);
    EXPECT_NEAR(validate(m).signed_volume, 2.0 * 4.0 * 6.0, 1e-4);
  }
}

TEST(MeshGen, TorusCountsGenusAndVolume) {
  const Mesh m = make_torus(2.0f, 0.5f, 48, 24);
  EXPECT_EQ(m.positions.size(), 48u * 24u);
  EXPECT_EQ(m.triangles.size(), 2u * 48u * 24u);
  expect_clean_closed(m, 0);
  // Volume 2 pi^2 R r^2, approached from below by the inscribed polyhedron.
  const double exact = 2.0 * kPi * kPi * 2.0 * 0.25;
  EXPECT_LT(validate(m).signed_volume, exact);
  EXPECT_GT(validate(m).signed_volume, 0.98 * exact);
}

TEST(MeshGen, PlaneOccluderGeometry) {
  const PlaneOccluderParams p;
  const Mesh m = make_plane_occluder(p);
  const std::size_t ground = (p.ground_segments + 1) * (p.ground_segments + 1);
  const std::size_t occluder = (p.occluder_segments + 1) * (p.occluder_segments + 1);
  EXPECT_EQ(m.positions.size(), ground + occluder);
  const ValidationReport r = validate(m);
  ASSERT_EQ(r.issues.size(), 1u) << r.summary();
  EXPECT_EQ(r.issues[0].code, "boundary-edge");
  EXPECT_EQ(r.boundary_edges, 4u * (p.ground_segments + p.occluder_segments));
  EXPECT_EQ(r.components, 2u);

  double ground_area = 0, occluder_area = 0;
  bool origin_vertex = false;
  for (const V& q : m.positions) origin_vertex = origin_vertex || q == V(0, 0, 0);
  EXPECT_TRUE(origin_vertex);
  for (const auto& t : m.triangles) {
    const V n =
        0.5f * (m.positions[t[1]] - m.positions[t[0]]).cross(m.positions[t[2]] - m.positions[t[0]]);
    if (m.positions[t[0]].z() == 0.0f) {
      EXPECT_GT(n.z(), 0.0f);  // ground faces up
      ground_area += n.z();
    } else {
      EXPECT_EQ(m.positions[t[0]].z(), p.occluder_height);
      EXPECT_LT(n.z(), 0.0f);  // occluder faces the ground
      occluder_area -= n.z();
    }
  }
  EXPECT_NEAR(ground_area, 4.0 * p.ground_half_size * p.ground_half_size, 1e-3);
  EXPECT_NEAR(occluder_area, 4.0 * p.occluder_half_size * p.occluder_half_size, 1e-5);
}

// Moller-Trumbore, two-sided: does the ray from o along d hit triangle (a, b, c)?
bool hits(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (std::abs(det) < 1e-14) return false;
  const Eigen::Vector3d tv = o - a;
  const double u = tv.dot(pv) / det;
  if (u < 0 || u > 1) return false;
  const Eigen::Vector3d qv = tv.cross(e1);
  const double v = d.dot(qv) / det;
  if (v < 0 || u + v > 1) return false;
  return e2.dot(qv) / det > 0;
}

TEST(MeshGen, PlaneOccluderSolidAnglesMatchRaysAgainstTheMesh) {
  PlaneOccluderParams p;
  p.occluder_segments = 2;  // fewer triangles, same square: keeps the ray count affordable
  const Mesh m = make_plane_occluder(p);
  std::vector<std::array<Eigen::Vector3d, 3>> occluder;
  for (const auto& t : m.triangles)
    if (m.positions[t[0]].z() > 0.0f)
      occluder.push_back({m.positions[t[0]].cast<double>(), m.positions[t[1]].cast<double>(),
                          m.positions[t[2]].cast<double>()});
  // The closed form at the centre: 4 asin(a^2 / (a^2 + h^2)) = 4 asin(1/2) = 2 pi / 3.
  EXPECT_NEAR(plane_occluder_solid_angle(p, 0, 0), 2 * kPi / 3, 1e-12);

  // Midpoint rule over the hemisphere in (z = cos theta, phi), where ds = dz dphi; the
  // occluder's edges make the integrand discontinuous, so the error is O(1 / n): 3e-3 at n=400.
  constexpr int kSteps = 400;
  constexpr double kTolerance = 3e-3;
  for (const auto& [x, y] : {std::pair{0.0, 0.0}, {0.5, -0.25}, {2.0, 0.5}}) {
    SCOPED_TRACE(testing::Message() << "point " << x << ", " << y);
    const Eigen::Vector3d o(x, y, 0);
    double solid = 0, projected = 0;
    for (int i = 0; i < kSteps; ++i)
      for (int j = 0; j < kSteps; ++j) {
        const double z = (i + 0.5) / kSteps, phi = 2 * kPi * (j + 0.5) / kSteps;
        const double s = std::sqrt(1 - z * z);
        const Eigen::Vector3d d(s * std::cos(phi), s * std::sin(phi), z);
        // Directions that miss the occluder's plane square cannot hit: skip the triangle tests.
        const double reach = p.occluder_height / z;
        if (std::abs(x + reach * d.x()) > 1.01 * p.occluder_half_size ||
            std::abs(y + reach * d.y()) > 1.01 * p.occluder_half_size)
          continue;
        for (const auto& t : occluder)
          if (hits(o, d, t[0], t[1], t[2])) {
            const double w = (1.0 / kSteps) * (2 * kPi / kSteps);
            solid += w;
            projected += w * z;
            break;
          }
      }
    EXPECT_NEAR(solid, plane_occluder_solid_angle(p, x, y), kTolerance);
    EXPECT_NEAR(projected, plane_occluder_projected_solid_angle(p, x, y), kTolerance);
  }
}

TEST(MeshGen, MakeMeshKindsAndErrors) {
  for (const std::string& kind : mesh_kinds()) {
    SCOPED_TRACE(kind);
    const Mesh m = make_mesh(kind);
    EXPECT_FALSE(m.positions.empty());
    EXPECT_FALSE(m.has_frames());
    const ValidationReport r = validate(m);
    if (kind == "plane_occluder") {
      EXPECT_EQ(r.issues.size(), 1u) << r.summary();
    } else {
      expect_clean_closed(m, kind == "torus" ? 0 : 2);
    }
  }
  EXPECT_EQ(make_mesh("sphere").positions.size(), 2562u);
  EXPECT_EQ(make_mesh("box").positions.size(), 1538u);
  EXPECT_EQ(make_mesh("torus").positions.size(), 2048u);
  EXPECT_EQ(make_mesh("plane_occluder").positions.size(), 1089u + 81u);
  try {
    make_mesh("teapot");
    ADD_FAILURE();
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("'teapot'"), std::string::npos);
    EXPECT_NE(what.find("sphere, box, plane_occluder, torus"), std::string::npos) << what;
  }
  EXPECT_THROW(make_sphere(-1), InputError);
  EXPECT_THROW(make_sphere(10), InputError);
  EXPECT_THROW(make_box(V(1, 0, 1)), InputError);
  EXPECT_THROW(make_box(V(1, 1, 1), 0), InputError);
  EXPECT_THROW(make_torus(1.0f, 1.0f), InputError);
  EXPECT_THROW(make_torus(1.0f, 0.5f, 2, 8), InputError);
  PlaneOccluderParams bad;
  bad.occluder_height = 0;
  EXPECT_THROW(make_plane_occluder(bad), InputError);
}

}  // namespace
TEST(MeshGen, DiscCountsOrientationAndArea) {
  for (int rings : {1, 2, 7}) {
    const prt::Mesh d = prt::make_disc(2.0f, rings);
    EXPECT_EQ(d.positions.size(), static_cast<std::size_t>(1 + 3 * rings * (rings + 1)));
    ASSERT_EQ(d.triangles.size(), static_cast<std::size_t>(6 * rings * rings));
    double area = 0;
    for (const auto& t : d.triangles) {
      const Eigen::Vector3f n = (d.positions[t[1]] - d.positions[t[0]])
                                    .cross(d.positions[t[2]] - d.positions[t[0]]);
      EXPECT_GT(n.z(), 0.0f) << "every triangle faces +z";
      area += 0.5 * n.z();
    }
    // The disc is the outer ring's regular n-gon (n = 6 rings, radius r = 2): (n / 2) r^2 sin(2 pi / n).
    const double n = 6.0 * rings;
    EXPECT_NEAR(area, 0.5 * n * 4.0 * std::sin(2 * std::numbers::pi / n), 1e-4) << rings;
  }
  EXPECT_THROW(prt::make_disc(1.0f, 0), prt::InputError);
}

TEST(MeshGen, GroundDiscLiesUnderTheMeshFacingUp) {
  const prt::Mesh sphere = prt::make_sphere(2);
  for (char up : {'x', 'y', 'z'}) {
    const prt::Mesh m = prt::on_ground_disc(sphere, up, 2.0f, 5);
    const int a = up - 'x';
    ASSERT_EQ(m.positions.size(), sphere.positions.size() + 1 + 3 * 5 * 6);
    for (std::size_t v = sphere.positions.size(); v < m.positions.size(); ++v)
      EXPECT_FLOAT_EQ(m.positions[v][a], -1.0f) << up;  // the sphere's lowest point
    for (std::size_t t = sphere.triangles.size(); t < m.triangles.size(); ++t) {
      const auto& tri = m.triangles[t];
      const Eigen::Vector3f n = (m.positions[tri[1]] - m.positions[tri[0]])
                                    .cross(m.positions[tri[2]] - m.positions[tri[0]]);
      EXPECT_GT(n[a], 0.0f) << up;
    }
  }
  EXPECT_THROW(prt::on_ground_disc(sphere, 'w', 2.0f, 5), prt::InputError);
}

}  // namespace prt
