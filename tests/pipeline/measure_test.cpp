// Where errors are measured (host/pipeline/measure.h pick_samples): a stratified sample along
// the normals' order, uniform over the vertices, with less spread than independent picks.
#include "host/pipeline/measure.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/brdf.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/io/binary_format.h"

namespace {

using namespace prt;

Mesh sphere() {
  Mesh m = make_sphere(4);
  compute_frames(m);
  return m;
}

TEST(PickSamples, NeighboursInTheNormalOrderHaveCloseNormals) {
  const Mesh m = sphere();
  const std::vector<std::uint32_t> order = pipeline::normal_order(m);
  ASSERT_EQ(order.size(), m.positions.size());
  std::vector<bool> seen(order.size(), false);
  for (std::uint32_t v : order) seen[v] = true;
  for (bool b : seen) ASSERT_TRUE(b);  // a permutation
  std::vector<std::uint32_t> shuffled = order;
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937_64(5));
  auto path = [&](const std::vector<std::uint32_t>& o) {
    double sum = 0;
    for (std::size_t i = 1; i < o.size(); ++i)
      sum += std::acos(std::clamp(m.normals[o[i]].dot(m.normals[o[i - 1]]), -1.0f, 1.0f));
    return sum;
  };
  // A random order steps about pi / 2; the curve steps a few vertex spacings.
  EXPECT_LT(path(order), 0.1 * path(shuffled));
}

TEST(PickSamples, EveryVertexIsEquallyLikely) {
  const Mesh m = sphere();
  const std::size_t V = m.positions.size(), count = V / 8;
  constexpr int kSeeds = 4000;
  std::vector<int> hits(V, 0);
  for (int seed = 1; seed <= kSeeds; ++seed)
    for (std::uint32_t v : pipeline::pick_samples(m, count, false, seed).vertices) ++hits[v];
  const double p = static_cast<double>(count) / static_cast<double>(V);
  const double mean = kSeeds * p, sigma = std::sqrt(kSeeds * p * (1 - p));
  constexpr double kSigmas = 5.0;
  for (std::size_t v = 0; v < V; ++v) ASSERT_NEAR(hits[v], mean, kSigmas * sigma) << "vertex " << v;
}

TEST(PickSamples, StratificationLowersTheSpreadOfAMeanThatFollowsTheNormal) {
  // A small bright light's share: max(n . s, 0)^16. Its mean over 64 picks spreads across seeds
  // less than over 64 independent uniform picks (about 0.4x the variance: a Morton curve's runs
  // are not all compact).
  const Mesh m = sphere();
  const Eigen::Vector3f s = Eigen::Vector3f(0.3f, -0.5f, 0.8f).normalized();
  auto f = [&](std::uint32_t v) { return std::pow(std::max(0.0f, m.normals[v].dot(s)), 16.0f); };
  constexpr std::size_t kCount = 64;
  constexpr int kSeeds = 200;
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::size_t> pick(0, m.positions.size() - 1);
  double sa = 0, sa2 = 0, si = 0, si2 = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    double a = 0, b = 0;
    for (std::uint32_t v : pipeline::pick_samples(m, kCount, false, seed).vertices) a += f(v);
    for (std::size_t i = 0; i < kCount; ++i) b += f(static_cast<std::uint32_t>(pick(rng)));
    a /= kCount;
    b /= kCount;
    sa += a;
    sa2 += a * a;
    si += b;
    si2 += b * b;
  }
  const double var_s = sa2 / kSeeds - (sa / kSeeds) * (sa / kSeeds);
  const double var_i = si2 / kSeeds - (si / kSeeds) * (si / kSeeds);
  EXPECT_NEAR(sa / kSeeds, si / kSeeds, 0.1 * si / kSeeds);  // the same mean
  EXPECT_LT(var_s, 0.6 * var_i);
}

TEST(PickSamples, GlossyViewsAreTwentyToSixtyDegreesOffTheNormal) {
  const Mesh m = sphere();
  const pipeline::Samples s = pipeline::pick_samples(m, 300, true, 3);
  ASSERT_EQ(s.views.size(), 300u);
  for (std::size_t i = 0; i < s.views.size(); ++i) {
    const double deg =
        std::acos(s.views[i].dot(m.normals[s.vertices[i]].cast<double>().normalized())) * 180 /
        std::numbers::pi;
    EXPECT_GE(deg, 20.0 - 1e-3);
    EXPECT_LE(deg, 60.0 + 1e-3);
  }
}

