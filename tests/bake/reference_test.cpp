// The brute-force reference integrator (host/bake/reference.h) against closed forms: unoccluded
// Lambert under constant and linear light, a closed box (the environment is never reached),
// the plane-occluder scene's projected solid angle, glossy directional albedo from
// host/core/brdf.h's quadrature, bounce monotonicity, honest standard errors, determinism; and
// under maps with a small very bright "sun", with environment importance sampling: closed
// forms for Lambert, Phong and Ward, error bars calibrated by two independent estimates, and
// the noise far below BRDF sampling's.
#include "host/bake/reference.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>
#include <tuple>

#include "host/bake/bake.h"
#include "host/core/brdf.h"
#include "host/core/dipole.h"
#include "host/lighting/env_distribution.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "tests/test_maps.h"
#include "tests/test_shapes.h"

namespace {

using namespace prt;

// Named tolerances.
// Exact-to-rounding results (every path gives the same value): a few hundred double ulps of
// sums over 10^3-10^4 paths of values ~1.
constexpr double kRoundingTol = 1e-12;
// Monte Carlo agreement: |estimate - truth| <= kSigmas * reported standard error (+ a floor for
// the truth's own quadrature error). Each test checks at most a few hundred estimates, so a
// 5-sigma miss (probability 6e-7 each for a normal error) means a wrong integrand, not bad luck.
constexpr double kSigmas = 5.0;

Eigen::Vector3d constant_rgb() { return {0.3, 0.5, 0.7}; }

Environment constant_env(const Eigen::Vector3d& c) {
  return [c](const Eigen::Vector3d&) { return c; };
}

ReferenceOptions lambert(const Eigen::Vector3f& albedo, std::size_t samples, int bounces = 0) {
  ReferenceOptions o;
  o.material.albedo = albedo;
  o.samples = samples;
  o.bounces = bounces;
  o.threads = 2;
  return o;
}

Mesh with_frames(Mesh m) {
  compute_frames(m);
  return m;
}

// A single triangle in the plane z = 0, facing +z.
Mesh single_triangle() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}};
  return with_frames(m);
}

// make_box() with its triangles turned inwards, so that every ray from inside hits a wall.
Mesh inward_box(bool open_top) {
  Mesh box = make_box();
  std::vector<std::array<std::uint32_t, 3>> kept;
  for (auto t : box.triangles) {
    const bool top = box.positions[t[0]].z() == 1.0f && box.positions[t[1]].z() == 1.0f &&
                     box.positions[t[2]].z() == 1.0f;
    if (open_top && top) continue;
    std::swap(t[1], t[2]);
    kept.push_back(t);
  }
  box.triangles = kept;
  return with_frames(box);
}

// Floor vertices of make_box() (8 x 8 segments) away from the walls: the 7 x 7 interior ones.
std::vector<std::uint32_t> interior_floor(const Mesh& box) {
  std::vector<std::uint32_t> out;
  for (std::uint32_t v = 0; v < box.positions.size(); ++v) {
    const Eigen::Vector3f p = box.positions[v];
    if (p.z() == -1.0f && std::abs(p.x()) < 0.9f && std::abs(p.y()) < 0.9f) out.push_back(v);
  }
  return out;
}

std::uint32_t vertex_at(const Mesh& m, const Eigen::Vector3f& p) {
  for (std::uint32_t v = 0; v < m.positions.size(); ++v)
    if ((m.positions[v] - p).norm() < 1e-6f) return v;
  ADD_FAILURE() << "no vertex at " << p.transpose();
  return 0;
}

using prt::test::sun_map;

// `env` with the distribution of a constant map (uniform over the sphere): env sampling on,
// whatever env is (the estimator is unbiased with any distribution).
Environment with_uniform_distribution(Environment env) {
  env.distribution = std::make_shared<const EnvDistribution>(
      sun_map(16, 8, 0, 0, {1, 1, 1}, {1, 1, 1}), EquirectFilter::kNearest);
  return env;
}

// The reference's relative noise over its entries, channel 0: sqrt(sum se^2 / sum value^2).
double relative_noise(const ReferenceResult& r) {
  double n = 0, d = 0;
  for (std::size_t i = 0; i < r.radiance.size(); ++i) {
    n += r.std_error[i].x() * r.std_error[i].x();
    d += r.radiance[i].x() * r.radiance[i].x();
  }
  return std::sqrt(n / d);
}

TEST(Reference, UnoccludedLambertUnderConstantLightIsAlbedoTimesLight) {
  const Eigen::Vector3f albedo(0.8f, 0.6f, 0.4f);
  const Eigen::Vector3d expect = albedo.cast<double>().cwiseProduct(constant_rgb());
  // A single triangle and a convex sphere (every ray above a vertex's horizon escapes), with
  // and without a bounce (nothing to bounce off): the Lambert weight is exactly 1 per path.
  const Mesh tri = single_triangle();
  const Mesh sphere = with_frames(make_sphere(2));
  for (int bounces : {0, 1}) {
    const ReferenceResult a = reference_radiance(tri, {0, 1, 2}, {}, constant_env(constant_rgb()),
                                                 lambert(albedo, 1024, bounces));
    std::vector<std::uint32_t> vs;
    for (std::uint32_t v = 0; v < sphere.positions.size(); v += 7) vs.push_back(v);
    const ReferenceResult b = reference_radiance(sphere, vs, {}, constant_env(constant_rgb()),
                                                 lambert(albedo, 1024, bounces));
    for (const ReferenceResult* r : {&a, &b})
      for (std::size_t i = 0; i < r->radiance.size(); ++i) {
        EXPECT_NEAR((r->radiance[i] - expect).cwiseAbs().maxCoeff(), 0.0, kRoundingTol);
        EXPECT_LT(r->std_error[i].maxCoeff(), kRoundingTol);
      }
    EXPECT_EQ(b.rays, vs.size() * 1024u);  // one ray per path: the first escapes
  }
}

TEST(Reference, UnoccludedLambertUnderLinearLightIsTwoThirdsOfNormalComponent) {
  // L(s) = A s per channel (rows of A): exit radiance albedo (1/pi) int_H (a . s) s_z ds =
  // albedo (2/3) a . n (the tangential parts integrate to zero).
  Eigen::Matrix3d A;
  A << 1.0, -0.5, 2.0, 0.2, 0.7, -1.0, -0.3, 0.1, 0.4;
  const Environment env = [A](const Eigen::Vector3d& s) -> Eigen::Vector3d { return A * s; };
  const Mesh sphere = with_frames(make_sphere(2));
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < sphere.positions.size(); v += 11) vs.push_back(v);
  const Eigen::Vector3f albedo(0.9f, 0.5f, 1.0f);
  constexpr std::size_t kSamples = 4096;
  const ReferenceResult r = reference_radiance(sphere, vs, {}, env, lambert(albedo, kSamples));
  for (std::size_t i = 0; i < vs.size(); ++i) {
    const Eigen::Vector3d n = sphere.normals[vs[i]].cast<double>();
    const Eigen::Vector3d expect = albedo.cast<double>().cwiseProduct(2.0 / 3.0 * (A * n));
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(r.radiance[i][c], expect[c], kSigmas * r.std_error[i][c]) << "vertex " << vs[i];
      // |L| <= |a| per path: the error bar is at most that over sqrt(N).
      EXPECT_LE(r.std_error[i][c], A.row(c).norm() / std::sqrt(double(kSamples)));
      EXPECT_GT(r.std_error[i][c], 0.0);
    }
  }
}

