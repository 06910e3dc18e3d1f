// The brute-force reference integrator (host/reference.h) against closed forms: unoccluded
// Lambert under constant and linear light, a closed box (the environment is never reached),
// the plane-occluder scene's projected solid angle, glossy directional albedo from
// host/brdf.h's quadrature, bounce monotonicity, honest standard errors, determinism.
#include "host/reference.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "host/bake.h"
#include "host/brdf.h"
#include "host/mesh_frames.h"
#include "host/mesh_gen.h"
#include "host/sh.h"
#include "host/sh_projection.h"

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
        (M_PI - plane_occluder_projected_solid_angle(params, p.x(), p.y())) / M_PI;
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
  // projected solid angle (host/mesh_gen.h).
  const double P = plane_occluder_projected_solid_angle(PlaneOccluderParams{}, 0, 0);
  EXPECT_NEAR(r1.radiance[0].x(), 0.5 + 0.5 * 0.5 * P / M_PI, kSigmas * r1.std_error[0].x());
  EXPECT_GT(r1.std_error[0].x(), 0.0);
  EXPECT_EQ(r1.rays, 1024u);  // closest-hit rays for the bounce only
}

// Directional albedo of unit-albedo material m towards local view v, int_H f(v, s) s_z ds, by
// host/brdf.h's own lobe-adapted quadrature: coefficient 0 of the reflection row is that
// integral times y_0 = 1 / sqrt(4 pi).
double directional_albedo(const Material& m, const Eigen::Vector3d& v) {
  return brdf_light_row(m, v, 1)[0] * std::sqrt(4.0 * M_PI);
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
    const double t = theta * M_PI / 180, p = phi * M_PI / 180;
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
  const Mesh box = inward_box(true);
  const std::uint32_t centre = vertex_at(box, {0, 0, -1});
  const double a = 0.6;
  std::vector<double> r;
  for (int bounces = 0; bounces <= 3; ++bounces) {
    const ReferenceResult res = reference_radiance(
        box, {centre}, {}, constant_env({1, 1, 1}),
        lambert({float(a), float(a), float(a)}, 8192, bounces));
    r.push_back(res.radiance[0].x());
  }
  // Direct: the opening's projected solid angle, the occluder closed form with the opening as
  // the "occluder" (half size 1 at height 2 above the floor centre).
  PlaneOccluderParams opening;
  opening.occluder_half_size = 1.0f;
  opening.occluder_height = 2.0f;
  const double direct = a * plane_occluder_projected_solid_angle(opening, 0, 0) / M_PI;
  EXPECT_NEAR(r[0], direct, 0.02);  // 8192 Bernoulli paths: sigma ~ 0.003
  for (int b = 1; b <= 3; ++b) {
    EXPECT_GT(r[b], r[b - 1]) << "bounce " << b;
    EXPECT_LE(r[b] - r[b - 1], std::pow(a, b + 1)) << "bounce " << b;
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
  const Environment env = [](const Eigen::Vector3d& s) -> Eigen::Vector3d {
    return {1.0 + s.z(), 0.5 + s.x() * s.x(), 1.0};
  };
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
  throws([&] { reference_radiance(tri, {0, 1}, {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}}, env,
                                  lambert({1, 1, 1}, 16)); });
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
// interpolation of the bounced radiance (host/reference.h), too small to see on this flat,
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
  light.row(0).setConstant(2.0 * std::sqrt(M_PI));  // radiance 1
  light(sh::index(1, 0), 0) = 1.0;                  // brighter above, red
  light(sh::index(1, 1), 1) = 0.5;                  // towards +x, green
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
        // integrand converge like S^-0.75 (host/sampling.h) = 2e-3, times the light's bound
        // 2.5: 5e-3.
        constexpr double kBakeTol = 5e-3;
        EXPECT_NEAR(r.radiance[i][c], prt, kSigmas * r.std_error[i][c] + kBakeTol)
            << "bounces " << bounces << " vertex " << vs[i] << " channel " << c;
      }
  }
}

TEST(Reference, ShEnvironmentReconstructsTheCoefficients) {
  // Order 2: constant plus linear; coefficient 0 = 2 sqrt(pi) gives radiance 1.
  Eigen::MatrixX3d c = Eigen::MatrixX3d::Zero(4, 3);
  c(0, 0) = 2.0 * std::sqrt(M_PI);
  c(0, 1) = 1.0;
  c(2, 2) = 0.5;  // y_1^0 = sqrt(3 / (4 pi)) z
  const Environment env = sh_environment(2, c);
  for (const Eigen::Vector3d& s : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.6, 0, 0.8),
                                  Eigen::Vector3d(0, -1, 0)}) {
    const Eigen::Vector3d L = env(s);
    EXPECT_NEAR(L.x(), 1.0, kRoundingTol);
    EXPECT_NEAR(L.y(), 0.5 / std::sqrt(M_PI), kRoundingTol);
    EXPECT_NEAR(L.z(), 0.5 * std::sqrt(3.0 / (4.0 * M_PI)) * s.z(), kRoundingTol);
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

}  // namespace
