// Tests for render/shading.h: cluster constants of a hand-built tiny file against hand-computed
// values (diffuse grey and exit RGB), per-vertex radiance against a direct evaluation from
// cpca::reconstruct for diffuse and exit files, compressed versus uncompressed radiance for a
// zero-error model, lighting rotation (round trip and against projecting the rotated function),
// the default environment (non-negative, exact projection), and every InputError and
// InternalError case. Files are built in memory (BakeFile by hand, then a model, then
// make_cpca_file); nothing is written to disk.
#include "render/shading.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "host/bake_file.h"
#include "host/cpca.h"
#include "host/cpca_file.h"
#include "host/error.h"
#include "host/sh.h"
#include "host/sh_projection.h"
#include "host/sh_rotation.h"
#include "tests/test_bake.h"
#include "tests/test_support.h"

namespace {

using prt::BakeFile;
using prt::CpcaFile;
using prt::TransferKind;
using prt::render::ClusterConstants;
using prt::render::Lighting;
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
  return random_bake({.kind = s.kind, .channels = s.channels, .light_order = s.light_order,
                      .exit_order = s.exit_order, .vertices = s.vertices, .triangles = s.triangles,
                      .range = 1.0f, .random_triangles = false, .rays = 64, .bounces = 0},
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
// M_p^{tc} l_c and (exit) its dot product with y(F_p^T normalize(eye - x_p)); all in double.
std::vector<double> direct_radiance(const CpcaFile& f, const Lighting& l,
                                    const Eigen::Vector3d& eye) {
  const auto& h = f.header;
  const std::size_t rows = h.rows(), cols = h.cols(), d = h.dims();
  std::vector<double> out(3 * std::size_t{h.vertices});
  std::vector<float> x(d);
  for (std::size_t p = 0; p < h.vertices; ++p) {
    prt::cpca::reconstruct(f.model, p, x.data());
    std::vector<double> y(rows, 1.0);
    if (h.kind == TransferKind::Exit) {
      const Eigen::Vector3d v = (eye - f.mesh.positions[p].cast<double>()).normalized();
      Eigen::Vector3d local(f.mesh.tangents[p].cast<double>().dot(v),
                            f.mesh.bitangents[p].cast<double>().dot(v),
                            f.mesh.normals[p].cast<double>().dot(v));
      y = prt::sh::evaluate(static_cast<int>(h.exit_order), local.normalized());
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
      out[3 * p + c] = sum;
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
  return prt::make_cpca_file(tiny_bake(kind, channels), m, prt::cpca::Stats{},
                             prt::cpca::Options{}, false);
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
    for (int r = 0; r < 4; ++r) m.means[static_cast<std::size_t>((tc * 4 + r) * 4 + r)] = float(tc + 1);
  for (int q = 0; q < 16; ++q) m.basis[static_cast<std::size_t>(q)] = 1.0f;  // cluster 0: ones, channel 0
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

void expect_matches_direct(const Spec& s, unsigned seed) {
  const CpcaFile f = compressed_file(make_bake(s, seed), 3, 2, false);
  const Eigen::Vector3d eyes[] = {{0, 0, 4}, {3, -2, 1}, {-5, 0.5, -2}, {0.2, 6, 0.1}};
  for (unsigned li = 0; li < 3; ++li) {
    const Lighting l = random_lighting(static_cast<int>(s.light_order), seed * 10 + li);
    const ClusterConstants c = prt::render::compute_constants(f, l);
    for (const Eigen::Vector3d& eye : eyes) {
      std::vector<float> rgb;
      prt::render::vertex_radiance(f, c, eye, &rgb);
      const std::vector<double> want = direct_radiance(f, l, eye);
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

TEST(ShadingRadiance, ZeroErrorModelMatchesUncompressed) {
  const Spec specs[] = {{TransferKind::Diffuse, 3, 3, 0, 6, 2}, {TransferKind::Exit, 3, 2, 3, 6, 2},
                        {TransferKind::Exit, 1, 3, 2, 6, 2}};
  unsigned seed = 20;
  for (const Spec& s : specs) {
    const CpcaFile f = compressed_file(make_bake(s, ++seed), s.vertices, 1, true);
    ASSERT_EQ(f.header.squared_error, 0.0);  // one vertex per cluster: x~ = x exactly
    const Lighting l = random_lighting(static_cast<int>(s.light_order), seed);
    const ClusterConstants c = prt::render::compute_constants(f, l);
    for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(-4, 1, 2)}) {
      std::vector<float> a, b;
      prt::render::vertex_radiance(f, c, eye, &a);
      prt::render::vertex_radiance_uncompressed(f, l, eye, &b);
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
    const Lighting back = prt::render::rotate(prt::render::rotate(l, r), r.transpose());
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
  const Lighting rotated = prt::render::rotate(l, r);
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

// The documented function (render/shading.cpp), channel c.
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
    const Lighting l = prt::render::default_environment(order);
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
  const Lighting l = prt::render::default_environment(order);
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
  const CpcaFile f = compressed_file(make_bake({TransferKind::Diffuse, 1, 3, 0, 6, 2}, 50), 2, 1, true);
  const Lighting l = random_lighting(4, 1);
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::compute_constants(f, l); }, "lighting", "order 4");
  expect_input_error([&] { prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb); },
                     "lighting", "light order 3");
}

TEST(ShadingErrors, WrongLightingSize) {
  const CpcaFile f = compressed_file(make_bake({TransferKind::Exit, 3, 2, 2, 6, 2}, 51), 2, 1, true);
  Lighting l = random_lighting(2, 1);
  l.rgb.pop_back();
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::compute_constants(f, l); }, "lighting", "11 coefficients");
  expect_input_error([&] { prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb); },
                     "lighting", "needs 12");
  expect_input_error([&] { prt::render::rotate(l, Eigen::Matrix3d::Identity()); }, "lighting",
                     "needs 12");
  Lighting empty;
  expect_input_error([&] { prt::render::rotate(empty, Eigen::Matrix3d::Identity()); }, "lighting",
                     "order 0");
  expect_input_error([] { prt::render::default_environment(0); }, "lighting", "order 0");
}

TEST(ShadingErrors, IncidentFileIsRejected) {
  const CpcaFile f = compressed_file(make_bake({TransferKind::Incident, 1, 2, 0, 6, 2}, 52), 2, 1, true);
  const Lighting l = random_lighting(2, 1);
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::compute_constants(f, l); }, "cpca", "incident");
  expect_input_error([&] { prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb); },
                     "cpca", "incident");
  expect_input_error([&] { prt::render::vertex_radiance(f, ClusterConstants{}, {0, 0, 1}, &rgb); },
                     "cpca", "incident");
}

TEST(ShadingErrors, MissingReference) {
  const CpcaFile f = compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 53), 2, 1, false);
  const Lighting l = random_lighting(2, 1);
  std::vector<float> rgb;
  expect_input_error([&] { prt::render::vertex_radiance_uncompressed(f, l, {0, 0, 1}, &rgb); },
                     "cpca", "--keep-uncompressed");
}

TEST(ShadingErrors, ConstantsOfAnotherFileAreAnInternalError) {
  const CpcaFile f = compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 54), 3, 1, false);
  const CpcaFile g = compressed_file(make_bake({TransferKind::Diffuse, 1, 2, 0, 6, 2}, 55), 2, 1, false);
  const ClusterConstants c = prt::render::compute_constants(g, random_lighting(2, 1));
  std::vector<float> rgb;
  expect_internal_error([&] { prt::render::vertex_radiance(f, c, {0, 0, 1}, &rgb); },
                        "vertex_radiance");
}

}  // namespace