TEST(Reference, ClosedBoxNeverSeesTheEnvironment) {
  const Mesh box = inward_box(false);
  const std::vector<std::uint32_t> floor = interior_floor(box);
  ASSERT_EQ(floor.size(), 49u);
  for (int bounces : {0, 1, 3}) {
    const ReferenceResult r = reference_radiance(box, floor, {}, constant_env({1, 1, 1}),
                                                 lambert({1, 1, 1}, 512, bounces));
    for (std::size_t i = 0; i < floor.size(); ++i)
      EXPECT_EQ(r.radiance[i].maxCoeff(), 0.0) << "bounces " << bounces << " vertex " << floor[i];
    // With albedo 1 almost every path survives every level (interior walls face inwards);
    // only hits near a crease, where the interpolated normal tilts, can see -d below their
    // horizon and end the path.
    const double all = double(floor.size()) * 512.0 * (1 + bounces);
    EXPECT_LE(double(r.rays), all);
    EXPECT_GT(double(r.rays), 0.98 * all);
  }
}

TEST(Reference, PlaneUnderOccluderMatchesProjectedSolidAngleWithHonestErrorBars) {
  const PlaneOccluderParams params;
  const Mesh scene = with_frames(make_plane_occluder(params));
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < scene.positions.size(); ++v) {
    const Eigen::Vector3f p = scene.positions[v];
    if (p.z() == 0.0f && std::abs(p.x()) <= 2.0f && std::abs(p.y()) <= 2.0f) vs.push_back(v);
  }
  ASSERT_GT(vs.size(), 100u);
  const Eigen::Vector3f albedo(0.7f, 0.7f, 0.7f);
  const double c = 2.0;
  const ReferenceResult r =
      reference_radiance(scene, vs, {}, constant_env({c, c, c}), lambert(albedo, 4096));
  double chi2 = 0;
  for (std::size_t i = 0; i < vs.size(); ++i) {
    const Eigen::Vector3f p = scene.positions[vs[i]];
    const double visible =
        (std::numbers::pi - plane_occluder_projected_solid_angle(params, p.x(), p.y())) /
        std::numbers::pi;
    const double expect = 0.7 * c * visible;
    EXPECT_NEAR(r.radiance[i].x(), expect, kSigmas * r.std_error[i].x())
        << "at (" << p.x() << ", " << p.y() << ")";
    EXPECT_EQ(r.radiance[i].x(), r.radiance[i].y());  // grey albedo and light: equal channels
    const double z = (r.radiance[i].x() - expect) / r.std_error[i].x();
    chi2 += z * z;
  }
  // The error bars are honest: the mean squared normalised error is 1 for a correct standard
  // error. For ~289 independent estimates its own spread is sqrt(2 / 289) = 0.08; [0.7, 1.3]
  // is ~4 of those.
  const double mean_z2 = chi2 / static_cast<double>(vs.size());
  EXPECT_GT(mean_z2, 0.7);
  EXPECT_LT(mean_z2, 1.3);
}

TEST(Reference, NoShadowsSeesTheEnvironmentEverywhere) {
  // With shadows off the direct term is the unshadowed one (the bake's --no-shadows), even
  // under the occluder; a bounce still adds light reflected off the occluder's underside.
  const Mesh scene = with_frames(make_plane_occluder());
  const std::uint32_t centre = vertex_at(scene, {0, 0, 0});
  ReferenceOptions o = lambert({0.5f, 0.5f, 0.5f}, 1024);  // a = 0.5, c = 1
  o.shadows = false;
  const ReferenceResult r0 = reference_radiance(scene, {centre}, {}, constant_env({1, 1, 1}), o);
  EXPECT_NEAR(r0.radiance[0].x(), 0.5, kRoundingTol);
  EXPECT_EQ(r0.rays, 0u);  // nothing to trace
  o.bounces = 1;
  const ReferenceResult r1 = reference_radiance(scene, {centre}, {}, constant_env({1, 1, 1}), o);
  // Closed form: the occluder's underside (facing the ground) also sees the light unshadowed,
  // so it sends a c towards the ground; the bounce adds a (a c) P / pi, P the occluder's
  // projected solid angle (host/mesh/mesh_gen.h).
  const double P = plane_occluder_projected_solid_angle(PlaneOccluderParams{}, 0, 0);
  EXPECT_NEAR(r1.radiance[0].x(), 0.5 + 0.5 * 0.5 * P / std::numbers::pi,
              kSigmas * r1.std_error[0].x());
  EXPECT_GT(r1.std_error[0].x(), 0.0);
  EXPECT_EQ(r1.rays, 1024u);  // closest-hit rays for the bounce only
  // With environment samples: no occlusion rays for them either, the same expectations.
  const Environment sampled = with_uniform_distribution(constant_env({1, 1, 1}));
  o.bounces = 0;
  const ReferenceResult e0 = reference_radiance(scene, {centre}, {}, sampled, o);
  EXPECT_NEAR(e0.radiance[0].x(), 0.5, kSigmas * e0.std_error[0].x());
  EXPECT_GT(e0.std_error[0].x(), 0.0);  // MIS: no longer exact per path
  EXPECT_EQ(e0.rays, 0u);
  o.bounces = 1;
  const ReferenceResult e1 = reference_radiance(scene, {centre}, {}, sampled, o);
  EXPECT_NEAR(e1.radiance[0].x(), 0.5 + 0.5 * 0.5 * P / std::numbers::pi,
              kSigmas * e1.std_error[0].x());
  EXPECT_EQ(e1.rays, 1024u);
}

// Directional albedo of unit-albedo material m towards local view v, int_H f(v, s) s_z ds, by
// host/core/brdf.h's own lobe-adapted quadrature: coefficient 0 of the reflection row is that
// integral times y_0 = 1 / sqrt(4 pi).
double directional_albedo(const Material& m, const Eigen::Vector3d& v) {
  return brdf_light_row(m, v, 1)[0] * std::sqrt(4.0 * std::numbers::pi);
}

