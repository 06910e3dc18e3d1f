// Tests for render/cpu/shading.h: cluster constants of a hand-built tiny file against hand-computed
// values (diffuse grey and exit RGB), per-vertex radiance against a direct evaluation from
// cpca::reconstruct for diffuse and exit files, compressed versus uncompressed radiance for a
// zero-error model, lighting rotation (round trip and against projecting the rotated function),
// the default environment (non-negative, exact projection), cluster constants against the plain
// double loop (and a disabled timing test), the unshadowed transfer (closed forms under constant
// and linear light, a hand-built reference with the bake's convention, Lambert exit = diffuse,
// Phong exit against P_r B and brdf_light_row), transferred-incident files (per-vertex radiance
// with a run-time lobe against a direct evaluation, the unshadowed transfer against a hand-built
// reference, the run-time material), and every InputError and InternalError case. Files are
// built in memory (BakeFile by hand, then a model, then make_cpca_file); nothing is written to
// disk.
#include "render/cpu/shading.h"

#include <gtest/gtest.h>

#include "render/cpu/lobe.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/core/sh_rotation.h"
#include "tests/test_bake.h"
#include "tests/test_support.h"

namespace {

using prt::BakeFile;
using prt::CpcaFile;
using prt::TransferKind;
using prt::lighting::Lighting;
using prt::render::ClusterConstants;
using namespace prt::test;  // NOLINT(google-build-using-namespace)

// Radiance from float constants (rounded once) against a double evaluation from the float model:
// values here are O(10), so float rounding of the constants gives ~1e-5 at most.
constexpr double kRadianceTolerance = 1e-4;
// Rotations of float coefficients (rounded to float once): relative to O(1) coefficients.
constexpr double kRotationTolerance = 1e-5;

// ---- Building files ----------------------------------------------------------------------------

struct Spec {
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t channels = 1, light_order = 3, exit_order = 0, vertices = 12, triangles = 4;
};

// A bake with random positions, random right-handed unit frames, triangles and transfer in
// [-1, 1] (tests/test_bake.h).
BakeFile make_bake(const Spec& s, unsigned seed) {
  return random_bake({.kind = s.kind,
                      .channels = s.channels,
                      .light_order = s.light_order,
                      .exit_order = s.exit_order,
                      .vertices = s.vertices,
                      .triangles = s.triangles,
                      .range = 1.0f,
                      .random_triangles = false,
                      .rays = 64,
                      .bounces = 0},
                     seed);
}

// A file from a bake compressed by cpca::compress.
CpcaFile compressed_file(const BakeFile& bake, std::size_t clusters, int pca, bool reference) {
  prt::cpca::Options o;
  o.clusters = clusters;
  o.pca = pca;
  o.threads = 1;
  const std::size_t d = std::size_t{bake.header.channels} * bake.header.rows() * bake.header.cols();
  prt::cpca::Stats stats;
  const prt::cpca::Model m =
      prt::cpca::compress(bake.transfer.data(), bake.header.vertices, d, o, &stats);
  return prt::make_cpca_file(bake, m, stats, o, reference);
}

// Lighting with random coefficients in [-1, 1].
Lighting random_lighting(int order, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Lighting l;
  l.order = order;
  l.rgb.resize(3 * static_cast<std::size_t>(order * order));
  for (float& x : l.rgb) x = u(rng);
  return l;
}

Eigen::Matrix3d random_rotation(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  return Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
}

// The direct evaluation: x~_p by cpca::reconstruct, then per light channel c the vector
// M_p^{tc} l_c and (exit) its dot product with y(F_p^T normalize(eye - x_p)), (incident) with the
// lobe weights u(F_p^T normalize(eye - x_p)) times the lobe's albedo; all in double.
std::vector<double> direct_radiance(const CpcaFile& f, const Lighting& l,
                                    const Eigen::Vector3d& eye,
                                    const prt::render::IncidentLobe* lobe = nullptr) {
  const auto& h = f.header;
  const std::size_t rows = h.rows(), cols = h.cols(), d = h.dims();
  std::vector<double> out(3 * std::size_t{h.vertices});
  std::vector<float> x(d);
  for (std::size_t p = 0; p < h.vertices; ++p) {
    prt::cpca::reconstruct(f.model, p, x.data());
    std::vector<double> y(rows, 1.0);
    if (h.kind == TransferKind::Exit || h.kind == TransferKind::Incident) {
      const Eigen::Vector3d v = (eye - f.mesh.positions[p].cast<double>()).normalized();
      Eigen::Vector3d local(f.mesh.tangents[p].cast<double>().dot(v),
                            f.mesh.bitangents[p].cast<double>().dot(v),
                            f.mesh.normals[p].cast<double>().dot(v));
      // Below the horizon: the horizon direction of the same azimuth (these random eyes
      // always have one).
      if (local.z() < 0) local.z() = 0;
      if (h.kind == TransferKind::Exit)
        y = prt::sh::evaluate(static_cast<int>(h.exit_order), local.normalized());
      else
        prt::render::lobe_weights(*lobe, local.normalized(), y.data());
    }
    for (std::size_t c = 0; c < 3; ++c) {
      const std::size_t tc = h.channels == 3 ? c : 0;
      double sum = 0;
      for (std::size_t r = 0; r < rows; ++r) {
        double ml = 0;
        for (std::size_t j = 0; j < cols; ++j)
          ml += double{x[(tc * rows + r) * cols + j]} * double{l.rgb[c * cols + j]};
        sum += y[r] * ml;
      }
      out[3 * p + c] = h.kind == TransferKind::Incident ? lobe->albedo[c] * sum : sum;
    }
  }
  return out;
}

// ---- A tiny file built by hand: 3 vertices, 2 clusters, n' = 1 ----------------------------------

// The bake part (transfer zero: make_cpca_file only needs its size).
BakeFile tiny_bake(TransferKind kind, std::uint32_t channels) {
  Spec s;
  s.kind = kind;
  s.channels = channels;
  s.light_order = 2;
  s.exit_order = kind == TransferKind::Exit ? 2 : 0;
  s.vertices = 3;
  s.triangles = 1;
  BakeFile b = make_bake(s, 5);
  for (std::size_t v = 0; v < 3; ++v) {  // identity frames
    b.mesh.tangents[v] = Eigen::Vector3f::UnitX();
    b.mesh.bitangents[v] = Eigen::Vector3f::UnitY();
    b.mesh.normals[v] = Eigen::Vector3f::UnitZ();
  }
  std::fill(b.transfer.begin(), b.transfer.end(), 0.0f);
  return b;
}

// Vertices 0 and 2 in cluster 0 (weights 2 and -1), vertex 1 in cluster 1 (weight 3).
prt::cpca::Model tiny_model(std::size_t dims) {
  prt::cpca::Model m;
  m.points = 3;
  m.dims = dims;
  m.clusters = 2;
  m.max_pca = 1;
  m.pca_count = {1, 1};
  m.means.assign(2 * dims, 0.0f);
  m.basis.assign(2 * dims, 0.0f);
  m.assignment = {0, 1, 0};
  m.weights = {2.0f, 3.0f, -1.0f};
  return m;
}

CpcaFile tiny_file(TransferKind kind, std::uint32_t channels, const prt::cpca::Model& m) {
  return prt::make_cpca_file(tiny_bake(kind, channels), m, prt::cpca::Stats{}, prt::cpca::Options{},
                             false);
}

TEST(ShadingConstants, TinyDiffuseGreyMatchesHandValues) {
  prt::cpca::Model m = tiny_model(4);
  const float mean0[4] = {1, 2, 3, 4}, mean1[4] = {0, 1, 0, -1};
  const float vec0[4] = {1, 0, 0, 0}, vec1[4] = {0, 0, 0.5f, 0.5f};
  std::copy(mean0, mean0 + 4, m.means.begin());
  std::copy(mean1, mean1 + 4, m.means.begin() + 4);
  std::copy(vec0, vec0 + 4, m.basis.begin());
  std::copy(vec1, vec1 + 4, m.basis.begin() + 4);
  const CpcaFile f = tiny_file(TransferKind::Diffuse, 1, m);
  Lighting l;
  l.order = 2;
  l.rgb = {1, 0, 0, 0, /*green*/ 0, 1, 0, 0, /*blue*/ 1, 1, 1, 1};
  const ClusterConstants c = prt::render::compute_constants(f, l);
  EXPECT_EQ(c.clusters, 2u);
  EXPECT_EQ(c.terms, 2);
  EXPECT_EQ(c.rows, 1);
  // E[k][i][c]: mean0.l = (1, 2, 10); vec0.l = (1, 0, 1); mean1.l = (0, 1, 0); vec1.l = (0, 0, 1).
  const std::vector<float> expected = {1, 2, 10, 1, 0, 1, 0, 1, 0, 0, 0, 1};
  EXPECT_EQ(c.values, expected);

  std::vector<float> rgb;
  prt::render::vertex_radiance(f, c, Eigen::Vector3d(0, 0, 5), &rgb);
  // Vertex 0: E0 + 2 E1 of cluster 0; vertex 1: cluster 1 with weight 3; vertex 2: weight -1.
  const std::vector<float> radiance = {3, 2, 12, 0, 1, 3, 0, 2, 9};
  EXPECT_EQ(rgb, radiance);
}

TEST(ShadingConstants, TinyExitRgbMatchesHandValues) {
  // D = 3 channels x 4 rows x 4 cols = 48; entry (tc, r, j) at (tc * 4 + r) * 4 + j.
  prt::cpca::Model m = tiny_model(48);
  for (int tc = 0; tc < 3; ++tc)  // cluster 0 mean: (tc + 1) I per channel
    for (int r = 0; r < 4; ++r)
      m.means[static_cast<std::size_t>((tc * 4 + r) * 4 + r)] = float(tc + 1);
  for (int q = 0; q < 16; ++q)
    m.basis[static_cast<std::size_t>(q)] = 1.0f;  // cluster 0: ones, channel 0
  for (int j = 0; j < 4; ++j)  // cluster 1 mean: channel 2, row 3 = (1, 2, 3, 4); vector zero
    m.means[48 + static_cast<std::size_t>((2 * 4 + 3) * 4 + j)] = float(j + 1);
  const CpcaFile f = tiny_file(TransferKind::Exit, 3, m);
  Lighting l;
  l.order = 2;
  l.rgb = {1, 2, 3, 4, /*green*/ 0.5f, 0, 0, -1, /*blue*/ 0, 0, 2, 1};
  const ClusterConstants c = prt::render::compute_constants(f, l);
  EXPECT_EQ(c.clusters, 2u);
  EXPECT_EQ(c.terms, 2);
  EXPECT_EQ(c.rows, 4);
  const std::vector<float> expected = {
      // cluster 0, mean: l_0, 2 l_1, 3 l_2
      1, 2, 3, 4, 1, 0, 0, -2, 0, 0, 6, 3,
      // cluster 0, vector: channel 0 rows all sum(l_0) = 10
      10, 10, 10, 10, 0, 0, 0, 0, 0, 0, 0, 0,
      // cluster 1, mean: channel 2 row 3 = (1, 2, 3, 4) . (0, 0, 2, 1) = 10
      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 10,
      // cluster 1, vector: zero
      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(c.values, expected);

  // Vertex 1 (cluster 1): only blue, 10 y_3(v_local) = 10 sqrt(3 / (4 pi)) x for an eye along
  // +x from the vertex (identity frame).
  std::vector<float> rgb;
  const Eigen::Vector3d eye = f.mesh.positions[1].cast<double>() + Eigen::Vector3d(3, 0, 0);
  prt::render::vertex_radiance(f, c, eye, &rgb);
  const double y1 = std::sqrt(3.0 / (4.0 * std::numbers::pi));
  EXPECT_NEAR(rgb[3], 0.0, 1e-6);
  EXPECT_NEAR(rgb[4], 0.0, 1e-6);
  EXPECT_NEAR(rgb[5], 10.0 * y1, 1e-5);
  // Vertex 0 (cluster 0, weight 2), eye along +z: red = y . (l_0 + 20) with y = (y0, 0, y1, 0)
  // = y0 (1 + 20) + y1 (3 + 20); green = y0 * 1 + y1 * 0; blue = y1 * 6.
  const Eigen::Vector3d eye0 = f.mesh.positions[0].cast<double>() + Eigen::Vector3d(0, 0, 2);
  prt::render::vertex_radiance(f, c, eye0, &rgb);
  const double y0 = 0.5 / std::sqrt(std::numbers::pi);
  EXPECT_NEAR(rgb[0], 21 * y0 + 23 * y1, 1e-5);
  EXPECT_NEAR(rgb[1], y0, 1e-6);
  EXPECT_NEAR(rgb[2], 6 * y1, 1e-5);
}

// ---- Radiance against the direct evaluation ----------------------------------------------------

void expect_matches_direct(const Spec& s, unsigned seed,
                           const prt::render::IncidentLobe* lobe = nullptr) {
  const CpcaFile f = compressed_file(make_bake(s, seed), 3, 2, false);
  const Eigen::Vector3d eyes[] = {{0, 0, 4}, {3, -2, 1}, {-5, 0.5, -2}, {0.2, 6, 0.1}};
  for (unsigned li = 0; li < 3; ++li) {
    const Lighting l = random_lighting(static_cast<int>(s.light_order), seed * 10 + li);
    const ClusterConstants c = prt::render::compute_constants(f, l);
    for (const Eigen::Vector3d& eye : eyes) {
      std::vector<float> rgb;
      prt::render::vertex_radiance(f, c, eye, &rgb, lobe);
      const std::vector<double> want = direct_radiance(f, l, eye, lobe);
      ASSERT_EQ(rgb.size(), want.size());
      for (std::size_t q = 0; q < want.size(); ++q)
        EXPECT_NEAR(rgb[q], want[q], kRadianceTolerance) << "value " << q << " lighting " << li;
    }
  }
}

TEST(ShadingRadiance, DiffuseGreyMatchesReconstruct) {
  expect_matches_direct({TransferKind::Diffuse, 1, 4, 0, 12, 4}, 1);
}
TEST(ShadingRadiance, DiffuseRgbMatchesReconstruct) {
  expect_matches_direct({TransferKind::Diffuse, 3, 3, 0, 12, 4}, 2);
}
TEST(ShadingRadiance, ExitGreyMatchesReconstruct) {
  expect_matches_direct({TransferKind::Exit, 1, 3, 2, 12, 4}, 3);
}
TEST(ShadingRadiance, ExitRgbMatchesReconstruct) {
  expect_matches_direct({TransferKind::Exit, 3, 3, 3, 12, 4}, 4);
}

prt::render::IncidentLobe lobe_of(const std::string& spec, int order, float r, float g, float b) {
  return prt::render::incident_lobe(prt::parse_material(spec, Eigen::Vector3f(r, g, b)), order);
}

TEST(ShadingRadiance, IncidentGreyPhongMatchesReconstruct) {
  const auto lobe = lobe_of("phong:12", 3, 0.8f, 0.5f, 0.25f);
  expect_matches_direct({TransferKind::Incident, 1, 3, 0, 12, 4}, 5, &lobe);
}
TEST(ShadingRadiance, IncidentRgbLambertMatchesReconstruct) {
  const auto lobe = lobe_of("lambert", 4, 0.3f, 0.6f, 0.9f);
  expect_matches_direct({TransferKind::Incident, 3, 4, 0, 12, 4}, 6, &lobe);
}

TEST(ShadingRadiance, ZeroErrorModelMatchesUncompressed) {
  const Spec specs[] = {{TransferKind::Diffuse, 3, 3, 0, 6, 2},
                        {TransferKind::Exit, 3, 2, 3, 6, 2},
                        {TransferKind::Exit, 1, 3, 2, 6, 2},
                        {TransferKind::Incident, 3, 3, 0, 6, 2}};
  unsigned seed = 20;
  for (const Spec& s : specs) {
    const CpcaFile f = compressed_file(make_bake(s, ++seed), s.vertices, 1, true);
    ASSERT_EQ(f.header.squared_error, 0.0);  // one vertex per cluster: x~ = x exactly
    const Lighting l = random_lighting(static_cast<int>(s.light_order), seed);
    const ClusterConstants c = prt::render::compute_constants(f, l);
    const auto lobe = lobe_of("phong:20", static_cast<int>(s.light_order), 0.5f, 0.7f, 0.9f);
    for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(-4, 1, 2)}) {
      std::vector<float> a, b;
      prt::render::vertex_radiance(f, c, eye, &a, &lobe);
      prt::render::vertex_radiance_uncompressed(f, l, eye, &b, &lobe);
      ASSERT_EQ(a.size(), b.size());
      for (std::size_t q = 0; q < a.size(); ++q) EXPECT_NEAR(a[q], b[q], kRadianceTolerance);
    }
  }
}

