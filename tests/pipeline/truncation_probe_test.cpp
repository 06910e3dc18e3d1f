// The truncation probe (host/pipeline/truncation_probe.h): its lighting-order error against the
// closed form of unshadowed Lambert vertices, exactly zero once the order holds a band-limited
// light, the exit order's truncation falling with the order, and a sun found by the map's
// importance sampling.
#include "host/pipeline/truncation_probe.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "tests/test_maps.h"

namespace {

using namespace prt;

constexpr double kPi = std::numbers::pi;

// A positive light of bands 0..2: L(s) = sum_j c_j y_j(s) per channel (the same in RGB).
const double kCoeffs[9] = {2.0, 0.3, 0.5, -0.2, 0.25, -0.15, 0.4, 0.1, -0.3};

Eigen::Vector3d band2_light(const Eigen::Vector3d& s) {
  double y[9];
  sh::evaluate(3, s.normalized(), y);
  double v = 0;
  for (int j = 0; j < 9; ++j) v += kCoeffs[j] * y[j];
  return Eigen::Vector3d::Constant(v);
}

Eigen::MatrixX3d band2_sh(int order) {
  Eigen::MatrixX3d c = Eigen::MatrixX3d::Zero(order * order, 3);
  for (int j = 0; j < std::min(9, order * order); ++j) c.row(j).setConstant(kCoeffs[j]);
  return c;
}

Image sampled_map(const Environment& f, int w, int h) {
  Image img;
  img.width = w;
  img.height = h;
  img.rgb.resize(static_cast<std::size_t>(3 * w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d v = f(sh::equirect_direction((x + 0.5) / w, (y + 0.5) / h));
      for (int c = 0; c < 3; ++c)
        img.rgb[static_cast<std::size_t>(3 * (y * w + x) + c)] = float(v[c]);
    }
  return img;
}

struct Scene {
  Mesh mesh;
  std::vector<std::uint32_t> vertices;
  std::vector<Eigen::Vector3d> views;
};

Scene sphere_scene() {
  Scene s;
  s.mesh = make_sphere(3);
  compute_frames(s.mesh);
  for (std::uint32_t v = 0; v < s.mesh.positions.size(); v += 5) {
    s.vertices.push_back(v);
    const Eigen::Vector3d n = s.mesh.normals[v].cast<double>();
    const Eigen::Vector3d t = s.mesh.tangents[v].cast<double>();
    s.views.push_back((n + 0.6 * t).normalized());
  }
  return s;
}

// Irradiance of the band-limited light at normal n over pi, bands below `order` (clamped cosine
// convolution: A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4).
double lambert_radiance(const Eigen::Vector3d& n, int order) {
  const double A[3] = {kPi, 2 * kPi / 3, kPi / 4};
  double y[9];
  sh::evaluate(3, n, y);
  double r = 0;
  for (int j = 0; j < std::min(9, order * order); ++j) r += A[sh::band_of(j)] * kCoeffs[j] * y[j];
  return r / kPi;
}

TEST(TruncationProbe, LambertMatchesTheClosedFormAndVanishesOnceTheOrderHoldsTheLight) {
  const Scene s = sphere_scene();
  const Environment env = sampled_environment(band2_light, sampled_map(band2_light, 64, 32));
  pipeline::TruncationProbeOptions o;
  o.material.albedo = {1.0f, 1.0f, 1.0f};
  o.shadows = false;
  o.max_light_order = 5;
  o.samples = 4096;
  const pipeline::TruncationProbe p =
      pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(5), o);
  // Closed form of the relative RMS error at orders 1 and 2.
  for (int n = 1; n <= 2; ++n) {
    double num = 0, den = 0;
    for (std::uint32_t v : s.vertices) {
      const Eigen::Vector3d nv = s.mesh.normals[v].cast<double>().normalized();
      const double full = lambert_radiance(nv, 3), trunc = lambert_radiance(nv, n);
      num += 3 * (full - trunc) * (full - trunc);
      den += 3 * full * full;
    }
    const double expected = std::sqrt(num / den);
    // 4096 directions per vertex, 130 vertices: the estimate is within 10% of the closed form.
    constexpr double kRelTolerance = 0.1;
    EXPECT_NEAR(p.at(n, 1), expected, kRelTolerance * expected) << "order " << n;
  }
  // From order 3 on, L_n = L in every direction: every term of the difference is zero to the
  // rounding of the two SH evaluations.
  constexpr double kRounding = 1e-7;
  for (int n = 3; n <= 5; ++n) EXPECT_LT(p.at(n, 1), kRounding) << n;
  EXPECT_GT(p.relative_noise, 0.0);
  EXPECT_LT(p.relative_noise, 0.02);
  EXPECT_EQ(p.rays, 0u);  // no shadow rays with shadows off
}

TEST(TruncationProbe, ExitOrderTruncationFallsWithTheOrder) {
  const Scene s = sphere_scene();
  const Environment env = sampled_environment(band2_light, sampled_map(band2_light, 64, 32));
  pipeline::TruncationProbeOptions o;
  o.material.kind = Material::Kind::Phong;
  o.material.exponent = 16;
  o.material.albedo = {1.0f, 1.0f, 1.0f};
  o.shadows = false;
  o.max_light_order = 3;
  o.max_exit_order = 6;
  o.samples = 512;
  const pipeline::TruncationProbe p =
      pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(3), o);
  EXPECT_GT(p.at(3, 1), 0.05);
  EXPECT_LT(p.at(3, 6), 0.5 * p.at(3, 1));
  EXPECT_LT(p.at(3, 6), p.at(3, 2));
  // A band-limited light of bands 0..2 through a lobe is held by the exit fit at order 3 to
  // the least-squares fit's error; missing band 2 of the light costs more at high exit orders.
  EXPECT_GT(p.at(2, 6), p.at(3, 6));
}