TEST(Reference, GlossyUnderConstantLightIsDirectionalAlbedo) {
  const Mesh tri = single_triangle();  // frame: normal +z, tangent +x (mesh_frames' pole rule)
  ASSERT_NEAR(tri.tangents[0].x(), 1.0f, 1e-6f);
  std::vector<Material> materials;
  for (double n : {1.0, 16.0, 64.0, 1000.0}) {
    Material m;
    m.kind = Material::Kind::Phong;
    m.exponent = n;
    materials.push_back(m);
  }
  for (auto [ax, ay] : {std::pair{0.1, 0.1}, std::pair{0.3, 0.3}, std::pair{0.1, 0.3}}) {
    Material m;
    m.kind = Material::Kind::Ward;
    m.alpha_x = ax;
    m.alpha_y = ay;
    materials.push_back(m);
  }
  // Views at 0, 30, 60 and 80 degrees from the normal, in different azimuths (anisotropic Ward
  // sees the difference).
  std::vector<Eigen::Vector3d> views;
  for (auto [theta, phi] : {std::pair{0.0, 0.0}, std::pair{30.0, 20.0}, std::pair{60.0, 90.0},
                            std::pair{80.0, 200.0}}) {
    const double t = theta * std::numbers::pi / 180, p = phi * std::numbers::pi / 180;
    views.emplace_back(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
  }
  constexpr std::size_t kSamples = 16384;
  for (const Material& base : materials) {
    ReferenceOptions o = lambert({1, 1, 1}, kSamples);
    o.material = base;
    const std::vector<std::uint32_t> vs(views.size(), 0);
    const ReferenceResult r = reference_radiance(tri, vs, views, constant_env({1, 1, 1}), o);
    for (std::size_t i = 0; i < views.size(); ++i) {
      const double expect = directional_albedo(base, views[i]);
      EXPECT_NEAR(r.radiance[i].x(), expect, kSigmas * r.std_error[i].x() + 1e-6)
          << to_string(base) << " view " << views[i].transpose();
      // Importance sampling keeps the per-path weight bounded (about (n+2)/(n+1)/(1-c) for
      // Phong, similar for Ward), so even sharp lobes converge at the plain 1/sqrt(N) rate
      // with a small constant: per-path standard deviation below 1.5.
      EXPECT_LT(r.std_error[i].x() * std::sqrt(double(kSamples)), 1.5) << to_string(base);
    }
  }
}

TEST(Reference, ViewBelowTheHorizonGivesZero) {
  const Mesh tri = single_triangle();
  const ReferenceResult r = reference_radiance(tri, {0, 0}, {{0, 0, -1}, {1, 0, 0}},
                                               constant_env({1, 1, 1}), lambert({1, 1, 1}, 64));
  EXPECT_EQ(r.radiance[0].maxCoeff(), 0.0);
  EXPECT_EQ(r.radiance[1].maxCoeff(), 0.0);
  EXPECT_EQ(r.rays, 0u);
}

TEST(Reference, BouncesAddEnergyMonotonicallyInAnOpenBox) {
  // Open-topped box, floor centre, constant light 1. The same seed draws the same first-level
  // directions whatever the bounce count, so each extra bounce only adds to every path: the
  // sums are non-decreasing exactly. Bounce b (>= 1) adds at most albedo^(b+1) (the light
  // entering the box, reflected b + 1 times).
  // With environment samples too: every level draws the same uniforms whatever the bounce
  // count, and next-event estimates only add.
  const Mesh box = inward_box(true);
  const std::uint32_t centre = vertex_at(box, {0, 0, -1});
  const double a = 0.6;
  for (const Environment& env :
       {constant_env({1, 1, 1}), with_uniform_distribution(constant_env({1, 1, 1}))}) {
    std::vector<double> r;
    for (int bounces = 0; bounces <= 3; ++bounces) {
      const ReferenceResult res = reference_radiance(
          box, {centre}, {}, env, lambert({float(a), float(a), float(a)}, 8192, bounces));
      r.push_back(res.radiance[0].x());
    }
    // Direct: the opening's projected solid angle, the occluder closed form with the opening
    // as the "occluder" (half size 1 at height 2 above the floor centre).
    PlaneOccluderParams opening;
    opening.occluder_half_size = 1.0f;
    opening.occluder_height = 2.0f;
    const double direct =
        a * plane_occluder_projected_solid_angle(opening, 0, 0) / std::numbers::pi;
    EXPECT_NEAR(r[0], direct, 0.02);  // 8192 Bernoulli paths: sigma ~ 0.003
    for (int b = 1; b <= 3; ++b) {
      EXPECT_GT(r[b], r[b - 1]) << "bounce " << b;
      EXPECT_LE(r[b] - r[b - 1], std::pow(a, b + 1)) << "bounce " << b;
    }
  }
}

// A per-vertex albedo (Mesh::albedo) is the surface's albedo at the vertex and, interpolated,
// at every hit point: a constant grey one gives the material albedo's estimates (the same
// paths, values equal to rounding).
TEST(Reference, ConstantVertexAlbedoIsTheMaterialsAlbedo) {
  const float a = 0.6f;
  Mesh box = inward_box(true);
  const std::uint32_t centre = vertex_at(box, {0, 0, -1});
  const Environment env = constant_env({1, 1, 1});
  const ReferenceResult uniform = reference_radiance(box, {centre}, {}, env, lambert({a, a, a}, 4096, 2));
  box.albedo.assign(box.positions.size(), Eigen::Vector3f::Constant(a));
  const ReferenceResult per_vertex = reference_radiance(box, {centre}, {}, env, lambert({1, 1, 1}, 4096, 2));
  EXPECT_GT(uniform.radiance[0].x(), 0.0);
  EXPECT_LT((per_vertex.radiance[0] - uniform.radiance[0]).norm(), kRoundingTol);
}

// A red wall beside a white floor: the floor near the wall is white without bounces and
// red-tinted after one, the bounce light carrying the wall's interpolated albedo.
TEST(Reference, RedWallTintsTheWhiteFloorAfterOneBounce) {
  const int n = 4;
  Mesh scene = with_frames(test::floor_and_wall(n));
  const std::size_t floor_vertices = static_cast<std::size_t>((n + 1) * (n + 1));
  scene.albedo.assign(scene.positions.size(), Eigen::Vector3f::Constant(0.9f));
  for (std::size_t v = floor_vertices; v < scene.positions.size(); ++v)
    scene.albedo[v] = Eigen::Vector3f(0.9f, 0.1f, 0.1f);
  const std::uint32_t near_wall = vertex_at(scene, {0.5f, 0, 0});
  const Environment env = constant_env({1, 1, 1});
  const ReferenceResult direct = reference_radiance(scene, {near_wall}, {}, env, lambert({1, 1, 1}, 8192, 0));
  EXPECT_EQ(direct.radiance[0].x(), direct.radiance[0].y());
  const ReferenceResult bounced = reference_radiance(scene, {near_wall}, {}, env, lambert({1, 1, 1}, 8192, 1));
  const Eigen::Vector3d r = bounced.radiance[0], e = bounced.std_error[0];
  // The wall fills about a quarter of the floor point's cosine-weighted sky: 0.9 x that more
  // red than green, at 0.8 of it; far beyond the errors.
  EXPECT_GT(r.x() - r.y(), 0.05);
  EXPECT_GT(r.x() - r.y(), kSigmas * (e.x() + e.y()));
  EXPECT_NEAR(r.y(), r.z(), kRoundingTol);
}

// A mesh at a scale float rays cannot resolve as it is (2^-100, 2^100: about 8e-31 and 1.3e30)
// is traced rescaled by a power of two (host/mesh/mesh_scale.h), so the same paths give the
// same estimates bit for bit: with a bounce and environment sampling, in an open box whose
// floor sees both the sky and the walls.
TEST(Reference, ExtremeScalesGiveTheSameEstimates) {
  const Mesh box = inward_box(true);
  const std::vector<std::uint32_t> vs = {vertex_at(box, {0, 0, -1}), 0, 3};
  const Environment env = with_uniform_distribution(constant_env({1, 0.5, 0.25}));
  const ReferenceOptions o = lambert({0.6f, 0.6f, 0.6f}, 512, 1);
  const ReferenceResult ref = reference_radiance(box, vs, {}, env, o);
  EXPECT_GT(ref.radiance[0].x(), 0.0);
  for (int e : {-100, 100}) {
    Mesh scaled = box;
    for (auto& p : scaled.positions) p *= std::ldexp(1.0f, e);
    const ReferenceResult r = reference_radiance(scaled, vs, {}, env, o);
    EXPECT_EQ(r.radiance, ref.radiance) << "scale 2^" << e;
    EXPECT_EQ(r.std_error, ref.std_error) << "scale 2^" << e;
  }
}

TEST(Reference, StandardErrorShrinksLikeInverseSqrtSamples) {
  const Mesh scene = with_frames(make_plane_occluder());
  const std::uint32_t v = vertex_at(scene, {0.5f, 0.25f, 0});
  double se[2];
  int k = 0;
  for (std::size_t n : {1024u, 16384u}) {
    const ReferenceResult r =
        reference_radiance(scene, {v}, {}, constant_env({1, 1, 1}), lambert({1, 1, 1}, n));
    se[k++] = r.std_error[0].x();
  }
  // 16x the samples: 4x smaller. The estimate of a Bernoulli standard deviation from 1024
  // samples is good to ~3%; 15% is ~5 of those.
  EXPECT_NEAR(se[0] / se[1], 4.0, 0.6);
}

TEST(Reference, DeterministicAcrossThreadsOrderAndSeed) {
  const Mesh scene = with_frames(make_plane_occluder());
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < scene.positions.size(); v += 13) vs.push_back(v);
  ReferenceOptions o = lambert({0.8f, 0.5f, 0.3f}, 256, 2);
  o.material.kind = Material::Kind::Phong;
  o.material.exponent = 8;
  const std::vector<Eigen::Vector3d> view{{0.3, -0.2, 1.0}};
  const Environment plain = [](const Eigen::Vector3d& s) -> Eigen::Vector3d {
    return {1.0 + s.z(), 0.5 + s.x() * s.x(), 1.0};
  };
  for (const Environment& env : {plain, with_uniform_distribution(plain)}) {
    o.seed = 1;
    o.threads = 1;
    const ReferenceResult one = reference_radiance(scene, vs, view, env, o);
    o.threads = 3;
    const ReferenceResult three = reference_radiance(scene, vs, view, env, o);
    std::vector<std::uint32_t> reversed(vs.rbegin(), vs.rend());
    const ReferenceResult rev = reference_radiance(scene, reversed, view, env, o);
    o.seed = 2;
    const ReferenceResult other = reference_radiance(scene, vs, view, env, o);
    EXPECT_EQ(one.rays, three.rays);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < vs.size(); ++i) {
      EXPECT_EQ(one.radiance[i], three.radiance[i]);
      EXPECT_EQ(one.std_error[i], three.std_error[i]);
      EXPECT_EQ(one.radiance[i], rev.radiance[vs.size() - 1 - i]);
      differ += one.radiance[i] != other.radiance[i];
    }
    EXPECT_GT(differ, vs.size() / 2);
  }
}