TEST(ShadingRadiance, EyeOnAVertexUsesTheNormalDirection) {
  const CpcaFile f = compressed_file(make_bake({TransferKind::Exit, 1, 2, 2, 4, 1}, 9), 4, 0, true);
  const Lighting l = random_lighting(2, 9);
  const ClusterConstants c = prt::render::compute_constants(f, l);
  const Eigen::Vector3d eye = f.mesh.positions[0].cast<double>();
  const Eigen::Vector3d above = eye + f.mesh.normals[0].cast<double>();
  std::vector<float> at, normal;
  prt::render::vertex_radiance(f, c, eye, &at);
  prt::render::vertex_radiance(f, c, above, &normal);
  for (std::size_t q = 0; q < 3; ++q) EXPECT_NEAR(at[q], normal[q], kRadianceTolerance);
}

// ---- Rotation ----------------------------------------------------------------------------------

TEST(ShadingRotate, RoundTripIsIdentity) {
  for (int order : {1, 3, 6}) {
    const Lighting l = random_lighting(order, static_cast<unsigned>(order));
    const Eigen::Matrix3d r = random_rotation(static_cast<unsigned>(order) + 40);
    const Lighting back = prt::lighting::rotate(prt::lighting::rotate(l, r), r.transpose());
    EXPECT_EQ(back.order, order);
    ASSERT_EQ(back.rgb.size(), l.rgb.size());
    for (std::size_t q = 0; q < l.rgb.size(); ++q)
      EXPECT_NEAR(back.rgb[q], l.rgb[q], kRotationTolerance);
  }
}