// A dim sky with one bright texel (a "sun" at 30 degrees from the zenith) over the plane under
// its occluder, every `stride`-th vertex viewed along its normal, and the map's SH to order
// kSunOrder.
constexpr int kSunOrder = 12;
struct SunScene {
  Mesh plane;
  std::vector<std::uint32_t> vertices;
  std::vector<Eigen::Vector3d> views;
  Image map;
  Environment env;
  Eigen::MatrixX3d sh;
};
SunScene sun_scene(std::uint32_t stride) {
  SunScene s;
  s.map = prt::test::sun_map(64, 32, 10, 5, 0.2f, 5000.0f);
  s.env = equirect_environment(s.map, EquirectFilter::kNearest);
  s.sh = sh::project_equirect(kSunOrder, s.map);
  s.plane = make_plane_occluder({4.0f, 16, 1.0f, 1.0f, 2});
  compute_frames(s.plane);
  for (std::uint32_t v = 0; v < s.plane.positions.size(); v += stride) {
    s.vertices.push_back(v);
    s.views.push_back(s.plane.normals[v].cast<double>());
  }
  return s;
}

pipeline::TruncationProbe probe(const SunScene& sc, const pipeline::TruncationProbeOptions& o) {
  return pipeline::probe_truncation(sc.plane, sc.vertices, sc.views, sc.env, sc.sh, o);
}

// The probe's options under the sun: grey albedo 0.8, every order up to kSunOrder.
pipeline::TruncationProbeOptions sun_options() {
  pipeline::TruncationProbeOptions o;
  o.material.albedo = {0.8f, 0.8f, 0.8f};
  o.max_light_order = kSunOrder;
  return o;
}

TEST(TruncationProbe, ASunIsFoundAndItsTruncationIsLarge) {
  // A dim sky with one bright texel (a "sun" at 30 degrees from the zenith): the truncation at
  // order 3 is large, falls with the order, and the probe's noise stays small because the map's
  // importance sampling finds the sun.
  const SunScene sc = sun_scene(3);
  pipeline::TruncationProbeOptions o = sun_options();
  o.samples = 1024;
  const pipeline::TruncationProbe p = probe(sc, o);
  EXPECT_GT(p.rays, 0u);
  EXPECT_GT(p.at(3, 1), p.at(8, 1));
  EXPECT_GT(p.at(8, 1), p.at(12, 1));
  EXPECT_GT(p.at(3, 1), 0.05);
  EXPECT_LT(p.relative_noise, 0.1);
  // Without the map's importance (cosine sampling only) the same probe is far noisier.
  const pipeline::TruncationProbe blind =
      pipeline::probe_truncation(sc.plane, sc.vertices, sc.views, sc.env.radiance, sc.sh, o);
  EXPECT_GT(blind.relative_noise, 2 * p.relative_noise);
}

TEST(TruncationProbe, TheBoundCoversTheConvergedErrorUnderASun) {
  // Under a small bright light the estimate at a few hundred directions is heavy-tailed, and
  // its orders share their samples: a low draw lowers every high order at once. The bound
  // (error_upper) of eight independent low-sample probes must cover the converged truncation
  // (the same probe at 64x the directions) at nearly every order where it is not negligible.
  const SunScene sc = sun_scene(7);
  pipeline::TruncationProbeOptions o = sun_options();
  o.samples = 16384;
  const pipeline::TruncationProbe truth = probe(sc, o);
  o.samples = 256;
  int checked = 0, covered = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    o.seed = seed;
    const pipeline::TruncationProbe p = probe(sc, o);
    for (int n = 4; n <= kSunOrder; ++n) {
      ++checked;
      covered += p.upper(n, 1) >= truth.at(n, 1);
    }
  }
  // Two standard deviations of a normal estimate cover 97.7%; the heavy tail and the shared
  // samples leave fewer. At least 90%.
  constexpr double kMinCoverage = 0.9;
  EXPECT_GE(covered, kMinCoverage * checked);
}