TEST(Reference, EmptyAndBadInput) {
  const Mesh tri = single_triangle();
  const Environment env = constant_env({1, 1, 1});
  const ReferenceResult empty = reference_radiance(tri, {}, {}, env, lambert({1, 1, 1}, 16));
  EXPECT_TRUE(empty.radiance.empty());
  EXPECT_EQ(empty.rays, 0u);
  // One sample: a value, no error bar.
  const ReferenceResult one = reference_radiance(tri, {0}, {}, env, lambert({1, 1, 1}, 1));
  EXPECT_NEAR(one.radiance[0].x(), 1.0, kRoundingTol);
  EXPECT_EQ(one.std_error[0].x(), 0.0);

  auto throws = [&](auto&& f) { EXPECT_THROW(f(), std::invalid_argument); };
  throws([&] { reference_radiance(tri, {3}, {}, env, lambert({1, 1, 1}, 16)); });
  throws([&] {
    reference_radiance(tri, {0, 1}, {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}}, env, lambert({1, 1, 1}, 16));
  });
  throws([&] { reference_radiance(tri, {0}, {{0, 0, 0}}, env, lambert({1, 1, 1}, 16)); });
  throws([&] { reference_radiance(tri, {0}, {}, Environment{}, lambert({1, 1, 1}, 16)); });
  throws([&] { reference_radiance(tri, {0}, {}, env, lambert({1, 1, 1}, 0)); });
  throws([&] { reference_radiance(tri, {0}, {}, env, lambert({1, 1, 1}, 16, -1)); });
  throws([&] { reference_radiance(tri, {0}, {}, env, lambert({1.5f, 1, 1}, 16)); });
  Mesh bare = tri;
  bare.clear_frames();
  throws([&] { reference_radiance(bare, {0}, {}, env, lambert({1, 1, 1}, 16)); });
  ReferenceOptions bad = lambert({1, 1, 1}, 16);
  bad.material.kind = Material::Kind::Ward;  // alpha 0: below kMinWardAlpha
  throws([&] { reference_radiance(tri, {0}, {}, env, bad); });
}

// The one end-to-end cross-check with the bake: under band-limited light (sh_environment of the
// bake's own order) diffuse PRT is exact up to its sampling (t . l = int of transfer x L when
// L lies in the span of the first order^2 harmonics), so the two independent integrators must
// agree to their Monte Carlo errors. With a bounce they differ also by the bake's Gouraud
// interpolation of the bounced radiance (host/bake/reference.h), too small to see on this flat,
// finely tessellated scene. Measured (8192 paths, ~100 vertices x 3 channels, values
// 0.3-0.8): worst difference 8.8e-3 (0 bounces) and 9.0e-3 (1), at most 2.4 of the
// reference's standard errors: the reference's own noise dominates.
TEST(Reference, AgreesWithTheDiffuseBakeUnderBandLimitedLight) {
  setenv("POCL_DEVICES", "pthread", 0);  // PoCL's CPU device (others ignore it)
  const Mesh scene = with_frames(make_plane_occluder());
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < scene.positions.size(); v += 9) {
    const Eigen::Vector3f p = scene.positions[v];
    if (p.z() == 0.0f && std::abs(p.x()) <= 2.0f && std::abs(p.y()) <= 2.0f) vs.push_back(v);
  }
  ASSERT_GT(vs.size(), 20u);
  constexpr int kOrder = 3;
  Eigen::MatrixX3d light = Eigen::MatrixX3d::Zero(9, 3);
  light.row(0).setConstant(2.0 * std::sqrt(std::numbers::pi));  // radiance 1
  light(sh::index(1, 0), 0) = 1.0;                              // brighter above, red
  light(sh::index(1, 1), 1) = 0.5;                              // towards +x, green
  light(sh::index(2, 0), 2) = 0.4;
  const Environment env = sh_environment(kOrder, light);
  for (int bounces : {0, 1}) {
    BakeOptions bo;
    bo.order = kOrder;
    bo.rays = 4096;
    bo.bounces = bounces;
    bo.device = "pthread";
    bo.material.albedo = {0.7f, 0.7f, 0.7f};
    const BakeFile baked = bake(scene, bo);
    ASSERT_EQ(baked.header.channels, 1u);
    const ReferenceResult r =
        reference_radiance(scene, vs, {}, env, lambert(bo.material.albedo, 8192, bounces));
    for (std::size_t i = 0; i < vs.size(); ++i)
      for (int c = 0; c < 3; ++c) {
        double prt = 0;
        for (int j = 0; j < 9; ++j) prt += baked.transfer[vs[i] * 9 + j] * light(j, c);
        // The bake's own error: 4096 scrambled-Sobol rays on a discontinuous (visibility)
        // integrand converge like S^-0.75 (host/core/sampling.h) = 2e-3, times the light's bound
        // 2.5: 5e-3.
        constexpr double kBakeTol = 5e-3;
        EXPECT_NEAR(r.radiance[i][c], prt, kSigmas * r.std_error[i][c] + kBakeTol)
            << "bounces " << bounces << " vertex " << vs[i] << " channel " << c;
      }
  }
}