TEST(ShadingRotate, MatchesProjectingTheRotatedFunction) {
  const int order = 4;
  const Lighting l = random_lighting(order, 77);
  const Eigen::Matrix3d r = random_rotation(78);
  const Lighting rotated = prt::lighting::rotate(l, r);
  const std::size_t n = 16;
  for (std::size_t c = 0; c < 3; ++c) {
    const std::vector<double> coeffs(l.rgb.begin() + static_cast<std::ptrdiff_t>(c * n),
                                     l.rgb.begin() + static_cast<std::ptrdiff_t>((c + 1) * n));
    const std::vector<double> want = prt::sh::project(order, [&](const Eigen::Vector3d& s) {
      return prt::sh::reconstruct(order, coeffs.data(), (r.transpose() * s).normalized());
    });
    for (std::size_t j = 0; j < n; ++j)
      EXPECT_NEAR(rotated.rgb[c * n + j], want[j], kRotationTolerance) << "channel " << c;
  }
}

// ---- The default environment -------------------------------------------------------------------

// The documented function (render/cpu/shading.cpp), channel c.
double environment(std::size_t c, const Eigen::Vector3d& s) {
  const double sky[3] = {0.55, 0.65, 0.85}, sun[3] = {0.8, 0.65, 0.45};
  const double h = 0.5 * (1.0 + s.dot(Eigen::Vector3d(0.4, 0.3, 0.85).normalized()));
  return sky[c] * (0.7 + 0.3 * s.z()) + sun[c] * (h * h) * (h * h);
}

std::vector<Eigen::Vector3d> sphere_samples(int count) {
  std::vector<Eigen::Vector3d> out;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {  // Fibonacci sphere plus the poles
    const double z = 1.0 - 2.0 * (i + 0.5) / count, rho = std::sqrt(1.0 - z * z);
    out.emplace_back(rho * std::cos(golden * i), rho * std::sin(golden * i), z);
  }
  out.emplace_back(0, 0, 1);
  out.emplace_back(0, 0, -1);
  out.push_back(-Eigen::Vector3d(0.4, 0.3, 0.85).normalized());  // opposite the sun
  return out;
}

TEST(ShadingEnvironment, NonNegativeAtEveryOrder) {
  const std::vector<Eigen::Vector3d> dirs = sphere_samples(4000);
  for (int order = 1; order <= 9; ++order) {
    const Lighting l = prt::lighting::default_environment(order);
    ASSERT_EQ(l.order, order);
    const std::size_t n = static_cast<std::size_t>(order * order);
    ASSERT_EQ(l.rgb.size(), 3 * n);
    double lowest = 1e300;
    for (std::size_t c = 0; c < 3; ++c) {
      const std::vector<double> coeffs(l.rgb.begin() + static_cast<std::ptrdiff_t>(c * n),
                                       l.rgb.begin() + static_cast<std::ptrdiff_t>((c + 1) * n));
      for (const Eigen::Vector3d& s : dirs)
        lowest = std::min(lowest, prt::sh::reconstruct(order, coeffs.data(), s));
    }
    EXPECT_GE(lowest, 0.0) << "order " << order;
  }
}