// An unshadowed Lambert bake of the sphere in closed form: t_j = a / pi sqrt(4 pi / (2l + 1))
// z_l y_j(n) (Funk-Hecke of the clamped cosine), the transfer of a convex mesh.
BakeFile exact_sphere_bake(int order, float albedo) {
  BakeFile f;
  f.mesh = sphere();
  BakeHeader& h = f.header;
  h.kind = TransferKind::Diffuse;
  h.vertices = static_cast<std::uint32_t>(f.mesh.positions.size());
  h.triangles = static_cast<std::uint32_t>(f.mesh.triangles.size());
  h.channels = 1;
  h.light_order = static_cast<std::uint32_t>(order);
  h.bounces = 0;
  h.material = "lambert";
  h.projection = "ls";
  const std::vector<double> z = sh::clamped_cosine_zonal(order);
  std::vector<double> y(static_cast<std::size_t>(order * order));
  for (const Eigen::Vector3f& n : f.mesh.normals) {
    sh::evaluate(order, n.cast<double>().normalized(), y.data());
    for (int j = 0; j < order * order; ++j) {
      const int l = sh::band_of(j);
      f.transfer.push_back(static_cast<float>(
          albedo / std::numbers::pi * std::sqrt(4 * std::numbers::pi / (2 * l + 1)) *
          z[static_cast<std::size_t>(l)] * y[static_cast<std::size_t>(j)]));
    }
  }
  h.mesh_checksum = mesh_checksum(f.mesh);
  return f;
}

TEST(CheckBake, AnExactBakeMeasuresNearZeroAndAScaledOneItsScale) {
  // The built-in sky has no energy above band 4, so order 6 holds it: the exact transfer's
  // measured error is the reference's noise and the faceted sphere's horizon; 1.1x the transfer
  // measures 0.1.
  const Material lambert = parse_material("lambert", Eigen::Vector3f::Constant(0.8f));
  BakeFile f = exact_sphere_bake(6, 0.8f);
  const lighting::Environment sky = lighting::builtin_environment();
  const pipeline::BakeCheck exact =
      pipeline::check_bake(f, nullptr, lambert, sky, sh::Window::None, 64, 2048, 5);
  EXPECT_EQ(exact.vertices, 64u);
  EXPECT_EQ(exact.samples, 2048u);
  EXPECT_GT(exact.noise, 0.0);
  constexpr double kExactTolerance = 0.01;
  EXPECT_LT(exact.corrected, kExactTolerance);
  for (float& t : f.transfer) t *= 1.1f;
  const pipeline::BakeCheck scaled =
      pipeline::check_bake(f, nullptr, lambert, sky, sh::Window::None, 64, 2048, 5);
  EXPECT_NEAR(scaled.total, 0.1, 0.02);
  EXPECT_LE(scaled.corrected, scaled.total);
}

TEST(CheckBake, TheSquaredFigureCarriesAnHonestStandardError) {
  // Two checks of the same bake at different seeds (other vertices, other paths) estimate the
  // same squared error: their difference is within three standard errors of it; and four times
  // the vertices give about half the standard error.
  const Material lambert = parse_material("lambert", Eigen::Vector3f::Constant(0.8f));
  BakeFile f = exact_sphere_bake(6, 0.8f);
  for (float& t : f.transfer) t *= 1.1f;
  const lighting::Environment sky = lighting::builtin_environment();
  const pipeline::BakeCheck a =
      pipeline::check_bake(f, nullptr, lambert, sky, sh::Window::None, 64, 1024, 5);
  const pipeline::BakeCheck b =
      pipeline::check_bake(f, nullptr, lambert, sky, sh::Window::None, 64, 1024, 6);
  const pipeline::BakeCheck wide =
      pipeline::check_bake(f, nullptr, lambert, sky, sh::Window::None, 256, 1024, 5);
  ASSERT_GT(a.corrected_sq_std_error, 0.0);
  ASSERT_GT(b.corrected_sq_std_error, 0.0);
  constexpr double kSigmas = 3.0;
  EXPECT_LT(std::abs(a.corrected * a.corrected - b.corrected * b.corrected),
            kSigmas * std::hypot(a.corrected_sq_std_error, b.corrected_sq_std_error));
  EXPECT_LT(wide.corrected_sq_std_error, 0.75 * a.corrected_sq_std_error);
  EXPECT_GT(wide.corrected_sq_std_error, 0.25 * a.corrected_sq_std_error);
}

}  // namespace