// The subsurface reference (the dipole summed by brute force over every vertex, from the
// reference's own irradiance) against the subsurface bake (its tree and cut-off, from the bake's
// irradiance transfer) under band-limited light, where the projection is exact: they differ by
// the tree (0.2%, tests/bake/subsurface_test.cpp), the bake's sampling, and the reference's
// noise, which its error bars carry. Measured: worst relative difference 2.2% (4096 paths, 1/16
// of them per point), inside 5 standard errors plus 1%.
TEST(Reference, SubsurfaceAgreesWithTheSubsurfaceBake) {
  setenv("POCL_DEVICES", "pthread", 0);
  const Mesh sphere = with_frames(make_sphere(3));
  constexpr int kOrder = 3;
  Eigen::MatrixX3d light = Eigen::MatrixX3d::Zero(9, 3);
  light.row(0).setConstant(2.0 * std::sqrt(std::numbers::pi));
  light(sh::index(1, 0), 0) = 1.5;   // brighter above, red
  light(sh::index(1, 1), 1) = -1.0;  // towards -x, green
  light(sh::index(2, 0), 2) = 0.8;
  const Environment env = sh_environment(kOrder, light);
  Medium m;
  m.sigma_s = Eigen::Vector3d(7, 9, 10);
  m.sigma_a = Eigen::Vector3d(0.3, 1.5, 4);
  BakeOptions bo;
  bo.order = kOrder;
  bo.rays = 1024;
  bo.device = "pthread";
  bo.material.medium = m;
  bo.material.albedo = total_diffuse_reflectance(m).cast<float>();
  const BakeFile baked = bake(sphere, bo);
  ASSERT_EQ(baked.header.channels, 3u);
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < sphere.positions.size(); v += 20) vs.push_back(v);
  ReferenceOptions ro;
  ro.material = bo.material;
  ro.samples = 4096;
  const ReferenceResult r = reference_radiance(sphere, vs, {}, env, ro);
  double worst = 0;
  for (std::size_t i = 0; i < vs.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double prt = 0;
      for (int j = 0; j < 9; ++j)
        prt += baked.transfer[(vs[i] * 3 + static_cast<std::size_t>(c)) * 9 +
                              static_cast<std::size_t>(j)] *
               light(j, c);
      // The bake's tree and sampling: 1% of the value.
      constexpr double kBakeRelTol = 0.01;
      EXPECT_NEAR(r.radiance[i][c], prt, kSigmas * r.std_error[i][c] + kBakeRelTol * prt)
          << "vertex " << vs[i] << " channel " << c;
      EXPECT_GT(r.std_error[i][c], 0.0);
      worst = std::max(worst, std::abs(r.radiance[i][c] - prt) / prt);
    }
  std::cout << "[ measure  ] subsurface reference vs bake: worst relative difference " << worst
            << "\n";
}

TEST(Reference, ShEnvironmentReconstructsTheCoefficients) {
  // Order 2: constant plus linear; coefficient 0 = 2 sqrt(pi) gives radiance 1.
  Eigen::MatrixX3d c = Eigen::MatrixX3d::Zero(4, 3);
  c(0, 0) = 2.0 * std::sqrt(std::numbers::pi);
  c(0, 1) = 1.0;
  c(2, 2) = 0.5;  // y_1^0 = sqrt(3 / (4 pi)) z
  const Environment env = sh_environment(2, c);
  for (const Eigen::Vector3d& s :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, 0, 0.8), Eigen::Vector3d(0, -1, 0)}) {
    const Eigen::Vector3d L = env(s);
    EXPECT_NEAR(L.x(), 1.0, kRoundingTol);
    EXPECT_NEAR(L.y(), 0.5 / std::sqrt(std::numbers::pi), kRoundingTol);
    EXPECT_NEAR(L.z(), 0.5 * std::sqrt(3.0 / (4.0 * std::numbers::pi)) * s.z(), kRoundingTol);
  }
  EXPECT_THROW(sh_environment(3, c), std::invalid_argument);
  EXPECT_THROW(sh_environment(0, Eigen::MatrixX3d(0, 3)), std::invalid_argument);
}

TEST(Reference, EquirectEnvironmentReadsPixels) {
  Image map;
  map.width = 8;
  map.height = 4;
  map.rgb.resize(3 * 8 * 4);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      float* p = map.pixel(x, y);
      p[0] = float(x);
      p[1] = float(y);
      p[2] = 1.0f;
    }
  const Environment nearest = equirect_environment(map, EquirectFilter::kNearest);
  const Environment bilinear = equirect_environment(map, EquirectFilter::kBilinear);
  // At pixel centres both read the pixel itself.
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      const Eigen::Vector3d s = sh::equirect_direction((x + 0.5) / 8, (y + 0.5) / 4);
      EXPECT_NEAR((nearest(s) - Eigen::Vector3d(x, y, 1)).norm(), 0.0, 1e-9);
      EXPECT_NEAR((bilinear(s) - Eigen::Vector3d(x, y, 1)).norm(), 0.0, 1e-9);
    }
  // Half-way between columns 2 and 3 of row 1; half-way across the u = 0 seam (wraps).
  EXPECT_NEAR(bilinear(sh::equirect_direction(3.0 / 8, 1.5 / 4)).x(), 2.5, 1e-9);
  EXPECT_NEAR(bilinear(sh::equirect_direction(0.0, 1.5 / 4)).x(), 3.5, 1e-9);
  // Above the top row's centres: clamped to row 0.
  EXPECT_NEAR(bilinear(Eigen::Vector3d(0, 0, 1)).y(), 0.0, 1e-9);
  Image bad;
  EXPECT_THROW(equirect_environment(bad), std::invalid_argument);
}

// ---- Maps with a sun: environment importance sampling ----------------------------------------