TEST(ShadingEnvironment, ProjectionMatchesQuadratureAtOrder8) {
  const int order = 8;
  const Lighting l = prt::lighting::default_environment(order);
  const std::size_t n = 64;
  for (std::size_t c = 0; c < 3; ++c) {
    const std::vector<double> want = prt::sh::project(
        order, [c](const Eigen::Vector3d& s) { return environment(c, s); }, 40);
    for (std::size_t j = 0; j < n; ++j) {
      EXPECT_NEAR(l.rgb[c * n + j], want[j], 1e-6) << "channel " << c << " coefficient " << j;
      if (prt::sh::band_of(static_cast<int>(j)) >= 5) {
        EXPECT_NEAR(l.rgb[c * n + j], 0.0, 1e-6);
      }
    }
    // Band-limited (band 4): the order-8 sum is the function itself.
    const std::vector<double> coeffs(l.rgb.begin() + static_cast<std::ptrdiff_t>(c * n),
                                     l.rgb.begin() + static_cast<std::ptrdiff_t>((c + 1) * n));
    for (const Eigen::Vector3d& s : sphere_samples(200))
      EXPECT_NEAR(prt::sh::reconstruct(order, coeffs.data(), s), environment(c, s), 1e-5);
  }
  // Brighter towards +z.
  EXPECT_GT(environment(2, Eigen::Vector3d::UnitZ()), environment(2, -Eigen::Vector3d::UnitZ()));
}

// ---- Errors ------------------------------------------------------------------------------------

TEST(ShadingErrors, WrongLightingOrder) {
  const CpcaFile f =
      compressed_file(make_bake({TransferKind::Diffuse, 1, 3, 0, 6, 2}, 50), 2, 1, true);
  const Lighting l = random_lighting(4, 1);
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::compute_constants(f, l); }, "lighting", "order 4");
  expect_input_error(
      [&] {
        prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb);
      },
      "lighting", "light order 3");
}

TEST(ShadingErrors, WrongLightingSize) {
  const CpcaFile f =
      compressed_file(make_bake({TransferKind::Exit, 3, 2, 2, 6, 2}, 51), 2, 1, true);
  Lighting l = random_lighting(2, 1);
  l.rgb.pop_back();
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::compute_constants(f, l); }, "lighting", "11 coefficients");
  expect_input_error(
      [&] {
        prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb);
      },
      "lighting", "needs 12");
  expect_input_error([&] { prt::lighting::rotate(l, Eigen::Matrix3d::Identity()); }, "lighting",
                     "needs 12");
  Lighting empty;
  expect_input_error([&] { prt::lighting::rotate(empty, Eigen::Matrix3d::Identity()); }, "lighting",
                     "order 0");
  expect_input_error([] { prt::lighting::default_environment(0); }, "lighting", "order 0");
}

// An incident file is rendered with a lobe of its light order: without one, or with one of
// another order, the caller has a bug.
TEST(ShadingErrors, IncidentFileNeedsALobeOfItsOrder) {
  const CpcaFile f =
      compressed_file(make_bake({TransferKind::Incident, 1, 2, 0, 6, 2}, 52), 2, 1, true);
  const Lighting l = random_lighting(2, 1);
  const ClusterConstants c = prt::render::compute_constants(f, l);
  std::vector<float> rgb;
  expect_internal_error(
      [&] {
        prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb);
      },
      "lobe");
  expect_internal_error([&] { prt::render::vertex_radiance(f, c, {0, 0, 1}, &rgb); }, "lobe");
  const auto wrong = lobe_of("lambert", 3, 1, 1, 1);
  expect_internal_error(
      [&] {
        prt::render::vertex_radiance(f, c, {0, 0, 1}, &rgb, &wrong);
      },
      "light order 2");
  const auto right = lobe_of("lambert", 2, 1, 1, 1);
  prt::render::vertex_radiance(f, c, {0, 0, 1}, &rgb, &right);
  EXPECT_EQ(rgb.size(), 18u);
}

TEST(ShadingErrors, MissingReference) {
  const CpcaFile f =
      compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 53), 2, 1, false);
  const Lighting l = random_lighting(2, 1);
  std::vector<float> rgb;
  expect_input_error(
      [&] {
        prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb);
      },
      "cpca", "--keep-uncompressed");
}

TEST(ShadingErrors, ConstantsOfAnotherFileAreAnInternalError) {
  const CpcaFile f =
      compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 54), 3, 1, false);
  const CpcaFile g =
      compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 55), 2, 1, false);
  const ClusterConstants c = prt::render::compute_constants(g, random_lighting(2, 1));
  std::vector<float> rgb;
  expect_internal_error(
      [&] {
        prt::render::vertex_radiance(f, c, {0, 0, 1}, &rgb);
      },
      "vertex_radiance");
}

// ---- Cluster constants against the plain double loop ------------------------------------------

// The definition of render/cpu/shading.h written as the plain triple loop (the implementation before
// it used Eigen products), in double.
std::vector<double> naive_constants(const CpcaFile& f, const Lighting& l) {
  const auto& h = f.header;
  const auto& m = f.model;
  const std::size_t rows = h.rows(), cols = h.cols(), d = h.dims();
  const std::size_t stride = static_cast<std::size_t>(m.max_pca), terms = stride + 1;
  std::vector<double> out(m.clusters * terms * 3 * rows, 0.0);
  for (std::size_t k = 0; k < m.clusters; ++k)
    for (std::size_t i = 0; i <= static_cast<std::size_t>(m.pca_count[k]) && i < terms; ++i) {
      const float* b = i == 0 ? &m.means[k * d] : &m.basis[(k * stride + i - 1) * d];
      for (std::size_t c = 0; c < 3; ++c) {
        const float* bc = b + (h.channels == 3 ? c : 0) * rows * cols;
        for (std::size_t r = 0; r < rows; ++r) {
          double sum = 0;
          for (std::size_t j = 0; j < cols; ++j)
            sum += double{bc[r * cols + j]} * double{l.rgb[c * cols + j]};
          out[((k * terms + i) * 3 + c) * rows + r] = sum;
        }
      }
    }
  return out;
}

// A glossy file of `clusters` clusters (two vertices each) with max_pca PCA vectors, random
// means, basis and weights in [-1, 1], built without compressing (the model is what matters).
CpcaFile glossy_model_file(std::uint32_t channels, std::uint32_t order, std::size_t clusters,
                           int max_pca, unsigned seed) {
  const std::uint32_t v = static_cast<std::uint32_t>(2 * clusters);
  const BakeFile bake = make_bake({TransferKind::Exit, channels, order, order, v, 2}, seed);
  const std::size_t d = std::size_t{channels} * order * order * order * order;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  prt::cpca::Model m;
  m.points = v;
  m.dims = d;
  m.clusters = clusters;
  m.max_pca = max_pca;
  m.pca_count.assign(clusters, max_pca);
  m.means.resize(clusters * d);
  m.basis.resize(clusters * static_cast<std::size_t>(max_pca) * d);
  m.weights.resize(std::size_t{v} * static_cast<std::size_t>(max_pca));
  for (float& x : m.means) x = u(rng);
  for (float& x : m.basis) x = u(rng);
  for (float& x : m.weights) x = u(rng);
  for (std::uint32_t p = 0; p < v; ++p)
    m.assignment.push_back(static_cast<std::uint32_t>(p % clusters));
  return prt::make_cpca_file(bake, m, prt::cpca::Stats{}, prt::cpca::Options{}, false);
}