TEST(TruncationProbe, TheExactUnshadowedPartIsTheClosedFormWithoutNoise) {
  // With the map given, an unshadowed vertex's R(full) and R(n) are its texel sum and
  // Funk-Hecke: on the sphere with shadows on (no ray is blocked) the probe has no noise at
  // all and meets the closed form to the map's midpoint rule, at 64 directions.
  const Scene s = sphere_scene();
  const Image map = sampled_map(band2_light, 256, 128);
  const Environment env = sampled_environment(band2_light, map);
  pipeline::TruncationProbeOptions o;
  o.material.albedo = {1.0f, 1.0f, 1.0f};
  o.max_light_order = 5;
  o.samples = 64;
  o.exact_map = &map;
  const pipeline::TruncationProbe p =
      pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(5), o);
  EXPECT_GT(p.rays, 0u);
  EXPECT_EQ(p.relative_noise, 0.0);
  for (int n = 1; n <= 2; ++n) {
    double num = 0, den = 0;
    for (std::uint32_t v : s.vertices) {
      const Eigen::Vector3d nv = s.mesh.normals[v].cast<double>().normalized();
      const double full = lambert_radiance(nv, 3), trunc = lambert_radiance(nv, n);
      num += 3 * (full - trunc) * (full - trunc);
      den += 3 * full * full;
    }
    const double expected = std::sqrt(num / den);
    // The texel sum's midpoint rule on a 256 x 128 map, and the map's float texels.
    constexpr double kMidpointTolerance = 2e-3;
    EXPECT_NEAR(p.at(n, 1), expected, kMidpointTolerance * expected) << "order " << n;
  }
  for (int n = 3; n <= 5; ++n) EXPECT_LT(p.at(n, 1), 1e-3) << n;
}

TEST(TruncationProbe, TheExactUnshadowedPartAgreesWithSamplingUnderASunAndIsLessNoisy) {
  // Under the sun over the occluded plane, the probe with the exact unshadowed part agrees
  // with the sampled probe at 4x its directions at every order where the truncation is not
  // negligible, and has a quarter of the sampled probe's noise at the same count. (At a few
  // hundred directions both fall short of the converged value under this one-texel sun: the
  // blocked part of a rare bright direction is heavy-tailed; docs/tradeoff.md.)
  const SunScene sc = sun_scene(3);
  pipeline::TruncationProbeOptions o = sun_options();
  o.samples = 65536;
  const pipeline::TruncationProbe sampled = probe(sc, o);
  o.samples = 16384;
  const pipeline::TruncationProbe sampled_same = probe(sc, o);
  o.exact_map = &sc.map;
  const pipeline::TruncationProbe exact = probe(sc, o);
  EXPECT_GT(exact.rays, 0u);
  EXPECT_GT(exact.relative_noise, 0.0);  // some vertices are under the occluder
  EXPECT_LT(exact.relative_noise, 0.4 * sampled_same.relative_noise);
  // Both estimate the same quantity; the tolerance is about two of their standard deviations
  // (at 262,144 directions both give 0.0558 / 0.0552 at order 5 and 0.0333 / 0.0326 at 10).
  constexpr double kAgreement = 0.15;
  for (int n = 3; n <= kSunOrder; ++n) {
    if (sampled.at(n, 1) < 0.02) continue;
    EXPECT_NEAR(exact.at(n, 1), sampled.at(n, 1), kAgreement * sampled.at(n, 1)) << "order " << n;
  }
}

TEST(TruncationProbe, RejectsBadArguments) {
  const Scene s = sphere_scene();
  const Environment env = sampled_environment(band2_light, sampled_map(band2_light, 16, 8));
  pipeline::TruncationProbeOptions o;
  o.max_light_order = 3;
  EXPECT_THROW(pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(2), o),
               std::invalid_argument);
  o.samples = 1;
  EXPECT_THROW(pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(3), o),
               std::invalid_argument);
  o.samples = 64;
  Image bad = sampled_map(band2_light, 16, 8);
  bad.rgb.pop_back();
  o.exact_map = &bad;
  EXPECT_THROW(pipeline::probe_truncation(s.mesh, s.vertices, s.views, env, band2_sh(3), o),
               std::invalid_argument);
}

}  // namespace