// The sun of these tests: texel (kSunX, kSunY) of a kMapW x kMapH map, 10^4 times a dim sky.
constexpr int kMapW = 64, kMapH = 32, kSunX = 4, kSunY = 8;
const Eigen::Vector3d kSun(1e4, 8e3, 6e3);
const Eigen::Vector3d kSky(0.5, 0.6, 0.8);

// The integral over texel (x, y) of a W x H map of g(s) ds, by the midpoint rule on a G x G
// grid uniform in phi and cos theta (each point carries the same solid angle). For the smooth
// integrands below (a cosine, a Phong lobe of exponent 16 or a Ward lobe of width 0.2 over a
// cell 0.1 rad wide) G = 256 is exact to ~1e-6 relative.
template <class G>
double texel_integral(int W, int H, int x, int y, G&& g) {
  constexpr int kG = 256;
  const double c0 = std::cos(std::numbers::pi * y / H),
               c1 = std::cos(std::numbers::pi * (y + 1) / H);
  const double omega = 2.0 * std::numbers::pi / W * (c0 - c1);
  double sum = 0;
  for (int i = 0; i < kG; ++i) {
    const double z = c0 + (i + 0.5) / kG * (c1 - c0), r = std::sqrt(1.0 - z * z);
    for (int j = 0; j < kG; ++j) {
      const double phi = 2.0 * std::numbers::pi * (x + (j + 0.5) / kG) / W;
      sum += g(Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z));
    }
  }
  return sum * omega / (double(kG) * kG);
}

TEST(Reference, SunTexelClosedFormsForEveryMaterial) {
  // One unoccluded vertex (the single triangle: frame = world, normal +z) under a map that is
  // black but for one texel of radiance L, read nearest (constant over the cell):
  //   radiance = albedo L int_cell f(v, s) s_z ds,
  // for Lambert albedo / pi L (2 pi / W) (sin^2 theta_1 - sin^2 theta_0) / 2 in closed form.
  // Glossy views look at the sun's mirror direction, where the lobe matters.
  const Mesh tri = single_triangle();
  const Image map = sun_map(kMapW, kMapH, kSunX, kSunY, {0, 0, 0}, kSun);
  const Environment env = equirect_environment(map, EquirectFilter::kNearest);
  const Eigen::Vector3d c = sh::equirect_direction((kSunX + 0.5) / kMapW, (kSunY + 0.5) / kMapH);
  const Eigen::Vector3d mirror_view(-c.x(), -c.y(), c.z());
  const Eigen::Vector3f albedo(0.8f, 0.6f, 0.4f);
  constexpr std::size_t kSamples = 4096;
  // Environment sampling finds the texel on every path, so the per-path values vary only with
  // the cosine (and the lobe) across the cell: relative standard errors well below 1%.
  constexpr double kMaxRelativeSigma = 0.01;
  // The closed form is within 4 standard errors (a handful of estimates: 4 sigma is 6e-5 each).
  constexpr double kClosedFormSigmas = 4.0;

  std::vector<Material> materials(3);
  materials[1].kind = Material::Kind::Phong;
  materials[1].exponent = 16;
  materials[2].kind = Material::Kind::Ward;
  materials[2].alpha_x = 0.2;
  materials[2].alpha_y = 0.3;
  for (Material m : materials) {
    m.albedo = albedo;
    const bool lambertian = m.kind == Material::Kind::Lambert;
    const Eigen::Vector3d v = lambertian ? Eigen::Vector3d::UnitZ() : mirror_view;
    double expect = texel_integral(kMapW, kMapH, kSunX, kSunY,
                                   [&](const Eigen::Vector3d& s) { return brdf(m, v, s) * s.z(); });
    if (lambertian) {
      const double s0 = std::sin(std::numbers::pi * kSunY / kMapH),
                   s1 = std::sin(std::numbers::pi * (kSunY + 1) / kMapH);
      const double closed =
          (2.0 * std::numbers::pi / kMapW) * (s1 * s1 - s0 * s0) / 2.0 / std::numbers::pi;
      EXPECT_NEAR(expect, closed, 1e-9 * closed);  // the quadrature itself, checked once
      expect = closed;
    }
    ReferenceOptions o = lambert(albedo, kSamples);
    o.material = m;
    const ReferenceResult r = reference_radiance(tri, {0}, {v}, env, o);
    for (int ch = 0; ch < 3; ++ch) {
      const double truth = albedo[ch] * kSun[ch] * expect;
      EXPECT_NEAR(r.radiance[0][ch], truth, kClosedFormSigmas * r.std_error[0][ch])
          << to_string(m) << " channel " << ch;
      EXPECT_LT(r.std_error[0][ch], kMaxRelativeSigma * truth) << to_string(m);
      EXPECT_GT(r.std_error[0][ch], 0.0);
    }
    // BRDF sampling alone rarely finds the texel (0.15% of cosine directions): its per-path
    // standard deviation (se sqrt(N)) is many times larger. 4x the paths, so that even the
    // cosine finds the texel ~25 times.
    o.env_sampling = false;
    o.samples = 4 * kSamples;
    const ReferenceResult off = reference_radiance(tri, {0}, {v}, env, o);
    constexpr double kMinDeviationGain = 10.0;
    EXPECT_GT(off.std_error[0].x() * 2.0, kMinDeviationGain * r.std_error[0].x()) << to_string(m);
  }
}