// Float constants against the double loop: entries are sums of N_l products of values in
// [-1, 1] (|E| <= 25), rounded once to float: 2^-24 * 25 = 1.5e-6; the Eigen kernel's other
// summation order in double adds ~1e-14.
constexpr double kConstantsTolerance = 2e-6;

TEST(ShadingConstants, MatchTheDoubleLoopForGreyAndRgbGlossyFiles) {
  for (const std::uint32_t channels : {1u, 3u}) {
    CpcaFile f = glossy_model_file(channels, 5, 4, 3, 60 + channels);
    // Cluster 2 uses fewer vectors than max_pca: its later terms must come out zero even though
    // its basis rows there are not (the constants read only n'_k vectors).
    f.model.pca_count[2] = 1;
    f.model.pca_count[3] = 0;
    const Lighting l = random_lighting(5, channels);
    const ClusterConstants c = prt::render::compute_constants(f, l);
    const std::vector<double> want = naive_constants(f, l);
    ASSERT_EQ(c.values.size(), want.size());
    for (std::size_t q = 0; q < want.size(); ++q)
      ASSERT_NEAR(c.values[q], want[q], kConstantsTolerance) << "value " << q;
    // Cluster 2, terms 2 and 3; cluster 3, terms 1..3: zero.
    const std::size_t block = 3 * 25;
    for (std::size_t q = (2 * 4 + 2) * block; q < (2 * 4 + 4) * block; ++q)
      EXPECT_EQ(c.values[q], 0.0f);
    for (std::size_t q = (3 * 4 + 1) * block; q < (3 * 4 + 4) * block; ++q)
      EXPECT_EQ(c.values[q], 0.0f);
  }
}