TEST(Reference, GlossyUnderConstantMapWithEnvSamplesIsDirectionalAlbedo) {
  // The MIS weights of every material, at views from the normal to grazing: a constant map
  // read through equirect_environment (which carries its distribution) must give the
  // directional albedo, as BRDF sampling alone does.
  const Mesh tri = single_triangle();
  const Environment env = equirect_environment(sun_map(16, 8, 0, 0, {1, 1, 1}, {1, 1, 1}));
  ASSERT_TRUE(env.distribution);
  std::vector<Material> materials(4);
  materials[1].kind = Material::Kind::Phong;
  materials[1].exponent = 4;
  materials[2].kind = Material::Kind::Phong;
  materials[2].exponent = 1000;
  materials[3].kind = Material::Kind::Ward;
  materials[3].alpha_x = 0.1;
  materials[3].alpha_y = 0.3;
  std::vector<Eigen::Vector3d> views;
  for (auto [theta, phi] : {std::pair{0.0, 0.0}, std::pair{45.0, 120.0}, std::pair{80.0, 200.0}}) {
    const double t = theta * std::numbers::pi / 180, p = phi * std::numbers::pi / 180;
    views.emplace_back(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
  }
  for (const Material& m : materials) {
    ReferenceOptions o = lambert({1, 1, 1}, 8192);
    o.material = m;
    const std::vector<std::uint32_t> vs(views.size(), 0);
    const ReferenceResult r = reference_radiance(tri, vs, views, env, o);
    // One BRDF ray per path, and an occlusion ray for each environment sample that lies
    // above the horizon inside the lobe (about half of the uniform ones for Lambert).
    EXPECT_GT(r.rays, 8192u * views.size()) << to_string(m);
    EXPECT_LT(r.rays, 2u * 8192u * views.size()) << to_string(m);
    for (std::size_t i = 0; i < views.size(); ++i) {
      const double expect =
          m.kind == Material::Kind::Lambert ? 1.0 : directional_albedo(m, views[i]);
      EXPECT_NEAR(r.radiance[i].x(), expect, kSigmas * r.std_error[i].x() + 1e-6)
          << to_string(m) << " view " << views[i].transpose();
    }
  }
}

TEST(Reference, SunMapErrorBarsAreCalibratedAndFarBelowBrdfSampling) {
  // The plane under the occluder, one bounce, under a 64 x 32 map with a sun 10^4 times the
  // sky (read bilinearly, as prt reference reads maps): lit, shadowed and penumbra vertices.
  // Two independent estimates (seeds 1 and 2) per vertex: z = (a - b) / sqrt(se_a^2 + se_b^2)
  // is standard normal when the error bars are honest.
  const Mesh scene = with_frames(make_plane_occluder());
  std::vector<std::uint32_t> vs;
  for (std::uint32_t v = 0; v < scene.positions.size(); v += 2) {
    const Eigen::Vector3f p = scene.positions[v];
    if (p.z() == 0.0f && std::abs(p.x()) <= 2.0f && std::abs(p.y()) <= 2.0f) vs.push_back(v);
  }
  ASSERT_GT(vs.size(), 100u);
  const Environment env = equirect_environment(sun_map(kMapW, kMapH, kSunX, kSunY, kSky, kSun));
  ReferenceOptions o = lambert({0.7f, 0.7f, 0.7f}, 2048, 1);
  const ReferenceResult a = reference_radiance(scene, vs, {}, env, o);
  o.seed = 2;
  const ReferenceResult b = reference_radiance(scene, vs, {}, env, o);
  double z2 = 0;
  std::size_t lit = 0;
  for (std::size_t i = 0; i < vs.size(); ++i) {
    const double se = std::hypot(a.std_error[i].x(), b.std_error[i].x());
    ASSERT_GT(se, 0.0);
    const double z = (a.radiance[i].x() - b.radiance[i].x()) / se;
    z2 += z * z;
    lit += a.radiance[i].x() > 3.0;  // the sun alone gives ~10, the sky ~0.4
  }
  // RMS of ~145 standard normal z: its own spread is sqrt(1 / (2 N)) = 0.06; [0.7, 1.4] is
  // about 5 of those below and 6 above (error bars estimated from 2048 paths vary a little
  // more than a normal's).
  constexpr double kMinZRms = 0.7, kMaxZRms = 1.4;
  const double z_rms = std::sqrt(z2 / static_cast<double>(vs.size()));
  EXPECT_GT(z_rms, kMinZRms);
  EXPECT_LT(z_rms, kMaxZRms);
  // The scene has both lit and shadowed vertices (the occluder's shadow falls on the plane).
  EXPECT_GT(lit, vs.size() / 4);
  EXPECT_LT(lit, vs.size());
  // BRDF sampling alone finds the sun through ~0.2% of its directions: far noisier at the same
  // sample count (measured ratio 13; 5 leaves room for the unreliable BRDF-only error bars).
  constexpr double kMinNoiseGain = 5.0;
  o.seed = 1;
  o.env_sampling = false;
  const ReferenceResult off = reference_radiance(scene, vs, {}, env, o);
  EXPECT_GT(relative_noise(off), kMinNoiseGain * relative_noise(a))
      << "on " << relative_noise(a) << " off " << relative_noise(off);
}

TEST(Reference, EnvSamplingOffIsPlainBrdfSampling) {
  // env_sampling = false ignores the distribution: bit-identical to an environment without one.
  const Mesh scene = with_frames(make_plane_occluder());
  const std::vector<std::uint32_t> vs = {0, 100, 500, 1000};
  const Environment with = equirect_environment(sun_map(kMapW, kMapH, kSunX, kSunY, kSky, kSun));
  const Environment without(with.radiance);
  ReferenceOptions o = lambert({0.7f, 0.7f, 0.7f}, 512, 1);
  o.env_sampling = false;
  const ReferenceResult a = reference_radiance(scene, vs, {}, with, o);
  o.env_sampling = true;
  const ReferenceResult b = reference_radiance(scene, vs, {}, without, o);
  for (std::size_t i = 0; i < vs.size(); ++i) {
    EXPECT_EQ(a.radiance[i], b.radiance[i]);
    EXPECT_EQ(a.std_error[i], b.std_error[i]);
  }
  EXPECT_EQ(a.rays, b.rays);
}

TEST(Reference, EquirectEnvironmentCarriesAMatchingDistribution) {
  // Sparse map: wherever the bilinear read is positive the density is too, and each cell's
  // density is proportional to the mean of the read over the cell (in (u, v), as the file
  // comment of host/lighting/env_distribution.h says).
  constexpr int W = 16, H = 8;
  Image map = sun_map(W, H, 0, 0, {0, 0, 0}, {0, 0, 0});
  for (auto [x, y, v] : {std::tuple{3, 2, 5.0f}, std::tuple{0, 0, 1.0f}, std::tuple{15, 5, 2.0f}})
    for (int c = 0; c < 3; ++c) map.pixel(x, y)[c] = v;
  const Environment env = equirect_environment(map);
  ASSERT_TRUE(env.distribution);
  const EnvDistribution& d = *env.distribution;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d s = sh::equirect_direction(u(rng), u(rng));
    if (env(s).x() > 0.0) {
      ASSERT_GT(d.pdf(s), 0.0) << s.transpose();
    }
  }
  // Cell means by a fine (u, v) grid against the densities, relative to cell (3, 2).
  auto cell_mean = [&](int x, int y) {
    constexpr int kG = 64;
    double sum = 0;
    for (int i = 0; i < kG; ++i)
      for (int j = 0; j < kG; ++j)
        sum += env(sh::equirect_direction((x + (j + 0.5) / kG) / W, (y + (i + 0.5) / kG) / H)).x();
    return sum / (kG * kG);
  };
  const Eigen::Vector3d ref_dir = sh::equirect_direction(3.5 / W, 2.5 / H);
  const double ref_ratio = d.pdf(ref_dir) / cell_mean(3, 2);
  for (auto [x, y] : {std::pair{2, 2}, std::pair{3, 1}, std::pair{4, 3}, std::pair{0, 0},
                      std::pair{15, 0}, std::pair{1, 1}, std::pair{14, 5}, std::pair{15, 6}}) {
    const double pdf = d.pdf(sh::equirect_direction((x + 0.5) / W, (y + 0.5) / H));
    // The midpoint grid integrates the piecewise-bilinear read exactly up to its kinks on the
    // cell's centre lines: 1e-9 relative.
    EXPECT_NEAR(pdf / cell_mean(x, y), ref_ratio, 1e-9 * ref_ratio) << x << ", " << y;
  }
  // The analytic-function variant.
  const Environment analytic = sampled_environment(env.radiance, map);
  ASSERT_TRUE(analytic.distribution);
  EXPECT_EQ(analytic.distribution->pdf(ref_dir), d.pdf(ref_dir));
  EXPECT_THROW(sampled_environment(RadianceFunction{}, map), std::invalid_argument);
}