// Timing of compute_constants for the size named in the brief: 256 clusters, max_pca 8, one
// transfer channel, 25 x 25, three light channels (4.3 M multiply-adds). A timing (ctest label
// "timing"): ctest -L timing, or shading_test --gtest_filter='*Timing*'.
TEST(ShadingConstants, Timing) {
  const CpcaFile f = glossy_model_file(1, 5, 256, 8, 90);
  const Lighting l = random_lighting(5, 91);
  using Clock = std::chrono::steady_clock;
  auto best_of = [](int runs, const auto& fn) {
    double best = 1e300;
    for (int r = 0; r < runs; ++r) {
      const auto t0 = Clock::now();
      fn();
      best = std::min(best, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    return best;
  };
  volatile float sink = 0;
  const double fast = best_of(50, [&] { sink = prt::render::compute_constants(f, l).values[7]; });
  const double naive = best_of(20, [&] { sink = static_cast<float>(naive_constants(f, l)[7]); });
  std::printf("compute_constants: %.3f ms (best of 50); plain double loop: %.3f ms (best of 20)\n",
              fast, naive);
  EXPECT_LT(fast, 3.0);
}

// ---- Unshadowed transfer -----------------------------------------------------------------------

// Light-side tolerance of local_operator and the LS projection: P_l A = I to rounding up to
// order 5, Phong operators accurate to 5e-8 per entry (host/core/brdf.h); radiance values here are
// O(10) and rounded to float once (1e-6): 1e-5 covers both with margin.
constexpr double kUnshadowedTolerance = 1e-5;

std::string albedo_json(double r, double g, double b) {
  return "{\"albedo\": [" + std::to_string(r) + ", " + std::to_string(g) + ", " +
         std::to_string(b) + "], \"rays\": 64}";
}

// A bake with random frames and positions, the given material and albedo, and a transfer
// that is zero (make_cpca_file only needs its size) unless filled by reference_transfer.
BakeFile unshadowed_bake(TransferKind kind, std::uint32_t channels, std::uint32_t light_order,
                         std::uint32_t exit_order, std::uint32_t vertices,
                         const std::string& material, const std::string& options_json,
                         unsigned seed) {
  BakeFile b = random_bake({.kind = kind,
                            .channels = channels,
                            .light_order = light_order,
                            .exit_order = exit_order,
                            .vertices = vertices,
                            .triangles = 2,
                            .range = 1.0f,
                            .random_triangles = false,
                            .rays = 64,
                            .bounces = 0,
                            .shadows = false,
                            .options_json = options_json},
                           seed);
  b.header.material = material;
  b.header.projection = "ls";
  std::fill(b.transfer.begin(), b.transfer.end(), 0.0f);
  return b;
}

CpcaFile file_of(const BakeFile& b, bool reference) { return compressed_file(b, 2, 0, reference); }

// The bake's convention (host/bake/bake.h) with V = 1 applied by hand: every row of the local
// transfer rotated into the world frame, r <- Rot(F_p) r, times the albedo of each channel.
void fill_reference_transfer(const prt::render::UnshadowedTransfer& t, BakeFile* b) {
  const auto& h = b->header;
  const std::size_t rows = h.rows(), cols = h.cols();
  for (std::size_t p = 0; p < h.vertices; ++p) {
    Eigen::Matrix3d frame;
    frame << b->mesh.tangents[p].cast<double>(), b->mesh.bitangents[p].cast<double>(),
        b->mesh.normals[p].cast<double>();
    // Float frames are orthonormal to ~1e-6 only: the nearest rotation (polar factor), which
    // differs from the renderer's Gram-Schmidt by that much (radiance changes ~1e-6).
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(frame, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const prt::sh::Rotation rot(t.light_order, svd.matrixU() * svd.matrixV().transpose());
    for (std::size_t r = 0; r < rows; ++r) {
      const std::vector<double> local(
          t.local.begin() + static_cast<std::ptrdiff_t>(r * cols),
          t.local.begin() + static_cast<std::ptrdiff_t>((r + 1) * cols));
      const std::vector<double> global = rot.apply(local);
      for (std::size_t c = 0; c < h.channels; ++c)
        for (std::size_t j = 0; j < cols; ++j)
          b->transfer[((p * h.channels + c) * rows + r) * cols + j] =
              static_cast<float>(t.albedo[c] * global[j]);
    }
  }
}

// Lighting whose channel c is the constant k_c (coefficient 0 = k_c 2 sqrt(pi)).
Lighting constant_lighting(int order, const double k[3]) {
  Lighting l;
  l.order = order;
  const std::size_t n = static_cast<std::size_t>(order * order);
  l.rgb.assign(3 * n, 0.0f);
  for (std::size_t c = 0; c < 3; ++c)
    l.rgb[c * n] = static_cast<float>(k[c] * 2.0 * std::sqrt(std::numbers::pi));
  return l;
}

// Lighting whose channel c is L_c(s) = a_c . s: y_1,-1 = k y, y_1,0 = k z, y_1,1 = k x with
// k = sqrt(3 / (4 pi)), so the coefficients are a_c / k in the order (y, z, x).
Lighting linear_lighting(int order, const Eigen::Vector3d a[3]) {
  Lighting l;
  l.order = order;
  const std::size_t n = static_cast<std::size_t>(order * order);
  l.rgb.assign(3 * n, 0.0f);
  const double k = std::sqrt(3.0 / (4.0 * std::numbers::pi));
  for (std::size_t c = 0; c < 3; ++c) {
    l.rgb[c * n + 1] = static_cast<float>(a[c].y() / k);
    l.rgb[c * n + 2] = static_cast<float>(a[c].z() / k);
    l.rgb[c * n + 3] = static_cast<float>(a[c].x() / k);
  }
  return l;
}

TEST(ShadingUnshadowed, DiffuseTransferIsTheClampedCosineOverPi) {
  const CpcaFile f = file_of(
      unshadowed_bake(TransferKind::Diffuse, 3, 4, 0, 6, "lambert", albedo_json(0.25, 0.5, 1), 1),
      false);
  const prt::render::UnshadowedTransfer t = prt::render::unshadowed_transfer(f);
  EXPECT_EQ(t.kind, TransferKind::Diffuse);
  EXPECT_EQ(t.light_order, 4);
  EXPECT_EQ(t.exit_order, 0);
  EXPECT_EQ(t.albedo[0], 0.25);
  EXPECT_EQ(t.albedo[1], 0.5);
  EXPECT_EQ(t.albedo[2], 1.0);
  ASSERT_EQ(t.local.size(), 16u);
  const double pi = std::numbers::pi;
  // (1/pi) z_l on m = 0: z_0 = sqrt(pi)/2, z_1 = sqrt(pi/3), z_2 = sqrt(5 pi)/8, z_3 = 0.
  for (std::size_t j = 0; j < 16; ++j) {
    double want = 0;
    if (j == 0) want = std::sqrt(pi) / 2 / pi;
    if (j == 2) want = std::sqrt(pi / 3) / pi;
    if (j == 6) want = std::sqrt(5 * pi) / 8 / pi;
    EXPECT_NEAR(t.local[j], want, 1e-15) << "coefficient " << j;
  }
  // No albedo in the options: unit albedo.
  const CpcaFile g =
      file_of(unshadowed_bake(TransferKind::Diffuse, 1, 2, 0, 6, "lambert", "{}", 2), false);
  const prt::render::UnshadowedTransfer tg = prt::render::unshadowed_transfer(g);
  EXPECT_EQ(tg.albedo[0], 1.0);
  EXPECT_EQ(tg.albedo[1], 1.0);
  EXPECT_EQ(tg.albedo[2], 1.0);
}

TEST(ShadingUnshadowed, DiffuseUnderConstantLightIsTheAlbedo) {
  const CpcaFile f = file_of(
      unshadowed_bake(TransferKind::Diffuse, 3, 3, 0, 16, "lambert", albedo_json(0.2, 0.5, 0.9), 3),
      false);
  const auto t = prt::render::unshadowed_transfer(f);
  const double k[3] = {2.0, 1.0, 0.5};
  std::vector<float> rgb;
  prt::render::vertex_radiance_unshadowed(f, t, constant_lighting(3, k), {1, 2, 3}, &rgb);
  ASSERT_EQ(rgb.size(), 48u);
  const double albedo[3] = {0.2, 0.5, 0.9};
  for (std::size_t p = 0; p < 16; ++p)
    for (std::size_t c = 0; c < 3; ++c)
      EXPECT_NEAR(rgb[3 * p + c], albedo[c] * k[c], kUnshadowedTolerance) << "vertex " << p;
}

TEST(ShadingUnshadowed, DiffuseUnderLinearLightIsTwoThirdsADotN) {
  // E(n) = int_H (a . s)(n . s) ds = (2 pi / 3) a . n, radiance albedo E / pi.
  const CpcaFile f = file_of(
      unshadowed_bake(TransferKind::Diffuse, 3, 4, 0, 16, "lambert", albedo_json(0.2, 0.5, 0.9), 4),
      false);
  const auto t = prt::render::unshadowed_transfer(f);
  const Eigen::Vector3d a[3] = {{1, 0, 0}, {0.3, -0.7, 0.2}, {0, 0, 2}};
  std::vector<float> rgb;
  prt::render::vertex_radiance_unshadowed(f, t, linear_lighting(4, a), {0, 0, 0}, &rgb);
  const double albedo[3] = {0.2, 0.5, 0.9};
  for (std::size_t p = 0; p < 16; ++p) {
    const Eigen::Vector3d n = f.mesh.normals[p].cast<double>();
    for (std::size_t c = 0; c < 3; ++c)
      EXPECT_NEAR(rgb[3 * p + c], albedo[c] * 2.0 / 3.0 * a[c].dot(n), kUnshadowedTolerance)
          << "vertex " << p << " channel " << c;
  }
}

// The closed forms against vertex_radiance_uncompressed of a file whose reference transfer was
// built by hand with the bake's convention (rows rotated into the world frame, host/bake/bake.h):
// checks the frame direction of the rotation and the albedo per channel. 1100 vertices: above
// two threads' minimum share, so the parallel split is exercised.
void expect_matches_reference(TransferKind kind, std::uint32_t channels, std::uint32_t light,
                              std::uint32_t exit, const std::string& material, double r, double g,
                              double b, unsigned seed) {
  BakeFile bake =
      unshadowed_bake(kind, channels, light, exit, 1100, material, albedo_json(r, g, b), seed);
  const auto t = prt::render::unshadowed_transfer(file_of(bake, false));
  fill_reference_transfer(t, &bake);
  const CpcaFile f = file_of(bake, true);
  const Lighting l = random_lighting(static_cast<int>(light), seed);
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 4), Eigen::Vector3d(-3, 2, -1)}) {
    std::vector<float> got, want;
    prt::render::vertex_radiance_unshadowed(f, t, l, eye, &got);
    prt::render::vertex_radiance_uncompressed(f, l, eye, &want);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t q = 0; q < want.size(); ++q)
      ASSERT_NEAR(got[q], want[q], kUnshadowedTolerance) << material << " value " << q;
  }
}

TEST(ShadingUnshadowed, DiffuseMatchesHandBuiltReference) {
  expect_matches_reference(TransferKind::Diffuse, 3, 4, 0, "lambert", 0.2, 0.5, 0.9, 11);
}
TEST(ShadingUnshadowed, PhongExitMatchesHandBuiltReference) {
  expect_matches_reference(TransferKind::Exit, 1, 3, 4, "phong:12", 0.7, 0.7, 0.7, 12);
}
TEST(ShadingUnshadowed, WardExitRgbMatchesHandBuiltReference) {
  expect_matches_reference(TransferKind::Exit, 3, 3, 3, "ward:0.3", 0.9, 0.4, 0.1, 13);
}

TEST(ShadingUnshadowed, LambertExitIsTheDiffuseValueFromEveryView) {
  const std::string json = albedo_json(0.3, 0.6, 0.8);
  const CpcaFile exit =
      file_of(unshadowed_bake(TransferKind::Exit, 3, 3, 3, 10, "lambert", json, 21), false);
  const CpcaFile diffuse =
      file_of(unshadowed_bake(TransferKind::Diffuse, 3, 3, 0, 10, "lambert", json, 21), false);
  ASSERT_EQ(exit.mesh.normals, diffuse.mesh.normals);  // same generator stream: same mesh
  const auto te = prt::render::unshadowed_transfer(exit);
  const auto td = prt::render::unshadowed_transfer(diffuse);
  const Lighting l = random_lighting(3, 21);
  std::vector<float> want;
  prt::render::vertex_radiance_unshadowed(diffuse, td, l, {0, 0, 0}, &want);
  for (const Eigen::Vector3d& eye :
       {Eigen::Vector3d(0, 0, 5), Eigen::Vector3d(4, -1, 0.5), Eigen::Vector3d(-2, -6, -3)}) {
    std::vector<float> got;
    prt::render::vertex_radiance_unshadowed(exit, te, l, eye, &got);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t q = 0; q < want.size(); ++q)
      EXPECT_NEAR(got[q], want[q], kUnshadowedTolerance) << "value " << q;
  }
}