TEST(Reference, PairSharesThePathsOfBothLights) {
  // The pair's results are reference_radiance's for each light (the second traced with the
  // first's distribution), bit for bit, and the difference is their per-path difference: for
  // second = 0.99 first exactly 0.01 first, with 0.01 of its error bar (common random numbers;
  // independent estimates would give sqrt(1 + 0.99^2) = 1.4 of it).
  const Mesh scene = with_frames(make_plane_occluder());
  const std::vector<std::uint32_t> vs = {0, 100, 500, 1000, 1100};
  const Environment first = equirect_environment(sun_map(kMapW, kMapH, kSunX, kSunY, kSky, kSun));
  const Environment second(
      [&first](const Eigen::Vector3d& s) -> Eigen::Vector3d { return 0.99 * first(s); });
  ReferenceOptions o = lambert({0.7f, 0.6f, 0.5f}, 1024, 1);
  const ReferencePair pair = reference_radiance_pair(scene, vs, {}, first, second, o);
  const ReferenceResult a = reference_radiance(scene, vs, {}, first, o);
  const ReferenceResult b =
      reference_radiance(scene, vs, {}, Environment(second.radiance, first.distribution), o);
  EXPECT_EQ(pair.first.rays, a.rays);
  EXPECT_EQ(pair.difference.rays, a.rays);
  for (std::size_t i = 0; i < vs.size(); ++i) {
    EXPECT_EQ(pair.first.radiance[i], a.radiance[i]);
    EXPECT_EQ(pair.first.std_error[i], a.std_error[i]);
    EXPECT_EQ(pair.second.radiance[i], b.radiance[i]);
    EXPECT_EQ(pair.second.std_error[i], b.std_error[i]);
    for (int c = 0; c < 3; ++c) {
      const double scale = a.radiance[i][c];
      EXPECT_NEAR(pair.difference.radiance[i][c], 0.01 * scale, 1e-12 * scale);
      EXPECT_NEAR(pair.difference.std_error[i][c], 0.01 * a.std_error[i][c],
                  1e-9 * a.std_error[i][c]);
    }
  }
  EXPECT_THROW(reference_radiance_pair(scene, vs, {}, first, Environment{}, o),
               std::invalid_argument);
}

TEST(Reference, TrianglesAreOneSidedByTheirWindingWhateverTheShadingNormals) {
  // A small floor (winding facing +z) under a large plate whose winding faces +z too, away from the floor,
  // while its vertex normals are turned to -z, towards it: the floor sees the plate's back,
  // which reflects nothing (as the bake's bounces treat it), so a bounce adds nothing at all to
  // the floor's centre. With the shading normal's horizon deciding, the plate reflected the
  // sky onto the floor.
  Mesh m;
  for (float y : {-0.5f, 0.0f, 0.5f})
    for (float x : {-0.5f, 0.0f, 0.5f}) m.positions.emplace_back(x, y, 0.0f);
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 2; ++i) {
      const std::uint32_t a = static_cast<std::uint32_t>(3 * j + i);
      m.triangles.push_back({a, a + 1, a + 4});
      m.triangles.push_back({a, a + 4, a + 3});
    }
  const std::uint32_t q = static_cast<std::uint32_t>(m.positions.size());
  for (const auto& xy : {Eigen::Vector2f(-4, -4), Eigen::Vector2f(4, -4), Eigen::Vector2f(4, 4),
                         Eigen::Vector2f(-4, 4)})
    m.positions.emplace_back(xy.x(), xy.y(), 0.5f);
  m.triangles.push_back({q, q + 1, q + 2});
  m.triangles.push_back({q, q + 2, q + 3});
  compute_frames(m);
  for (std::uint32_t v = q; v < q + 4; ++v) {
    m.normals[v] = {0, 0, -1};
    m.tangents[v] = {1, 0, 0};
    m.bitangents[v] = m.normals[v].cross(m.tangents[v]);
  }
  const std::vector<std::uint32_t> centre = {4};
  const Environment sky = constant_env({1, 1, 1});
  const Eigen::Vector3f albedo(0.8f, 0.8f, 0.8f);
  const ReferenceResult direct = reference_radiance(m, centre, {}, sky, lambert(albedo, 4096, 0));
  const ReferenceResult bounced = reference_radiance(m, centre, {}, sky, lambert(albedo, 4096, 1));
  ASSERT_GT(direct.radiance[0].x(), 0.01);  // the sky beside the plate
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(bounced.radiance[0][c], direct.radiance[0][c], 1e-9) << c;
}

TEST(Reference, SetEqualsOnePairPerLight) {
  // Three lights along one trace give exactly what three pairs give (the paths do not depend on
  // the other lights), each difference its own pair's.
  const Mesh scene = with_frames(make_plane_occluder());
  const std::vector<std::uint32_t> vs = {0, 500, 1100};
  const Environment first = equirect_environment(sun_map(kMapW, kMapH, kSunX, kSunY, kSky, kSun));
  std::vector<Environment> others;
  for (double k : {0.5, 0.9, 1.2})
    others.emplace_back([&first, k](const Eigen::Vector3d& s) -> Eigen::Vector3d {
      return k * first(s) + Eigen::Vector3d(0.1 * s.z(), 0.0, 0.05);
    });
  ReferenceOptions o = lambert({0.7f, 0.6f, 0.5f}, 512, 1);
  const ReferenceSet set = reference_radiance_set(scene, vs, {}, first, others, o);
  ASSERT_EQ(set.others.size(), 3u);
  ASSERT_EQ(set.differences.size(), 3u);
  for (std::size_t j = 0; j < others.size(); ++j) {
    const ReferencePair pair = reference_radiance_pair(scene, vs, {}, first, others[j], o);
    EXPECT_EQ(set.others[j].rays, pair.second.rays);
    for (std::size_t i = 0; i < vs.size(); ++i) {
      EXPECT_EQ(set.first.radiance[i], pair.first.radiance[i]);
      EXPECT_EQ(set.others[j].radiance[i], pair.second.radiance[i]) << j;
      EXPECT_EQ(set.others[j].std_error[i], pair.second.std_error[i]) << j;
      EXPECT_EQ(set.differences[j].radiance[i], pair.difference.radiance[i]) << j;
      EXPECT_EQ(set.differences[j].std_error[i], pair.difference.std_error[i]) << j;
    }
  }
  // The lights differ, so their results do.
  EXPECT_NE(set.others[0].radiance[0], set.others[1].radiance[0]);
  // No others: the plain reference.
  const ReferenceSet alone = reference_radiance_set(scene, vs, {}, first, {}, o);
  const ReferenceResult plain = reference_radiance(scene, vs, {}, first, o);
  EXPECT_TRUE(alone.others.empty());
  for (std::size_t i = 0; i < vs.size(); ++i) EXPECT_EQ(alone.first.radiance[i], plain.radiance[i]);
  others.emplace_back();
  EXPECT_THROW(reference_radiance_set(scene, vs, {}, first, others, o), std::invalid_argument);
}

}  // namespace