// The local side and the view side checked independently: y(v_local) . (P_r B l_local) with
// B = brdf_operator, P_r the LS projection and l_local = Rot(F^T) l (three rotations, as
// documented), against the implementation's C G with one rotation of M^T y. At exit order <= 5
// C G = P_r B P_l A = P_r B (host/core/brdf.h).
TEST(ShadingUnshadowed, PhongExitIsTheProjectedBrdfOperator) {
  const int light = 3, exit_order = 5;
  const double albedo[3] = {0.9, 0.6, 0.3};
  const CpcaFile f = file_of(unshadowed_bake(TransferKind::Exit, 3, light, exit_order, 8, "phong:8",
                                             albedo_json(0.9, 0.6, 0.3), 31),
                             false);
  const auto t = prt::render::unshadowed_transfer(f);
  const prt::Material mat = prt::parse_material("phong:8", Eigen::Vector3f::Ones());
  const Eigen::MatrixXd pb = prt::projection_operator(prt::Projection::LeastSquares, exit_order) *
                             prt::brdf_operator(mat, exit_order, light);
  const Lighting l = random_lighting(light, 31);
  const Eigen::Vector3d eye(0.5, -1, 6);
  std::vector<float> got;
  prt::render::vertex_radiance_unshadowed(f, t, l, eye, &got);
  double worst_truncation = 0;
  for (std::size_t p = 0; p < 8; ++p) {
    Eigen::Matrix3d frame;
    frame << f.mesh.tangents[p].cast<double>(), f.mesh.bitangents[p].cast<double>(),
        f.mesh.normals[p].cast<double>();
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(frame, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const prt::sh::Rotation to_local(light,
                                     (svd.matrixU() * svd.matrixV().transpose()).transpose());
    Eigen::Vector3d v =
        (frame.transpose() * (eye - f.mesh.positions[p].cast<double>()).normalized()).normalized();
    if (v.z() < 0) v = Eigen::Vector3d(v.x(), v.y(), 0).normalized();  // the horizon rule
    const std::vector<double> y = prt::sh::evaluate(exit_order, v);
    const Eigen::Map<const Eigen::VectorXd> yv(y.data(), 25);
    for (std::size_t c = 0; c < 3; ++c) {
      const std::vector<double> lc(l.rgb.begin() + static_cast<std::ptrdiff_t>(9 * c),
                                   l.rgb.begin() + static_cast<std::ptrdiff_t>(9 * c + 9));
      const std::vector<double> ll = to_local.apply(lc);
      const Eigen::Map<const Eigen::VectorXd> lv(ll.data(), 9);
      const double want = albedo[c] * yv.dot(pb * lv);
      EXPECT_NEAR(got[3 * p + c], want, kUnshadowedTolerance) << "vertex " << p << " channel " << c;
      // Against the exact exit radiance g(v) . l_local (no exit truncation), when v is above
      // the horizon: the order-5 fit of a Phong-8 lobe's exit radiance.
      if (v.z() > 0.2) {
        const double exact = albedo[c] * prt::brdf_light_row(mat, v, light).dot(lv);
        worst_truncation = std::max(worst_truncation, std::abs(got[3 * p + c] - exact));
      }
    }
  }
  // Exit-order truncation of an order-3 light through a Phong-8 lobe at exit order 5, views
  // within 11.5 degrees of the horizon (v_z <= 0.2) excluded: measured 4.5e-4 for these vertices and lighting
  // (values O(1)); the bound leaves a factor 4. A wrong frame or a missing Gram factor gives
  // errors O(0.1) to O(1).
  constexpr double kPhongTruncation = 2e-3;
  EXPECT_LT(worst_truncation, kPhongTruncation);
}

// Views below a vertex's horizon (silhouettes, where the interpolated normal turns away from the
// eye) are evaluated at the horizon, in the same azimuth: the exit fit is constrained over the
// upper hemisphere only, and below it the order-8 fit of a Phong-16 lobe under constant light
// swings far from the horizon's value (the thin dark rims of glossy silhouettes).
TEST(ShadingUnshadowed, ViewsBelowTheHorizonAreEvaluatedAtTheHorizon) {
  const int order = 8;
  const CpcaFile f = file_of(unshadowed_bake(TransferKind::Exit, 1, order, order, 4, "phong:16",
                                             albedo_json(0.8, 0.8, 0.8), 51),
                             false);
  const auto t = prt::render::unshadowed_transfer(f);
  const double k[3] = {1.0, 1.0, 1.0};
  const Lighting l = constant_lighting(order, k);
  const std::size_t p = 0;
  Eigen::Matrix3d frame;
  frame << f.mesh.tangents[p].cast<double>(), f.mesh.bitangents[p].cast<double>(),
      f.mesh.normals[p].cast<double>();
  const Eigen::Vector3d x = f.mesh.positions[p].cast<double>();
  auto radiance_at = [&](double vz) {  // local view (sqrt(1 - vz^2), 0, vz), azimuth 0
    const Eigen::Vector3d v(std::sqrt(1.0 - vz * vz), 0.0, vz);
    std::vector<float> rgb;
    prt::render::vertex_radiance_unshadowed(f, t, l, x + 3.0 * (frame * v), &rgb);
    return static_cast<double>(rgb[3 * p]);
  };
  const double horizon = radiance_at(0.0);
  EXPECT_GT(horizon, 0.0);
  for (double vz : {-0.05, -0.2, -0.5, -0.9})
    EXPECT_NEAR(radiance_at(vz), horizon, kUnshadowedTolerance) << "v_z " << vz;
  // Above the horizon nothing changes: the value moves with the view.
  EXPECT_GT(std::abs(radiance_at(0.5) - horizon), 100 * kUnshadowedTolerance);
  // Straight below the vertex (no azimuth): a horizon direction, still the lobe's value there
  // for this isotropic lobe under constant light.
  std::vector<float> rgb;
  prt::render::vertex_radiance_unshadowed(f, t, l, x - 3.0 * frame.col(2), &rgb);
  EXPECT_NEAR(rgb[3 * p], horizon, 1e-3 * horizon + kUnshadowedTolerance);
}

// Incident: T_local = A, the plain hemisphere Gram matrix (the bake's direct term with V = 1),
// unit albedo (the lobe carries it).
TEST(ShadingUnshadowed, IncidentTransferIsThePlainHemisphereGram) {
  const CpcaFile f = file_of(unshadowed_bake(TransferKind::Incident, 1, 3, 0, 6, "phong:8",
                                             albedo_json(0.2, 0.4, 0.6), 41),
                             false);
  const prt::render::UnshadowedTransfer t = prt::render::unshadowed_transfer(f);
  EXPECT_EQ(t.kind, TransferKind::Incident);
  EXPECT_EQ(t.light_order, 3);
  EXPECT_EQ(t.exit_order, 0);
  EXPECT_EQ(t.albedo[0], 1.0);
  ASSERT_EQ(t.local.size(), 81u);
  const Eigen::MatrixXd a = prt::sh::hemisphere_gram(3);
  for (int r = 0; r < 9; ++r)
    for (int j = 0; j < 9; ++j) EXPECT_EQ(t.local[static_cast<std::size_t>(r * 9 + j)], a(r, j));
  // A_00 = int_H y_0^2 = 1/2.
  EXPECT_NEAR(t.local[0], 0.5, 1e-15);
}

void expect_incident_matches_reference(std::uint32_t channels, std::uint32_t light,
                                       const std::string& lobe_spec, unsigned seed) {
  BakeFile bake = unshadowed_bake(TransferKind::Incident, channels, light, 0, 1100, "lambert",
                                  albedo_json(0.9, 0.5, 0.2), seed);
  const auto t = prt::render::unshadowed_transfer(file_of(bake, false));
  fill_reference_transfer(t, &bake);
  const CpcaFile f = file_of(bake, true);
  const auto lobe = lobe_of(lobe_spec, static_cast<int>(light), 0.9f, 0.5f, 0.2f);
  const Lighting l = random_lighting(static_cast<int>(light), seed);
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 4), Eigen::Vector3d(-3, 2, -1)}) {
    std::vector<float> got, want;
    prt::render::vertex_radiance_unshadowed(f, t, l, eye, &got, &lobe);
    prt::render::vertex_radiance_uncompressed(f, l, eye, &want, &lobe);
    ASSERT_EQ(got.size(), want.size());
    double largest = 0;
    for (std::size_t q = 0; q < want.size(); ++q) {
      largest = std::max(largest, double{std::abs(want[q])});
      ASSERT_NEAR(got[q], want[q], kUnshadowedTolerance) << lobe_spec << " value " << q;
    }
    EXPECT_GT(largest, 0.1);
  }
}

TEST(ShadingUnshadowed, IncidentPhongMatchesHandBuiltReference) {
  expect_incident_matches_reference(1, 4, "phong:10", 45);
}
TEST(ShadingUnshadowed, IncidentLambertRgbMatchesHandBuiltReference) {
  expect_incident_matches_reference(3, 3, "lambert", 46);
}

// ---- The run-time material of incident files ---------------------------------------------------

TEST(ShadingIncidentMaterial, DefaultIsTheBakesMaterialWithTheFilesAlbedo) {
  const CpcaFile f = file_of(unshadowed_bake(TransferKind::Incident, 1, 2, 0, 6, "phong:16",
                                             albedo_json(0.25, 0.5, 0.75), 47),
                             false);
  const prt::Material d = prt::render::incident_material(f, "");
  EXPECT_EQ(d.kind, prt::Material::Kind::Phong);
  EXPECT_EQ(d.exponent, 16.0);
  EXPECT_EQ(d.albedo, Eigen::Vector3f(0.25f, 0.5f, 0.75f));
  const prt::Material l = prt::render::incident_material(f, "lambert");
  EXPECT_EQ(l.kind, prt::Material::Kind::Lambert);
  EXPECT_EQ(l.albedo, Eigen::Vector3f(0.25f, 0.5f, 0.75f));
  const prt::Material p = prt::render::incident_material(f, "phong:3.5");
  EXPECT_EQ(p.exponent, 3.5);
}

TEST(ShadingIncidentMaterial, OtherKindsWardAndBadSpecsAreRefused) {
  const CpcaFile exit =
      file_of(unshadowed_bake(TransferKind::Exit, 1, 2, 2, 6, "phong:16", "{}", 48), false);
  expect_input_error([&] { prt::render::incident_material(exit, "lambert"); }, "material",
                     "exit transfer, whose material (phong:16)");
  expect_input_error([&] { prt::render::incident_material(exit, ""); }, "material",
                     "transferred-incident");
  const CpcaFile incident =
      file_of(unshadowed_bake(TransferKind::Incident, 1, 2, 0, 6, "phong:16", "{}", 49), false);
  expect_input_error([&] { prt::render::incident_material(incident, "ward:0.3"); }, "material",
                     "zonal");
  expect_input_error([&] { prt::render::incident_material(incident, "phong:"); }, "material",
                     "phong:");
  const CpcaFile ward =
      file_of(unshadowed_bake(TransferKind::Incident, 1, 2, 0, 6, "ward:0.2", "{}", 50), false);
  expect_input_error([&] { prt::render::incident_material(ward, ""); }, "material",
                     "ward:0.2 is not a zonal lobe");
  const CpcaFile bad =
      file_of(unshadowed_bake(TransferKind::Incident, 1, 2, 0, 6, "glossy", "{}", 51), false);
  expect_input_error([&] { prt::render::incident_material(bad, ""); }, "cpca",
                     "material ('glossy')");
}

TEST(ShadingUnshadowed, BadHeaderFieldsAreRefusedNamingTheField) {
  const struct {
    std::string material, projection, json, needle;
  } cases[] = {
      {"glossy", "ls", "{}", "material ('glossy')"},
      {"phong:0", "ls", "{}", "material"},
      {"lambert:0.8", "ls", "{}", "material"},
      {"phong:8", "fancy", "{}", "projection"},
      {"lambert", "ls", "{\"albedo\": [2, 0, 0]}", "albedo"},
      {"lambert", "ls", "{\"albedo\": [0.5, 0.5]}", "albedo"},
      {"lambert", "ls", "{\"albedo\": \"grey\"}", "albedo"},
      {"lambert", "ls", "not json", "bake_options_json"},
  };
  for (const auto& c : cases) {
    BakeFile b = unshadowed_bake(TransferKind::Exit, 1, 2, 2, 6, c.material, c.json, 42);
    b.header.projection = c.projection;
    const CpcaFile f = file_of(b, false);
    expect_input_error([&] { prt::render::unshadowed_transfer(f); }, "cpca", c.needle);
  }
}

TEST(ShadingUnshadowed, LightingIsChecked) {
  const CpcaFile f =
      file_of(unshadowed_bake(TransferKind::Exit, 1, 3, 2, 6, "phong:4", "{}", 43), false);
  const auto t = prt::render::unshadowed_transfer(f);
  std::vector<float> rgb;
  expect_input_error(
      [&] {
        prt::render::vertex_radiance_unshadowed(f, t, random_lighting(2, 1), {0, 0, 1}, &rgb);
      },
      "lighting", "order 2");
  Lighting l = random_lighting(3, 1);
  l.rgb.pop_back();
  expect_input_error(
      [&] {
        prt::render::vertex_radiance_unshadowed(f, t, l, {0, 0, 1}, &rgb);
      },
      "lighting", "needs 27");
  // A transfer of another file is a bug of the caller.
  const CpcaFile g =
      file_of(unshadowed_bake(TransferKind::Exit, 1, 3, 3, 6, "phong:4", "{}", 44), false);
  expect_internal_error(
      [&] {
        prt::render::vertex_radiance_unshadowed(g, t, random_lighting(3, 1), {0, 0, 1}, &rgb);
      },
      "check failed");
}

}  // namespace
