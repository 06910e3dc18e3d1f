// The bake end to end on generated scenes with closed-form answers (docs/bake.md).
#include "host/bake/bake.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <numbers>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <iterator>
#include <limits>

#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/quadrature.h"
#include "host/core/sampling.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/core/sh_rotation.h"
#include "host/cl/transfer_kernels.h"
#include "tests/test_support.h"

namespace {

using namespace prt;

// Two PoCL devices ("basic": slow, one core; "pthread": all cores) for the heterogeneous test;
// set before any OpenCL call. Other platforms ignore the variable.
const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();
// The fast device for every other test.
const char* kDevice = "pthread";

// A flat square facing +z: nothing can shadow its vertices.
Mesh flat_square() {
  Mesh m;
  m.positions = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// Monte Carlo error budget for an estimator (1/S) sum g(s_k) with |g| <= bound: four standard
// deviations of plain Monte Carlo, bound / sqrt(S) each. The stratified samples of
// host/core/sampling.h do better, so a failure means a wrong integrand, not bad luck.
double mc_tolerance(double bound, int samples) { return 4.0 * bound / std::sqrt(samples); }

BakeOptions diffuse_options(int order, int rays) {
  BakeOptions o;
  o.order = order;
  o.rays = rays;
  o.device = kDevice;
  o.material.albedo = {1, 1, 1};
  return o;
}

TEST(Bake, UnshadowedVertexMatchesClampedCosine) {
  constexpr int kOrder = 4, kRays = 1024;
  const BakeFile f = bake(flat_square(), diffuse_options(kOrder, kRays));
  ASSERT_EQ(f.header.channels, 1u);
  const auto zonal = sh::clamped_cosine_zonal(kOrder);
  // |y_j| <= sqrt((2l+1)/(4 pi)) <= 0.75 for l <= 3.
  const double tol = mc_tolerance(0.75, kRays);
  for (std::size_t v = 0; v < 4; ++v)
    for (int l = 0; l < kOrder; ++l)
      for (int m = -l; m <= l; ++m) {
        const double expect = m == 0 ? zonal[l] / std::numbers::pi : 0.0;
        EXPECT_NEAR(f.transfer[v * 16 + sh::index(l, m)], expect, tol)
            << "vertex " << v << " l " << l << " m " << m;
      }
}

TEST(Bake, ConstantLightOnWhiteUnshadowedVertexGivesRadianceOne) {
  const BakeFile f = bake(flat_square(), diffuse_options(3, 1024));
  // Constant light: l_0 = 2 sqrt(pi), i.e. L(s) = 1 everywhere. The stratified cosine samples
  // integrate a constant exactly, so this is tight: float rounding only.
  constexpr double kFloatSum = 1e-5;
  for (std::size_t v = 0; v < 4; ++v)
    EXPECT_NEAR(f.transfer[v * 9] * 2.0 * std::sqrt(std::numbers::pi), 1.0, kFloatSum);
}

TEST(Bake, VertexAtBottomOfClosedBoxGetsZero) {
  Mesh box = make_box();
  for (auto& t : box.triangles) std::swap(t[1], t[2]);  // normals inwards: every ray hits a wall
  const BakeFile f = bake(box, diffuse_options(3, 256));
  // Every vertex of the floor, those on its concave edges and corners included: a ray that
  // leaves a crease vertex along the neighbouring wall hits that wall (the ray origin is off
  // the surface by a float error bound only, host/rays/ray_caster.h; an offset of 1e-4 of the
  // diagonal let such rays pass the wall, 5% of the sky at the creases).
  int checked = 0;
  for (std::size_t v = 0; v < box.positions.size(); ++v) {
    if (box.positions[v].z() != -1.0f) continue;
    for (int j = 0; j < 9; ++j) ASSERT_EQ(f.transfer[v * 9 + j], 0.0f) << "vertex " << v;
    ++checked;
  }
  EXPECT_EQ(checked, 81);  // make_box(): 8 x 8 segments, the 9 x 9 floor vertices
}

TEST(Bake, PlaneUnderOccluderMatchesAnalyticVisibleSolidAngle) {
  const PlaneOccluderParams params;
  const Mesh scene = make_plane_occluder(params);
  constexpr int kRays = 4096;
  const BakeFile f = bake(scene, diffuse_options(1, kRays));
  // Ground vertices well inside the ground square, so its boundary does not matter.
  int checked = 0;
  for (std::size_t v = 0; v < scene.positions.size(); ++v) {
    const Eigen::Vector3f p = scene.positions[v];
    if (p.z() != 0.0f || std::abs(p.x()) > 2.0f || std::abs(p.y()) > 2.0f) continue;
    const double unoccluded =
        std::numbers::pi - plane_occluder_projected_solid_angle(params, p.x(), p.y());
    // t_0 = (1/pi) y_0 * integral of V cos = y_0 * unoccluded / pi.
    const double expect = 0.5 / std::sqrt(std::numbers::pi) * unoccluded / std::numbers::pi;
    EXPECT_NEAR(f.transfer[v], expect, mc_tolerance(0.5 / std::sqrt(std::numbers::pi), kRays))
        << "at (" << p.x() << ", " << p.y() << ")";
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

// A narrow gap: the plane-occluder scene with the plate 1e-5 of the diagonal above a [-1, 1]^2
// ground (a tenth of the former offset, 1e-4 x diagonal, which started the ground's rays above
// the plate and the plate's below the ground). Under the plate the ground sees the closed
// form's sliver of sky through the gap, and the light one bounce brings is at most what the
// plate's underside receives, which faces the dark ground: both ~0. The former
// offset baked t_0 = y_0 (the whole sky) there, and the bounce added the underside's full sky.
TEST(Bake, NarrowGapUnderPlateStaysDark) {
  PlaneOccluderParams params;
  params.ground_half_size = 1.0f;
  params.ground_segments = 16;
  params.occluder_half_size = 0.5f;
  params.occluder_segments = 4;
  params.occluder_height = float(1e-5 * std::sqrt(8.0));
  const Mesh scene = make_plane_occluder(params);
  constexpr int kRays = 1024;
  BakeOptions o = diffuse_options(1, kRays);
  o.bounces = 1;
  const BakeFile f = bake(scene, o);
  const double y0 = 0.5 / std::sqrt(std::numbers::pi);
  int under = 0;
  for (std::size_t v = 0; v < scene.positions.size(); ++v) {
    const Eigen::Vector3f p = scene.positions[v];
    if (p.z() != 0.0f || std::max(std::abs(p.x()), std::abs(p.y())) > 0.4f) continue;
    const double sky =
        1 - plane_occluder_projected_solid_angle(params, p.x(), p.y()) / std::numbers::pi;
    ASSERT_LT(sky, 1e-3);
    // Direct y_0 sky (albedo 1), plus one bounce of at most y_0 times the underside's sky
    // (~0), within the Monte Carlo allowance of one coefficient.
    EXPECT_LE(f.transfer[v], y0 * sky + mc_tolerance(y0, kRays))
        << "at (" << p.x() << ", " << p.y() << ")";
    ++under;
  }
  EXPECT_EQ(under, 49);  // spacing 1/8: x, y in {-3/8, ..., 3/8}
}

TEST(Bake, AlbedoScalesChannels) {
  const Eigen::Vector3f albedo(0.2f, 0.5f, 1.0f);
  BakeOptions o = diffuse_options(2, 256);
  o.material.albedo = albedo;
  const BakeFile rgb = bake(flat_square(), o);
  o.material.albedo = {1, 1, 1};
  const BakeFile white = bake(flat_square(), o);
  ASSERT_EQ(rgb.header.channels, 3u);
  ASSERT_EQ(white.header.channels, 1u);
  for (std::size_t v = 0; v < 4; ++v)
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < 4; ++j)
        EXPECT_FLOAT_EQ(rgb.transfer[(v * 3 + c) * 4 + j], albedo[c] * white.transfer[v * 4 + j]);
}

// For an unshadowed vertex, T_local = integral over H of y y^T = A (the hemisphere Gram
// matrix), so the exit matrix must equal C A Rot(F^T) with C = local_operator (host/bake/bake.h).
// Compared through the radiance y(v_local) . (M l) for random light and view directions.
TEST(Bake, GlossyUnshadowedExitMatrixMatchesOperator) {
  constexpr int kOrder = 4, kRays = 4096;
  BakeOptions o = diffuse_options(kOrder, kRays);
  o.kind = TransferKind::Exit;
  o.material = parse_material("phong:8", {1, 1, 1});
  const BakeFile f = bake(flat_square(), o);
  const int N = kOrder * kOrder;
  ASSERT_EQ(f.header.rows(), static_cast<std::uint32_t>(N));
  ASSERT_EQ(f.header.cols(), static_cast<std::uint32_t>(N));
  const Eigen::MatrixXd C = local_operator(o.material, kOrder, kOrder, o.projection);
  const Eigen::MatrixXd A = sh::hemisphere_gram(kOrder);
  std::srand(7);
  for (std::size_t v = 0; v < 4; ++v) {
    Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(
        f.transfer.data() + v * N * N, N, N);
    // The mesh's frame; the bake turned it about the normal by a per-vertex azimuth. Radiance
    // towards the normal (+z local) does not see that turn for an isotropic lobe such as
    // Phong: y(+z) has only m = 0 terms and C A commutes with rotations about z.
    Eigen::Matrix3d F;
    F.col(0) = f.mesh.tangents[v].cast<double>();
    F.col(1) = f.mesh.bitangents[v].cast<double>();
    F.col(2) = f.mesh.normals[v].cast<double>();
    const sh::Rotation to_local(kOrder, F.transpose());
    for (int trial = 0; trial < 5; ++trial) {
      Eigen::VectorXd l = Eigen::VectorXd::Random(N);
      const Eigen::VectorXd e = M.cast<double>() * l;
      std::vector<double> yv(N);
      sh::evaluate(kOrder, Eigen::Vector3d(0, 0, 1), yv.data());
      const double baked = Eigen::Map<Eigen::VectorXd>(yv.data(), N).dot(e);
      // Expected: y(+z) . (C A l_local) with l_local = Rot(F^T) l.
      const std::vector<double> ll = to_local.apply(std::vector<double>(l.data(), l.data() + N));
      const double expect = Eigen::Map<Eigen::VectorXd>(yv.data(), N)
                                .dot(C * A * Eigen::Map<const Eigen::VectorXd>(ll.data(), N));
      // Sampling error of T_local = A + E: each entry of E has a standard deviation of at
      // most 2 pi 0.6 / sqrt(S) (|y_i y_j| <= 0.6 for l <= 3), so a random E has spectral norm
      // about 2 sqrt(N) times that; the radiance error is bounded by |C^T y| |E| |l|, taken
      // at four standard deviations.
      const Eigen::VectorXd cy = C.transpose() * Eigen::Map<Eigen::VectorXd>(yv.data(), N);
      const double tol = cy.norm() * l.norm() * 2 * std::sqrt(double(N)) *
                         mc_tolerance(2 * std::numbers::pi * 0.6, kRays);
      EXPECT_NEAR(baked, expect, tol) << "vertex " << v;
    }
  }
}

// The frame the bake used for vertex v, as an exit bake stores it: the file's (tangent,
// bitangent, normal) are F_p, the mesh's frame turned about the normal by the vertex's azimuth
// (host/bake/bake.h). The exit side of M_p, and the BRDF's tangent, are in this frame.
Eigen::Matrix3d baked_frame(const BakeFile& f, std::size_t v, std::uint64_t /*seed*/) {
  Eigen::Matrix3d F;
  F.col(0) = f.mesh.tangents[v].cast<double>();
  F.col(1) = f.mesh.bitangents[v].cast<double>();
  F.col(2) = f.mesh.normals[v].cast<double>();
  return F;
}

// y(v_local) . (M l) for vertex v of an exit bake (one channel).
double baked_radiance(const BakeFile& f, std::size_t v, const Eigen::Vector3d& v_local,
                      const Eigen::VectorXd& l) {
  const int exit_order = static_cast<int>(f.header.exit_order);
  const int R = exit_order * exit_order, N = static_cast<int>(f.header.cols());
  Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(
      f.transfer.data() + v * static_cast<std::size_t>(R * N), R, N);
  const std::vector<double> y = sh::evaluate(exit_order, v_local);
  return Eigen::Map<const Eigen::VectorXd>(y.data(), R).dot(M.cast<double>() * l);
}

// Brute force: integral over the local hemisphere of L(F s) f(v, s) s_z ds, with L(s) =
// sum_j l_j y_j(s) in the global frame; Gauss-Legendre in s_z times uniform azimuths (smooth
// integrand: the lobes below are at least 0.3 wide, and 96 x 192 nodes converge to ~1e-9).
double brute_force_radiance(const Material& m, const Eigen::Matrix3d& F,
                            const Eigen::Vector3d& v_local, const Eigen::VectorXd& l, int order) {
  const Rule1D z = gauss_legendre(96, 0.0, 1.0);
  constexpr int kPhi = 192;
  double sum = 0;
  std::vector<double> y(static_cast<std::size_t>(order * order));
  for (std::size_t i = 0; i < z.nodes.size(); ++i) {
    const double sz = z.nodes[i], r = std::sqrt(1.0 - sz * sz);
    for (int k = 0; k < kPhi; ++k) {
      const double phi = 2 * std::numbers::pi * (k + 0.37) / kPhi;
      const Eigen::Vector3d s(r * std::cos(phi), r * std::sin(phi), sz);
      sh::evaluate(order, (F * s).normalized(), y.data());
      const double L = Eigen::Map<const Eigen::VectorXd>(y.data(), l.size()).dot(l);
      sum += z.weights[i] * (2 * std::numbers::pi / kPhi) * L * brdf(m, v_local, s) * sz;
    }
  }
  return sum;
}

// How much better than plain Monte Carlo the bake's samples (Owen-scrambled Sobol,
// host/core/sampling.h) integrate a smooth integrand: tests/core/sampling_test.cpp asserts at least 10 at
// 1024 samples (measured 34 to 96), and the gain grows with the count (RMS ~ S^-1.5 against
// S^-0.5).
constexpr double kSobolGain = 10;

// Sampling allowance of the bake's radiance towards v, which is the uniform-sample estimate
// (2 pi / S) sum_k g(s_k) of an integral over H of g(s) = h(s) L(F s), with h(s) = y(v) . (C y(s))
// = (C^T y(v)) . y(s) (the BRDF times the cosine as the operator C sees it): four standard
// deviations of plain Monte Carlo, 2 pi sd(g) / sqrt(S) (sd over the uniform hemisphere, by
// quadrature), divided by kSobolGain.
double sobol_tolerance(const Eigen::VectorXd& cty, const Eigen::Matrix3d& F,
                       const Eigen::VectorXd& l, int order, int samples) {
  const int light_order = static_cast<int>(std::lround(std::sqrt(double(cty.size()))));
  const Rule1D z = gauss_legendre(48, 0.0, 1.0);
  constexpr int kPhi = 96;
  double m1 = 0, m2 = 0;
  for (std::size_t i = 0; i < z.nodes.size(); ++i) {
    const double sz = z.nodes[i], r = std::sqrt(1.0 - sz * sz);
    for (int k = 0; k < kPhi; ++k) {
      const double phi = 2 * std::numbers::pi * (k + 0.5) / kPhi;
      const Eigen::Vector3d s(r * std::cos(phi), r * std::sin(phi), sz);
      const std::vector<double> ys = sh::evaluate(light_order, s);
      const std::vector<double> yl = sh::evaluate(order, (F * s).normalized());
      const double g = cty.dot(Eigen::Map<const Eigen::VectorXd>(ys.data(), cty.size())) *
                       l.dot(Eigen::Map<const Eigen::VectorXd>(yl.data(), l.size()));
      const double w = z.weights[i] / kPhi;  // the uniform density 1 / (2 pi) times 2 pi / kPhi
      m1 += w * g;
      m2 += w * g * g;
    }
  }
  const double sd = std::sqrt(std::max(0.0, m2 - m1 * m1));
  return mc_tolerance(2 * std::numbers::pi * sd, samples) / kSobolGain;
}

// For an unshadowed vertex, y(v_local) . (M_p l) must be the exit radiance
//   integral over H of L(s) f(v, s) s_z ds,
// computed here by brute force with host/core/brdf.h's brdf(), for Phong and isotropic and
// anisotropic Ward, several views and a smooth lighting (order 3). Two errors separate them:
//  - exit-order truncation: M_p's exit side is the least-squares fit at exit order 8 of the exit
//    radiance over the view hemisphere; the fit alone, y(v) . (C A l_local) (no sampling), is
//    checked against the brute force within the material's `truncation` (measured below; smooth
//    lobes, views up to 60 degrees);
//  - sampling: T_local = A + E with E from the S uniform samples: sobol_tolerance, derived from
//    the ray count and the spread of the sampled integrand.
TEST(Bake, GlossyExitRadianceMatchesBruteForceIntegral) {
  constexpr int kOrder = 3, kExitOrder = 8, kRays = 4096;
  struct Case {
    const char* material;
    double truncation;  // max |fit - brute force| allowed; the measured max is printed
  };
  // Measured at exit order 8: 8.0e-7, 5.3e-3, 5.0e-3 (at order 6: 1.2e-5, 1.0e-2, 9.5e-3).
  // Ward's exit radiance converges slowly in the exit order whatever the lobe width (0.6 and
  // 0.5 x 0.8 measure the same): its largest misfit is at the normal view, while the exact row
  // g(v) . l matches the brute force to 1e-6 (kExactRow below), so the misfit is the exit
  // side's truncation, not the BRDF integration.
  const Case cases[] = {{"phong:4", 1e-5}, {"ward:0.4", 8e-3}, {"ward:0.3,0.6", 8e-3}};
  // The untruncated exit radiance g(v) . l_local (host/core/brdf.h brdf_light_row) against the brute
  // force: both integrate the same BRDF, with different rules (~1e-7 apart).
  constexpr double kExactRow = 1e-5;
  const int N = kOrder * kOrder;
  Eigen::VectorXd l(N);  // a smooth, mostly positive sky: 1 + 0.3 x + 0.5 z + ...
  l << 2 * std::sqrt(std::numbers::pi), 0.2, 0.9, -0.3, 0.15, -0.1, 0.25, 0.1, -0.12;
  const Eigen::MatrixXd A = sh::hemisphere_gram(kOrder);
  // Global views (over the plane, normal +z): normal, 30, 45 and 60 degrees at assorted azimuths.
  std::vector<Eigen::Vector3d> views;
  for (auto [theta, phi] : {std::pair{0.0, 0.0}, std::pair{30.0, 40.0}, std::pair{45.0, 200.0},
                            std::pair{60.0, 300.0}, std::pair{60.0, 110.0}}) {
    const double t = theta * std::numbers::pi / 180, p = phi * std::numbers::pi / 180;
    views.emplace_back(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
  }
  for (const Case& c : cases) {
    BakeOptions o = diffuse_options(kOrder, kRays);
    o.kind = TransferKind::Exit;
    o.exit_order = kExitOrder;
    o.material = parse_material(c.material, {1, 1, 1});
    const BakeFile f = bake(flat_square(), o);
    ASSERT_EQ(f.header.rows(), static_cast<std::uint32_t>(kExitOrder * kExitOrder));
    const Eigen::MatrixXd C = local_operator(o.material, kExitOrder, kOrder, o.projection);
    double worst_fit = 0, worst_baked = 0, worst_tol = 0;
    for (std::size_t v : {0u, 2u}) {
      const Eigen::Matrix3d F = baked_frame(f, v, o.seed);
      const std::vector<double> ll =
          sh::Rotation(kOrder, F.transpose()).apply(std::vector<double>(l.data(), l.data() + N));
      const Eigen::Map<const Eigen::VectorXd> l_local(ll.data(), N);
      for (const Eigen::Vector3d& w : views) {
        const Eigen::Vector3d v_local = (F.transpose() * w).normalized();
        const double brute = brute_force_radiance(o.material, F, v_local, l, kOrder);
        const std::vector<double> y = sh::evaluate(kExitOrder, v_local);
        const Eigen::Map<const Eigen::VectorXd> yv(y.data(), kExitOrder * kExitOrder);
        const double fit = yv.dot(C * A * l_local);
        const double exact = brdf_light_row(o.material, v_local, kOrder).dot(l_local);
        EXPECT_NEAR(exact, brute, kExactRow) << c.material << ", view " << w.transpose();
        const double baked = baked_radiance(f, v, v_local, l);
        const double tol_mc = sobol_tolerance(C.transpose() * yv, F, l, kOrder, kRays);
        EXPECT_NEAR(fit, brute, c.truncation)
            << c.material << ", vertex " << v << ", view " << w.transpose();
        EXPECT_NEAR(baked, brute, c.truncation + tol_mc)
            << c.material << ", vertex " << v << ", view " << w.transpose();
        worst_fit = std::max(worst_fit, std::abs(fit - brute));
        worst_baked = std::max(worst_baked, std::abs(baked - brute));
        worst_tol = std::max(worst_tol, tol_mc);
        EXPECT_GT(brute, 0.1) << "the test lighting should be clearly visible";
      }
    }
    std::cout << "[ measure  ] " << c.material << ", exit order " << kExitOrder
              << ": |fit - brute force| <= " << worst_fit << " (allowed " << c.truncation
              << "), |baked - brute force| <= " << worst_baked
              << " (sampling allowance <= " << worst_tol << ")\n";
  }
}

// Radiance towards the normal under constant light L = 1, summed over the vertices: the
// "energy" of an exit or incident bake (incident: the renderer's albedo x C T_p, with C at
// N_l x N_l as the bake's bounces use it).
double glossy_energy(const BakeFile& f, const BakeOptions& o) {
  const int N = static_cast<int>(f.header.cols());
  const int R = static_cast<int>(f.header.rows());
  const int order = static_cast<int>(std::lround(std::sqrt(R)));
  const std::vector<double> y = sh::evaluate(order, Eigen::Vector3d(0, 0, 1));
  Eigen::VectorXd l = Eigen::VectorXd::Zero(N);
  l[0] = 2 * std::sqrt(std::numbers::pi);
  Eigen::MatrixXd C = Eigen::MatrixXd::Identity(R, R);
  if (o.kind == TransferKind::Incident)
    C = o.material.albedo.x() * local_operator(o.material, order, order, o.projection);
  double e = 0;
  const std::size_t per = static_cast<std::size_t>(R) * N;
  for (std::size_t m = 0; m < f.transfer.size() / per; ++m) {
    Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(
        f.transfer.data() + m * per, R, N);
    e += Eigen::Map<const Eigen::VectorXd>(y.data(), R).dot(C * (M.cast<double>() * l));
  }
  return e;
}

// Matrices are baked in the mesh's own frame, the one the file stores (host/bake/bake.h): a turn
// of the exit side per vertex would orient anisotropic lobes randomly and break CPCA's
// coherence. Checked through the radiance: an anisotropic Ward bake of a flat square with
// frames turned by 90 degrees (tangent and bitangent swapped) must see its lobe turned, i.e.
// the exit radiance of vertex v towards a view in its own file frame is the same whatever the
// mesh's tangent field, and the file's frame is the input mesh's frame.
TEST(Bake, MatricesAreBakedInTheMeshFrame) {
  Mesh mesh = flat_square();
  compute_frames(mesh);
  BakeOptions o = diffuse_options(2, 256);
  o.kind = TransferKind::Exit;
  o.exit_order = 4;
  for (const char* material : {"phong:8", "ward:0.2,0.5"}) {
    o.material = parse_material(material, {1, 1, 1});
    const BakeFile f = bake(mesh, o);
    for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
      EXPECT_EQ(f.mesh.tangents[v], mesh.tangents[v]) << material << " vertex " << v;
      EXPECT_EQ(f.mesh.bitangents[v], mesh.bitangents[v]) << material << " vertex " << v;
    }
    // Every vertex of the unshadowed square sees the same sky in the same frame (the frames
    // of a flat square agree), so their matrices agree up to sampling: with a per-vertex turn
    // of the exit side they would differ by a rotation, far beyond that.
    const std::size_t per = f.transfer.size() / mesh.positions.size();
    double diff = 0, norm = 0;
    for (std::size_t i = 0; i < per; ++i) {
      diff = std::max(diff, double(std::abs(f.transfer[i] - f.transfer[per + i])));
      norm = std::max(norm, double(std::abs(f.transfer[i])));
    }
    EXPECT_LT(diff, 1e-6 * norm) << material << ": same samples, same frame, same matrix";
  }
}

TEST(Bake, GlossyBouncesAddEnergyBoundedByAlbedo) {
  const Mesh scene = make_plane_occluder();
  for (TransferKind kind : {TransferKind::Exit, TransferKind::Incident}) {
    BakeOptions o = diffuse_options(2, 128);
    o.kind = kind;
    o.material = parse_material("phong:4", {0.5f, 0.5f, 0.5f});
    double energy[3];
    for (int b = 0; b < 3; ++b) {
      o.bounces = b;
      energy[b] = glossy_energy(bake(scene, o), o);
    }
    EXPECT_GT(energy[1], energy[0]) << to_string(kind);
    EXPECT_GT(energy[2], energy[1]) << to_string(kind);
    // Each bounce carries at most albedo times the previous one's light (Phong's directional
    // albedo is at most 1): a geometric series.
    EXPECT_LT(energy[2] - energy[1], 0.5 * (energy[1] - energy[0])) << to_string(kind);
    std::cout << "[ measure  ] " << to_string(kind) << " phong:4, albedo 0.5, plane occluder: "
              << "radiance to the normal under L = 1, summed over vertices: " << energy[0] << ", "
              << energy[1] << ", " << energy[2] << " for 0, 1, 2 bounces\n";
  }
}

TEST(Bake, GlossyBouncesAddNothingOnConvexMesh) {
  const Mesh box = make_box();
  for (TransferKind kind : {TransferKind::Exit, TransferKind::Incident}) {
    BakeOptions o = diffuse_options(2, 64);
    o.kind = kind;
    o.material = parse_material("ward:0.3,0.5", {0.9f, 0.6f, 0.3f});
    o.bounces = 2;
    BakeStats stats;
    const BakeFile bounced = bake(box, o, &stats);
    EXPECT_EQ(stats.rays, 3u * box.positions.size() * 64u);
    o.bounces = 0;
    BakeFile direct = bake(box, o);
    if (kind == TransferKind::Incident) {
      // Without bounces incident transfer has one channel (no albedo); with a coloured albedo
      // and bounces three, each the direct term.
      ASSERT_EQ(direct.header.channels, 1u);
      ASSERT_EQ(bounced.header.channels, 3u);
      const std::size_t per = direct.transfer.size() / box.positions.size();
      std::vector<float> rgb;
      for (std::size_t v = 0; v < box.positions.size(); ++v)
        for (int c = 0; c < 3; ++c)
          rgb.insert(rgb.end(), direct.transfer.begin() + static_cast<std::ptrdiff_t>(v * per),
                     direct.transfer.begin() + static_cast<std::ptrdiff_t>((v + 1) * per));
      direct.transfer = rgb;
    }
    EXPECT_EQ(direct.transfer, bounced.transfer) << to_string(kind);
  }
}

// The glossy bounce against the diffuse one, two independent implementations: a Lambert
// material baked as exit matrices of exit order 1 has radiance y_0 M_p l, which estimates the
// same integral as the transfer vector t_p . l (uniform against cosine-weighted samples). Their
// bounce terms, summed over the ground under the occluder, agree to the sampling error.
TEST(Bake, LambertGlossyBounceMatchesDiffuseBounce) {
  const Mesh scene = make_plane_occluder();
  BakeOptions o = diffuse_options(2, 512);
  o.material.albedo = {0.7f, 0.7f, 0.7f};
  auto bounce_sum = [&](TransferKind kind) {
    o.kind = kind;
    o.exit_order = 1;
    o.bounces = 0;
    const BakeFile direct = bake(scene, o);
    o.bounces = 1;
    const BakeFile bounced = bake(scene, o);
    const double y0 = 0.5 / std::sqrt(std::numbers::pi),
                 scale = kind == TransferKind::Diffuse ? 1.0 : y0;
    const std::size_t per = direct.transfer.size() / scene.positions.size();
    std::vector<double> sums(per, 0.0);
    for (std::size_t v = 0; v < scene.positions.size(); ++v)
      for (std::size_t j = 0; j < per; ++j)
        sums[j] += scale * (bounced.transfer[v * per + j] - direct.transfer[v * per + j]);
    return sums;
  };
  const std::vector<double> diffuse = bounce_sum(TransferKind::Diffuse);
  const std::vector<double> glossy = bounce_sum(TransferKind::Exit);
  ASSERT_EQ(diffuse.size(), glossy.size());
  ASSERT_GT(diffuse[0], 1.0) << "the scene should interreflect";
  // Coefficient by coefficient, relative to the constant term: the two estimators differ by
  // their sampling noise, a few percent at 512 rays, summed over ~1200 vertices.
  for (std::size_t j = 0; j < diffuse.size(); ++j)
    EXPECT_NEAR(glossy[j], diffuse[j], 0.03 * diffuse[0]) << "coefficient " << j;
  std::cout << "[ measure  ] bounce terms summed over the plane occluder, diffuse vs Lambert exit "
               "order 1: t_0 "
            << diffuse[0] << " vs " << glossy[0] << "\n";
}

// Incident and exit agree: with exit order = light order, M_p = albedo C T_p for every bounce
// (by induction: M^0 = albedo C T^0, and the hit's exit radiance y^T M_q = albedo y^T C T_q), up
// to float rounding of the two computations.
TEST(Bake, GlossyIncidentBouncesMatchExitBounces) {
  const Mesh scene = make_plane_occluder();
  BakeOptions o = diffuse_options(3, 128);
  o.material = parse_material("ward:0.3", {0.6f, 0.6f, 0.6f});
  o.bounces = 2;
  o.kind = TransferKind::Exit;
  const BakeFile exit = bake(scene, o);
  o.kind = TransferKind::Incident;
  const BakeFile incident = bake(scene, o);
  ASSERT_EQ(exit.transfer.size(), incident.transfer.size());
  const int N = 9;
  const Eigen::MatrixXd C = 0.6 * local_operator(o.material, 3, 3, o.projection);
  using Mat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  double worst = 0;
  for (std::size_t v = 0; v < scene.positions.size(); ++v) {
    const Eigen::MatrixXd M =
        Eigen::Map<const Mat>(exit.transfer.data() + v * N * N, N, N).cast<double>();
    const Eigen::MatrixXd T =
        Eigen::Map<const Mat>(incident.transfer.data() + v * N * N, N, N).cast<double>();
    const double err = (M - C * T).norm(), scale = M.norm() + 1e-30;
    worst = std::max(worst, err / scale);
    // Float rounding of sums over 128 samples and 9-term products, with |C| ~ 1: ~1e-6.
    ASSERT_LE(err, 1e-4 * scale) << "vertex " << v;
  }
  std::cout << "[ measure  ] |M - albedo C T| / |M| <= " << worst << " (2 bounces)\n";
}

TEST(Bake, GlossyBouncesTwoDevicesEqualOne) {
  const Mesh scene = make_plane_occluder();
  for (TransferKind kind : {TransferKind::Exit, TransferKind::Incident}) {
    BakeOptions o = diffuse_options(2, 64);
    o.kind = kind;
    o.material = parse_material("ward:0.2,0.4", {0.8f, 0.5f, 0.2f});
    o.bounces = 2;
    o.batch_vertices = 64;
    const BakeFile one = bake(scene, o);
    o.device = "all";
    BakeStats stats;
    const BakeFile two = bake(scene, o, &stats);
    ASSERT_EQ(stats.devices.size(), 2u) << "PoCL should expose basic and pthread";
    EXPECT_GT(stats.devices[0].batches, 0u);
    EXPECT_GT(stats.devices[1].batches, 0u);
    EXPECT_EQ(one.header.channels, 3u);
    EXPECT_EQ(one.transfer, two.transfer) << to_string(kind);
  }
}

TEST(Bake, BouncesAddEnergyBoundedByAlbedo) {
  const Mesh scene = make_plane_occluder();
  BakeOptions o = diffuse_options(1, 256);
  o.material.albedo = {0.5f, 0.5f, 0.5f};
  double energy[3];
  for (int b = 0; b < 3; ++b) {
    o.bounces = b;
    const BakeFile f = bake(scene, o);
    energy[b] = 0;
    for (float x : f.transfer) energy[b] += x;
  }
  EXPECT_GT(energy[1], energy[0]);
  EXPECT_GT(energy[2], energy[1]);
  // Each bounce carries at most albedo times the previous one's energy (a geometric series).
  EXPECT_LT(energy[2] - energy[1], 0.5 * (energy[1] - energy[0]) + 1e-6);
}

// Surfaces are one-sided for the bounces (host/bake/bake.cpp drop_back_facing_hits, as the reference
// integrator): a plane under an occluder that faces up, away from it, gets no bounce light
// from the occluder's back, so one bounce changes nothing, bit for bit; facing down, the same
// occluder does reflect light onto the plane. (Before, the back face reflected its front
// side's light: the open teapot's error at 2 bounces was 1.2e-1 against the reference.)
TEST(Bake, BouncesIgnoreBackFaces) {
  Mesh facing_up = make_plane_occluder({4.0f, 8, 1.0f, 1.0f, 2});
  for (auto& t : facing_up.triangles)
    if (facing_up.positions[t[0]].z() > 0.5f) std::swap(t[1], t[2]);
  BakeOptions o = diffuse_options(3, 256);
  o.material.albedo = {0.8f, 0.8f, 0.8f};
  const BakeFile direct = bake(facing_up, o);
  o.bounces = 1;
  EXPECT_EQ(bake(facing_up, o).transfer, direct.transfer);
  const Mesh facing_down = make_plane_occluder({4.0f, 8, 1.0f, 1.0f, 2});
  o.bounces = 0;
  const BakeFile down_direct = bake(facing_down, o);
  o.bounces = 1;
  const BakeFile down_bounced = bake(facing_down, o);
  double added = 0;
  for (std::size_t v = 0; v < facing_down.positions.size(); ++v)
    added += down_bounced.transfer[v * 9] - down_direct.transfer[v * 9];
  EXPECT_GT(added, 0.0);
}

TEST(Bake, BouncesAddNothingOnConvexMesh) {
  BakeOptions o = diffuse_options(2, 128);
  o.material.albedo = {0.9f, 0.9f, 0.9f};
  const Mesh box = make_box();
  const BakeFile direct = bake(box, o);
  o.bounces = 2;
  BakeStats stats;
  const BakeFile bounced = bake(box, o, &stats);
  EXPECT_EQ(direct.transfer, bounced.transfer);
  EXPECT_EQ(stats.rays, 3u * box.positions.size() * 128u);  // direct + 2 bounces, every ray
}

TEST(Bake, TwoDevicesEqualOne) {
  const Mesh scene = make_plane_occluder();
  BakeOptions o = diffuse_options(3, 128);
  o.batch_vertices = 64;  // many batches, so both devices get some
  const BakeFile one = bake(scene, o);
  o.device = "all";
  BakeStats stats;
  const BakeFile two = bake(scene, o, &stats);
  ASSERT_EQ(stats.devices.size(), 2u) << "PoCL should expose basic and pthread";
  EXPECT_GT(stats.devices[0].batches, 0u);
  EXPECT_GT(stats.devices[1].batches, 0u);
  EXPECT_EQ(one.transfer, two.transfer);
}

TEST(Bake, ScaleInvariant) {
  const Mesh scene = make_plane_occluder();
  const BakeOptions o = diffuse_options(2, 256);
  const BakeFile ref = bake(scene, o);
  for (float scale : {1e-3f, 1e4f}) {
    Mesh scaled = scene;
    for (auto& p : scaled.positions) p *= scale;
    const BakeFile f = bake(scaled, o);
    ASSERT_EQ(f.transfer.size(), ref.transfer.size());
    // A ray that grazes an edge may flip at another scale; allow two rays per vertex
    // (each moves a coefficient by at most |y| / S <= 0.49 / 256).
    constexpr double kTwoRays = 2 * 0.49 / 256;
    double worst = 0;
    for (std::size_t i = 0; i < ref.transfer.size(); ++i)
      worst = std::max(worst, static_cast<double>(std::abs(f.transfer[i] - ref.transfer[i])));
    EXPECT_LE(worst, kTwoRays) << "scale " << scale;
  }
}

TEST(Bake, SameSeedSameResultOtherSeedDiffers) {
  const Mesh scene = make_plane_occluder();
  BakeOptions o = diffuse_options(2, 64);
  const BakeFile a = bake(scene, o), b = bake(scene, o);
  EXPECT_EQ(a.transfer, b.transfer);
  o.seed = 2;
  EXPECT_NE(bake(scene, o).transfer, a.transfer);
}

TEST(Bake, ImpossibleOptionsAreRejected) {
  auto expect_error = [](BakeOptions o, const std::string& option) {
    try {
      validate_bake_options(o);
      ADD_FAILURE() << "no error for " << option;
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), option) << e.what();
    }
  };
  BakeOptions o;
  o.order = 0;
  expect_error(o, "order");
  o = {};
  o.rays = -5;
  expect_error(o, "rays");
  o = {};
  o.bounces = -1;
  expect_error(o, "bounces");
  o = {};
  o.material = parse_material("phong:10", {1, 1, 1});
  expect_error(o, "kind");  // glossy material with diffuse vectors
  o.kind = TransferKind::Exit;
  o.order = 11;
  expect_error(o, "order");
  EXPECT_THROW(parse_material("blinn:3", {1, 1, 1}), InputError);
  EXPECT_THROW(parse_material("phong:-2", {1, 1, 1}), InputError);
}

// The sample tables grow with the rays (rays x (N_l + N_r) floats): the documented maximum of
// 2^24 rays is accepted where its tables fit and refused, before any work, where they would not.
TEST(Bake, RaysWhoseTablesWouldNotFitAreRejected) {
  BakeOptions o;
  o.rays = 1 << 24;
  o.order = 1;  // 4 bytes a ray: 64 MiB
  EXPECT_NO_THROW(validate_bake_options(o));
  o.order = 5;  // 100 bytes a ray: 1.6 GiB
  try {
    validate_bake_options(o);
    ADD_FAILURE() << "no error for 2^24 rays at order 5";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "rays");
    EXPECT_NE(std::string(e.what()).find("sample tables"), std::string::npos) << e.what();
  }
  o.rays = 1 << 20;  // 100 MiB
  EXPECT_NO_THROW(validate_bake_options(o));
  o.kind = TransferKind::Exit;  // 25 + 25 floats a ray at 5 x 5
  o.material = parse_material("phong:16", {1, 1, 1});
  o.rays = 1 << 23;
  EXPECT_THROW(validate_bake_options(o), InputError);
}

TEST(Bake, NoShadowsCastsNoDirectRays) {
  BakeOptions o = diffuse_options(2, 64);
  o.shadows = false;
  BakeStats stats;
  Mesh box = make_box();
  for (auto& t : box.triangles) std::swap(t[1], t[2]);
  const BakeFile f = bake(box, o, &stats);
  EXPECT_EQ(stats.rays, 0u);
  EXPECT_GT(f.transfer[0], 0.0f);  // unshadowed: the inside-out box is lit as if open
}

// ---- Stability at the extremes: geometry, sampling, non-finite values -----------------------
//
// Every test prints its measured figures as "[ measure  ]" lines, for docs/.

// Bound of band l's real SH basis functions: |y_l^m| <= sqrt((2l+1)/(4 pi)) (the addition
// theorem: sum over m of y_l^m(s)^2 = (2l+1)/(4 pi)).
double sh_band_bound(int l) { return std::sqrt((2.0 * l + 1.0) / (4.0 * std::numbers::pi)); }

// Largest |x| over a float array, and whether every value is finite.
double max_abs(const std::vector<float>& v) {
  double m = 0;
  for (float x : v) m = std::max(m, double(std::abs(x)));
  return m;
}
bool all_finite(const std::vector<float>& v) {
  for (float x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// A flat (n + 1) x (n + 1) grid over [-1, 1]^2 at z = 0, facing +z: nothing shadows it.
Mesh flat_grid(int n) {
  Mesh m;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      m.positions.emplace_back(-1.0f + 2.0f * static_cast<float>(i) / static_cast<float>(n),
                               -1.0f + 2.0f * static_cast<float>(j) / static_cast<float>(n), 0.0f);
  const auto at = [n](int i, int j) { return static_cast<std::uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

// The four bake configurations of the geometry extremes: diffuse with shadows and a glossy exit
// bake (Phong 8, 3 x 3 bands), each with 0 and 1 bounce at albedo 0.5.
struct ExtremeCase {
  const char* name;
  BakeOptions options;
};
std::vector<ExtremeCase> extreme_cases() {
  std::vector<ExtremeCase> cases;
  for (int bounces : {0, 1}) {
    BakeOptions d = diffuse_options(3, 256);
    d.material.albedo = {0.5f, 0.5f, 0.5f};
    d.bounces = bounces;
    cases.push_back({bounces ? "diffuse, 1 bounce" : "diffuse", d});
    BakeOptions g = diffuse_options(3, 128);
    g.kind = TransferKind::Exit;
    g.exit_order = 3;
    g.material = parse_material("phong:8", {0.5f, 0.5f, 0.5f});
    g.bounces = bounces;
    cases.push_back({bounces ? "exit phong:8, 1 bounce" : "exit phong:8", g});
  }
  return cases;
}

// Most one ray can move one transfer element of a bake with these options and this result:
//  - direct: albedo |y_j(s_k)| / S <= albedo Ybar / S for vectors; albedo max |z_ki y_kj| for
//    matrices (the z and y tables, recomputed here as the bake builds them);
//  - bounce: albedo times the largest gathered value of one ray, |t| / S for vectors (the
//    interpolated previous bounce), |z_k| |r_k| for matrices with |r_kj| <= sum_a Ybar_a |M|.
double one_ray_change(const BakeOptions& o, double max_transfer) {
  const double a = o.material.albedo.x();
  const int n = o.order;
  if (o.kind == TransferKind::Diffuse)
    return a * std::max(sh_band_bound(n - 1), o.bounces > 0 ? max_transfer : 0.0) / o.rays;
  const int e = o.exit_order > 0 ? o.exit_order : n;
  const Eigen::MatrixXd C = local_operator(o.material, e, n, o.projection);
  double zy = 0, zmax = 0;
  for (const auto& s : uniform_hemisphere_samples(o.rays, o.seed)) {
    const std::vector<double> y = sh::evaluate(n, s.cast<double>().normalized());
    const Eigen::VectorXd z =
        (2 * std::numbers::pi / o.rays) * (C * Eigen::Map<const Eigen::VectorXd>(y.data(), n * n));
    for (int i = 0; i < z.size(); ++i)
      for (int j = 0; j < n * n; ++j) zy = std::max(zy, std::abs(z[i] * y[j]));
    zmax = std::max(zmax, z.cwiseAbs().maxCoeff());
  }
  double ybar_sum = 0;
  for (int l = 0; l < e; ++l) ybar_sum += (2 * l + 1) * sh_band_bound(l);
  return a * std::max(zy, o.bounces > 0 ? zmax * ybar_sum * max_transfer : 0.0);
}

// Float precision of the same bake at another scale: positions, hence normals and frames, are
// rounded differently (a few u = 2^-24 each), and the rotation into the global frame adds
// 8 order u |c| (host/cl/transfer_kernels.h): 64 u of the largest element covers both.
double float_tolerance(double max_transfer) { return 64 * std::ldexp(1.0, -24) * max_transfer; }

// The scene of the scale tests: the plane occluder, 16 x 16 ground, 4 x 4 occluder.
Mesh scale_scene() {
  PlaneOccluderParams params;
  params.ground_segments = 16;
  params.occluder_segments = 4;
  return make_plane_occluder(params);
}

// Scales 1e-4 .. 1e5 of one mesh bake to the same transfer. The ray origins' offset is a float
// error bound of the coordinates (host/rays/ray_caster.h) and the degeneracy rule of the frames is
// relative (host/mesh/mesh_validate.h), so nothing absolute depends on the scale; what
// remains is float rounding of the scaled positions, which can flip a ray that grazes an edge.
// Allowed: float_tolerance everywhere plus at most two flipped rays per element
// (one_ray_change); the measured worst case is printed in units of one ray.
TEST(BakeExtremes, ScaleFrom1em4To1e5GivesTheSameTransfer) {
  const Mesh scene = scale_scene();
  for (const ExtremeCase& c : extreme_cases()) {
    const BakeFile ref = bake(scene, c.options);
    ASSERT_TRUE(all_finite(ref.transfer));
    const double top = max_abs(ref.transfer);
    const double ray = one_ray_change(c.options, top);
    const double tol = float_tolerance(top) + 2 * ray;
    std::cout << "[ measure  ] scale, " << c.name << " (max |t| " << top << ", one ray " << ray
              << "):";
    for (float scale : {1e-4f, 1e-2f, 1.0f, 1e3f, 1e5f}) {
      Mesh scaled = scene;
      for (auto& p : scaled.positions) p *= scale;
      const BakeFile f = bake(scaled, c.options);
      ASSERT_EQ(f.transfer.size(), ref.transfer.size());
      ASSERT_TRUE(all_finite(f.transfer)) << "scale " << scale;
      double worst = 0;
      std::size_t beyond_float = 0;
      for (std::size_t i = 0; i < ref.transfer.size(); ++i) {
        const double d = std::abs(double(f.transfer[i]) - ref.transfer[i]);
        worst = std::max(worst, d);
        beyond_float += d > float_tolerance(top);
      }
      EXPECT_LE(worst, tol) << c.name << ", scale " << scale;
      std::cout << " " << scale << ": " << worst / ray << " rays (" << beyond_float << " of "
                << ref.transfer.size() << " beyond float);";
    }
    std::cout << "\n";
  }
}

// Scales float rays cannot resolve as they are (Embree's products of three coordinates
// underflow near 1e-15, and origins above 1.8e18 abort it): the bake traces the mesh rescaled by
// a power of two (host/mesh/mesh_scale.h). A power-of-two scale of the input reaches the same
// rescaled mesh, hence the same transfer bit for bit; other scales differ only by the rounding
// of their positions (the tolerance of the test above).
TEST(BakeExtremes, ScalesBeyondFloatRaysGiveTheSameTransfer) {
  const Mesh scene = scale_scene();
  for (const ExtremeCase& c : extreme_cases()) {
    const BakeFile ref = bake(scene, c.options);
    for (int e : {-100, -70, 70, 100}) {
      Mesh scaled = scene;
      for (auto& p : scaled.positions) p *= std::ldexp(1.0f, e);
      const BakeFile f = bake(scaled, c.options);
      EXPECT_EQ(f.transfer, ref.transfer) << c.name << ", scale 2^" << e;
      EXPECT_EQ(f.mesh.positions, scaled.positions) << "the file keeps the input's positions";
    }
    const double top = max_abs(ref.transfer);
    const double tol = float_tolerance(top) + 2 * one_ray_change(c.options, top);
    for (float scale : {1e-30f, 1e-15f, 1e19f, 1e30f}) {
      Mesh scaled = scene;
      for (auto& p : scaled.positions) p *= scale;
      const BakeFile f = bake(scaled, c.options);
      ASSERT_EQ(f.transfer.size(), ref.transfer.size());
      double worst = 0;
      for (std::size_t i = 0; i < ref.transfer.size(); ++i)
        worst = std::max(worst, std::abs(double(f.transfer[i]) - ref.transfer[i]));
      EXPECT_LE(worst, tol) << c.name << ", scale " << scale;
    }
  }
}

// Degenerate and sliver triangles added to a scene: exactly degenerate ones on the scene's own
// vertices (a repeated index; three collinear grid vertices), and on vertices of their own a
// zero-area triangle (three equal points), a near-zero one (sine 2e-9, below host/mesh/mesh_validate.h's
// kDegenerateSine) and needles of aspect ratio 1e6, lying in the ground (one on two ground
// vertices, same orientation) and one standing up. All lie inside the scene's bounding box, so
// the ray offsets of the scene's own vertices (float error bounds of their one-rings'
// coordinates) are unchanged: the triangles on scene vertices bring no coordinate larger than
// their one-rings already have. The bake must finish with finite
// values everywhere, and the scene's own vertices must keep their transfer: degenerate faces
// add nothing to the frames (host/mesh/mesh_frames.h) and are hit by no ray in a generic direction;
// the needles are thin enough (1e-6 wide) that hitting one is improbable, and one hit moves an
// element by at most one_ray_change.
TEST(BakeExtremes, DegenerateAndSliverTrianglesLeaveTheRestAlone) {
  PlaneOccluderParams params;
  params.ground_segments = 16;
  params.occluder_segments = 4;
  const Mesh scene = make_plane_occluder(params);
  const std::size_t V = scene.positions.size();
  const auto find = [&](float x, float y, float z) {
    for (std::size_t v = 0; v < V; ++v)
      if (scene.positions[v] == Eigen::Vector3f(x, y, z)) return static_cast<std::uint32_t>(v);
    ADD_FAILURE() << "no vertex at " << x << ", " << y << ", " << z;
    return std::uint32_t{0};
  };
  Mesh sliver = scene;
  const std::uint32_t r0 = find(-1, -1, 0), r1 = find(-0.5f, -1, 0), r2 = find(0, -1, 0);
  sliver.triangles.push_back({r0, r0, r1});  // repeated index
  sliver.triangles.push_back({r0, r1, r2});  // exactly collinear (a ground row)
  const auto add = [&](std::initializer_list<Eigen::Vector3f> ps) {
    std::array<std::uint32_t, 3> t{};
    int k = 0;
    for (const auto& p : ps) {
      t[k++] = static_cast<std::uint32_t>(sliver.positions.size());
      sliver.positions.push_back(p);
    }
    sliver.triangles.push_back(t);
  };
  add({{2.5f, 2.5f, 0}, {2.5f, 2.5f, 0}, {2.5f, 2.5f, 0}});             // three equal points
  add({{3.0f, 0.0f, 0}, {3.5f, 0.0f, 0}, {3.25f, 1e-9f, 0}});           // sine 2e-9
  add({{-3.0f, 0.0f, 0}, {-2.0f, 0.0f, 0}, {-2.5f, 1e-6f, 0}});         // needle, 1 x 1e-6
  add({{3.9f, 3.9f, 0}, {3.9f + 1e-6f, 3.9f, 0}, {3.9f, 3.9f, 1.0f}});  // standing needle
  {
    // A needle on the ground edge (1, 1)-(1.5, 1), pointing into the ground, counter-clockwise
    // from +z like the ground: the two ground vertices' normals stay exactly +z.
    const std::uint32_t p = find(1.0f, 1.0f, 0), q = find(1.5f, 1.0f, 0);
    const auto r = static_cast<std::uint32_t>(sliver.positions.size());
    sliver.positions.emplace_back(1.25f, 1.0f + 5e-7f, 0.0f);
    sliver.triangles.push_back({p, q, r});
  }
  for (const ExtremeCase& c : extreme_cases()) {
    const BakeFile ref = bake(scene, c.options);
    const BakeFile f = bake(sliver, c.options);
    ASSERT_TRUE(all_finite(f.transfer)) << c.name;
    for (std::size_t v = 0; v < sliver.positions.size(); ++v)
      ASSERT_TRUE(f.mesh.normals[v].allFinite() && f.mesh.tangents[v].allFinite()) << v;
    const std::size_t per = ref.transfer.size() / V;
    ASSERT_EQ(f.transfer.size(), per * sliver.positions.size());
    double worst = 0;
    for (std::size_t i = 0; i < ref.transfer.size(); ++i)
      worst = std::max(worst, std::abs(double(f.transfer[i]) - ref.transfer[i]));
    const double ray = one_ray_change(c.options, max_abs(ref.transfer));
    EXPECT_LE(worst, ray) << c.name;
    std::cout << "[ measure  ] slivers, " << c.name << ": max |t - t without slivers| over the "
              << V << " scene vertices " << worst << " (one ray " << ray << "), max |t| over "
              << "the sliver vertices " <<
        [&] {
          double m = 0;
          for (std::size_t i = ref.transfer.size(); i < f.transfer.size(); ++i)
            m = std::max(m, double(std::abs(f.transfer[i])));
          return m;
        }() << "\n";
  }
}

// A closed cavity: an inside-out box (half size 2, facing in) around an outward box (half size
// 0.5). Every ray from either surface hits the other or the same box, so with shadows the
// direct transfer is exactly 0 at every vertex, those on the outer box's concave edges and
// corners included (a ray leaving along the neighbouring wall hits it: host/rays/ray_caster.h; an
// offset of 1e-4 of the diagonal let them pass, up to 0.0547 of the sky), and with bounces
// there is no light to gather: 0 again. Without shadows (V = 1: the light passes the walls) the
// white furnace inside: under constant light L = 1 every bounce b adds albedo^(b+1) times the
// fraction of rays that hit, which is 1 for every vertex, so the radiance is
// sum_{b=0..B} a^(b+1) everywhere.
TEST(BakeExtremes, ClosedCavityTransferIsZeroAndBouncesStayBounded) {
  Mesh cave = make_box(Eigen::Vector3f::Constant(2.0f), 4);
  for (auto& t : cave.triangles) std::swap(t[1], t[2]);  // facing in
  const std::size_t outer = cave.positions.size();
  {
    const Mesh inner = make_box(Eigen::Vector3f::Constant(0.5f), 4);
    const auto base = static_cast<std::uint32_t>(outer);
    cave.positions.insert(cave.positions.end(), inner.positions.begin(), inner.positions.end());
    for (auto t : inner.triangles)
      cave.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  }
  const std::size_t V = cave.positions.size();
  constexpr float kAlbedo = 0.8f;
  BakeOptions o = diffuse_options(2, 256);
  o.material.albedo = Eigen::Vector3f::Constant(kAlbedo);
  const BakeFile direct = bake(cave, o);
  ASSERT_TRUE(all_finite(direct.transfer));
  for (std::size_t v = 0; v < V; ++v)
    for (int j = 0; j < 4; ++j) ASSERT_EQ(direct.transfer[v * 4 + j], 0.0f) << "vertex " << v;
  o.bounces = 3;
  const BakeFile bounced = bake(cave, o);
  ASSERT_TRUE(all_finite(bounced.transfer));
  for (std::size_t v = 0; v < V; ++v)
    for (int j = 0; j < 4; ++j) ASSERT_EQ(bounced.transfer[v * 4 + j], 0.0f) << "vertex " << v;
  // The white furnace without shadows.
  o.shadows = false;
  const BakeFile furnace = bake(cave, o);
  ASSERT_TRUE(all_finite(furnace.transfer));
  const double series = kAlbedo * (1 - std::pow(kAlbedo, 4)) / (1 - kAlbedo);  // sum a^(b+1)
  double lo = 1e30, hi = 0;
  for (std::size_t v = 0; v < V; ++v) {
    const double radiance =
        furnace.transfer[v * 4] * 2 * std::sqrt(std::numbers::pi);  // l_0 = 2 sqrt(pi)
    // Float sums of 256 terms per bounce, four passes: 1e-5 relative.
    ASSERT_NEAR(radiance, series, 1e-5 * series) << "vertex " << v;
    hi = std::max(hi, radiance);
    lo = std::min(lo, radiance);
  }
  std::cout << "[ measure  ] closed cavity, 256 rays: direct and 3-bounce t exactly 0 at all " << V
            << " vertices; unshadowed furnace radiance in [" << lo << ", " << hi << "], series "
            << series << "\n";
}

// A single triangle, tilted (normal (0, -1, 1) / sqrt 2): nothing occludes its vertices, so
//  - diffuse: t_lm = (1/pi) integral over H(n) of y_lm(s) (n . s) ds = (z_l / pi)
//    sqrt(4 pi / (2l + 1)) y_lm(n) (Funk-Hecke, z_l the clamped cosine's zonal coefficients,
//    host/core/sh_projection.h; t_0 = (sqrt(pi) / 2) / pi = 1 / (2 sqrt(pi)) = y_0), within
//    mc_tolerance(Ybar_l, S);
//  - exit: M = C A Rot(F^T) as in GlossyUnshadowedExitMatrixMatchesOperator, now for any view (the
//    matrices are baked in the mesh's frame, so the file's frame is the bake's);
//  - one bounce finds nothing to hit and changes nothing.
TEST(BakeExtremes, SingleTriangleMatchesClosedForm) {
  Mesh tri;
  tri.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 1}};
  tri.triangles = {{0, 1, 2}};
  constexpr int kOrder = 4, kRays = 4096;
  BakeOptions o = diffuse_options(kOrder, kRays);
  const BakeFile f = bake(tri, o);
  o.bounces = 1;
  EXPECT_EQ(bake(tri, o).transfer, f.transfer);
  const auto zonal = sh::clamped_cosine_zonal(kOrder);
  const int N = kOrder * kOrder;
  double worst = 0;
  for (std::size_t v = 0; v < 3; ++v) {
    const Eigen::Vector3d n = f.mesh.normals[v].cast<double>();
    ASSERT_NEAR(n.dot(Eigen::Vector3d(0, -1, 1).normalized()), 1.0, 1e-6);
    const std::vector<double> yn = sh::evaluate(kOrder, n.normalized());
    for (int l = 0; l < kOrder; ++l)
      for (int m = -l; m <= l; ++m) {
        const int i = sh::index(l, m);
        const double expect =
            zonal[l] / std::numbers::pi * std::sqrt(4 * std::numbers::pi / (2 * l + 1)) * yn[i];
        EXPECT_NEAR(f.transfer[v * N + i], expect, mc_tolerance(sh_band_bound(l), kRays))
            << "vertex " << v << " l " << l << " m " << m;
        worst = std::max(worst, std::abs(f.transfer[v * N + i] - expect));
      }
    EXPECT_NEAR(zonal[0] / std::numbers::pi, 0.5 / std::sqrt(std::numbers::pi), 1e-15);
  }
  // Exit matrices.
  BakeOptions g = diffuse_options(3, kRays);
  g.kind = TransferKind::Exit;
  g.material = parse_material("phong:8", {1, 1, 1});
  const BakeFile e = bake(tri, g);
  g.bounces = 1;
  EXPECT_EQ(bake(tri, g).transfer, e.transfer);
  const int Ng = 9;
  const Eigen::MatrixXd C = local_operator(g.material, 3, 3, g.projection);
  const Eigen::MatrixXd A = sh::hemisphere_gram(3);
  double worst_exit = 0;
  std::srand(11);
  for (std::size_t v = 0; v < 3; ++v) {
    const Eigen::Matrix3d F = baked_frame(e, v, g.seed);
    const sh::Rotation to_local(3, F.transpose());
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::VectorXd l = Eigen::VectorXd::Random(Ng);
      const std::vector<double> ll = to_local.apply(std::vector<double>(l.data(), l.data() + Ng));
      const Eigen::VectorXd expect_exit = C * A * Eigen::Map<const Eigen::VectorXd>(ll.data(), Ng);
      for (const Eigen::Vector3d& view :
           {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.5, 0.3, 0.81).normalized()}) {
        const std::vector<double> yv = sh::evaluate(3, view);
        const Eigen::Map<const Eigen::VectorXd> y(yv.data(), Ng);
        const double tol = (C.transpose() * y).norm() * l.norm() * 2 * std::sqrt(double(Ng)) *
                           mc_tolerance(2 * std::numbers::pi * 0.6, kRays);
        const double got = baked_radiance(e, v, view, l), want = y.dot(expect_exit);
        EXPECT_NEAR(got, want, tol) << "vertex " << v;
        worst_exit = std::max(worst_exit, std::abs(got - want) / tol);
      }
    }
  }
  std::cout << "[ measure  ] single triangle, " << kRays << " rays: diffuse max |t - closed form| "
            << worst << " (allowance at l = 3: " << mc_tolerance(sh_band_bound(3), kRays)
            << "); exit radiance error <= " << worst_exit << " of its allowance\n";
}

// One ray per vertex: every output finite (diffuse with shadows and a bounce, glossy exit with a
// bounce), and the estimator unbiased. On an unoccluded flat grid with one cosine-weighted
// sample s shared by all vertices (host/bake/bake.h), vertex v's local transfer is y(s) exactly,
// turned about the normal by v's azimuth. Averaged over vertices and seeds (the scrambled
// sample is a fresh uniform draw per seed), it must approach the closed form z_l / pi for
// m = 0, 0 otherwise. Allowance: four standard errors of that average. t_0 = y_0 for any s;
// t_1^0 = sqrt(3/(4 pi)) s_z, with s_z of mean 2/3 and variance 1/2 - 4/9 = 1/18 under the
// cosine density, one draw per seed; m = +-1: |y| <= sqrt(3/(4 pi)) per vertex, independent
// azimuths, so the seed-and-vertex average has a standard error below Ybar_1 / sqrt(seeds V).
TEST(BakeExtremes, OneRayPerVertexIsFiniteAndUnbiased) {
  {
    PlaneOccluderParams params;
    params.ground_segments = 16;
    params.occluder_segments = 4;
    const Mesh scene = make_plane_occluder(params);
    for (ExtremeCase c : extreme_cases()) {
      c.options.rays = 1;
      c.options.bounces = 1;
      const BakeFile f = bake(scene, c.options);
      EXPECT_TRUE(all_finite(f.transfer)) << c.name;
    }
  }
  const Mesh grid = flat_grid(32);
  const std::size_t V = grid.positions.size();
  constexpr int kSeeds = 32;
  BakeOptions o = diffuse_options(2, 1);
  std::vector<double> mean(4, 0.0);
  for (int seed = 1; seed <= kSeeds; ++seed) {
    o.seed = static_cast<std::uint64_t>(seed);
    const BakeFile f = bake(grid, o);
    ASSERT_TRUE(all_finite(f.transfer));
    for (std::size_t v = 0; v < V; ++v)
      for (int j = 0; j < 4; ++j) mean[j] += f.transfer[v * 4 + j] / double(V * kSeeds);
  }
  const auto zonal = sh::clamped_cosine_zonal(2);
  const double y1 = sh_band_bound(1);
  const double se_z = y1 * std::sqrt(1.0 / 18.0) / std::sqrt(double(kSeeds));
  const double se_xy = y1 / std::sqrt(double(kSeeds * V));
  EXPECT_NEAR(mean[0], zonal[0] / std::numbers::pi, 1e-6);  // constant: exact to float rounding
  EXPECT_NEAR(mean[sh::index(1, 0)], zonal[1] / std::numbers::pi, 4 * se_z);
  EXPECT_NEAR(mean[sh::index(1, -1)], 0.0, 4 * se_xy);
  EXPECT_NEAR(mean[sh::index(1, 1)], 0.0, 4 * se_xy);
  std::cout << "[ measure  ] 1 ray per vertex, " << V << " vertices x " << kSeeds
            << " seeds: mean t = (" << mean[0] << ", " << mean[1] << ", " << mean[2] << ", "
            << mean[3] << "), closed form (" << zonal[0] / std::numbers::pi << ", 0, "
            << zonal[1] / std::numbers::pi << ", 0); standard errors " << se_z << " (m = 0), "
            << se_xy << " (m = +-1)\n";
}

// Many rays: a million per vertex on the four vertices of the flat square, order 2. The bake's
// float sums over S samples are compared with the same sums in double over the same float table
// entries y_j(s_k) / S (so only accumulation differs), and with the closed form (the stratified
// samples integrate this smooth integrand to far below float precision at 1e6 samples). For
// m = 0 (t_0, t_1^0) the rotation into the global frame is about the normal and does not mix
// them; its error is within 8 order u |c| (host/cl/transfer_kernels.h). The accumulation must stay
// within the blocked sum's bound (host/cl/transfer_kernels.h kSumBlock): (min(S, B) + ceil(S/B)) u
// relative for these same-sign terms, 1.2e-4 at S = 1e6, where a plain sequential sum measured
// 3.1e-3 (its bound S u = 6e-2) before the kernels summed in blocks.
TEST(BakeExtremes, MillionRaysPerVertexKeepFloatAccuracy) {
  const Mesh square = flat_square();
  const auto zonal = sh::clamped_cosine_zonal(2);
  const double u = std::ldexp(1.0, -24);
  for (int rays : {10000, 100000, 1000000}) {
    const double accumulation =
        (std::min(rays, kSumBlock) + (rays + kSumBlock - 1) / kSumBlock) * u;
    BakeOptions o = diffuse_options(2, rays);
    const BakeFile f = bake(square, o);
    ASSERT_TRUE(all_finite(f.transfer));
    // The double reference over the bake's own float table entries.
    double ref0 = 0, ref1 = 0;
    for (const auto& s : cosine_hemisphere_samples(rays, o.seed)) {
      const std::vector<double> y = sh::evaluate(2, s.cast<double>().normalized());
      ref0 += static_cast<float>(y[0] * (1.0 / rays));
      ref1 += static_cast<float>(y[sh::index(1, 0)] * (1.0 / rays));
    }
    double err_acc = 0, err_closed = 0;
    for (std::size_t v = 0; v < 4; ++v) {
      const double t0 = f.transfer[v * 4], t1 = f.transfer[v * 4 + sh::index(1, 0)];
      err_acc = std::max({err_acc, std::abs(t0 - ref0) / ref0, std::abs(t1 - ref1) / ref1});
      err_closed = std::max(
          {err_closed, std::abs(t0 - zonal[0] / std::numbers::pi) / (zonal[0] / std::numbers::pi),
           std::abs(t1 - zonal[1] / std::numbers::pi) / (zonal[1] / std::numbers::pi)});
    }
    // Plus the rotation's 8 order u, and for the closed form the sampling error of 1e4 or
    // more stratified samples of a smooth integrand (~S^-1.5, below 1e-6).
    EXPECT_LE(err_acc, accumulation + 8 * 2 * u) << rays << " rays";
    EXPECT_LE(err_closed, accumulation + 8 * 2 * u + 1e-6) << rays << " rays";
    std::cout << "[ measure  ] " << rays << " rays per vertex, order 2: float sum vs double "
              << "reference, relative " << err_acc << "; vs closed form " << err_closed
              << " (bound " << accumulation << "; t_0 " << f.transfer[0] << ", closed form "
              << zonal[0] / std::numbers::pi << ")\n";
  }
}

// The bounce gather at a million rays: inside a closed cube (8 vertices, facing in) without
// shadows, the direct term is albedo y_0 at every vertex (order 1), and the bounce gathers it
// from every ray that hits, so bounce = albedo^2 y_0 h_v, with h_v = 1 - the vertex's escape
// fraction. h_v is measured by the same rays: the shadowed direct bake is albedo y_0 (1 - h_v).
// Each of the three float sums over 1e6 samples (direct, shadowed direct, gather) is within the
// blocked sum's bound, so the bounce matches within three of them.
TEST(BakeExtremes, MillionRayBounceGatherKeepsFloatAccuracy) {
  Mesh cube = make_box(Eigen::Vector3f::Ones(), 1);
  for (auto& t : cube.triangles) std::swap(t[1], t[2]);  // facing in
  constexpr int kRays = 1000000;
  constexpr float kAlbedo = 0.5f;
  BakeOptions o = diffuse_options(1, kRays);
  o.material.albedo = Eigen::Vector3f::Constant(kAlbedo);
  const BakeFile shadowed = bake(cube, o);
  o.shadows = false;
  o.bounces = 1;
  const BakeFile bounced = bake(cube, o);
  const double y0 = sh_band_bound(0), u = std::ldexp(1.0, -24);
  const double bound = (kSumBlock + (kRays + kSumBlock - 1) / kSumBlock) * u;
  double worst = 0;
  for (std::size_t v = 0; v < cube.positions.size(); ++v) {
    const double hit = 1.0 - shadowed.transfer[v] / (kAlbedo * y0);
    const double bounce = bounced.transfer[v] - kAlbedo * y0;  // minus the direct term
    const double expect = kAlbedo * kAlbedo * y0 * hit;
    ASSERT_GT(hit, 0.5) << "vertex " << v;
    worst = std::max(worst, std::abs(bounce - expect) / expect);
  }
  // Three sums, each within `bound` relative, and the direct term's rounding relative to the
  // (smaller) bounce: albedo y_0 bound / (albedo^2 y_0 h) <= 2 bound / (albedo h), h > 0.5.
  EXPECT_LE(worst, 3 * bound + 4 * bound / kAlbedo);
  std::cout << "[ measure  ] " << kRays << "-ray bounce gather in a closed cube: relative error "
            << worst << " (blocked-sum bound per sum " << bound << ")\n";
}

// No NaN or infinity reaches a file: write_bake refuses non-finite transfer (InputError naming
// the file, the count and the first element; tests/io/bake_file_test.cpp covers the message) and
// leaves nothing behind; and a mesh so large that its cross products overflow float
// (coordinates 1e37) stops with a clear error or bakes finite values, never NaN. (bake() also
// checks its own output and throws InternalError naming the vertex rather than return a
// non-finite value; no valid input reaches that check, so it has no test of its own.)
TEST(BakeExtremes, NoNonFiniteValueReachesAFile) {
  const BakeFile good = bake(flat_square(), diffuse_options(2, 64));
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("bake_extremes_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "nan.prtb").string();
  for (float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    BakeFile f = good;
    f.transfer[5] = bad;
    try {
      write_bake(path, f);
      ADD_FAILURE() << "write_bake accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("NaN or infinite"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("vertex 1"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(path));
  }
  for (float scale : {1e30f, 1e37f}) {
    Mesh huge = make_box(Eigen::Vector3f::Ones(), 2);
    for (auto& p : huge.positions) p *= scale;
    BakeOptions o = diffuse_options(2, 64);
    o.bounces = 1;
    o.material.albedo = {0.5f, 0.5f, 0.5f};
    std::string outcome;
    try {
      const BakeFile f = bake(huge, o);
      EXPECT_TRUE(all_finite(f.transfer)) << "scale " << scale;
      write_bake(path, f);
      outcome = "baked and written, all finite";
    } catch (const std::exception& e) {
      outcome = std::string("stopped: ") + e.what();
      EXPECT_FALSE(std::filesystem::exists(path));
    }
    std::cout << "[ measure  ] box scaled by " << scale << ": " << outcome << "\n";
    std::filesystem::remove(path);
  }
  std::filesystem::remove_all(dir);
}

// ---- Baked straight to a file (bake_to_file) ----

class BakeToFile : public prt::test::TempDirTest {
 protected:
  BakeToFile() : TempDirTest("bake_to_file_test") {}
};

// Streamed (the last pass to the file batch by batch) or not (vertex_rays), the file is
// write_bake's of bake(), byte for byte: without and with one to three bounces, one and three
// channels, vectors, exit and incident matrices, a per-vertex albedo, many small batches.
TEST_F(BakeToFile, TheFileIsWriteBakesOfTheBake) {
  const Mesh scene = make_plane_occluder();
  struct Case {
    const char* name;
    TransferKind kind;
    int bounces;
    Eigen::Vector3f albedo;
    bool vertex_albedo = false, vertex_rays = false;
  };
  const Eigen::Vector3f grey(0.5f, 0.5f, 0.5f), coloured(0.8f, 0.5f, 0.2f);
  const Case cases[] = {
      {"diffuse", TransferKind::Diffuse, 0, grey},
      {"diffuse rgb", TransferKind::Diffuse, 0, coloured},
      {"diffuse 1 bounce", TransferKind::Diffuse, 1, grey},
      {"diffuse 1 bounce rgb", TransferKind::Diffuse, 1, coloured},
      {"diffuse 2 bounces", TransferKind::Diffuse, 2, grey},
      {"diffuse 3 bounces", TransferKind::Diffuse, 3, coloured},
      {"diffuse vertex albedo", TransferKind::Diffuse, 1, Eigen::Vector3f::Ones(), true},
      {"diffuse vertex rays", TransferKind::Diffuse, 1, grey, false, true},
      {"exit", TransferKind::Exit, 0, coloured},
      {"exit 1 bounce", TransferKind::Exit, 1, coloured},
      {"exit 2 bounces", TransferKind::Exit, 2, grey},
      {"incident 1 bounce", TransferKind::Incident, 1, coloured},
  };
  for (const Case& c : cases) {
    BakeOptions o = diffuse_options(2, 32);
    o.kind = c.kind;
    o.bounces = c.bounces;
    o.material =
        c.kind == TransferKind::Diffuse ? Material{} : parse_material("phong:8", {1, 1, 1});
    o.material.albedo = c.albedo;
    o.batch_vertices = 7;
    Mesh mesh = scene;
    if (c.vertex_albedo)
      for (std::size_t v = 0; v < mesh.positions.size(); ++v)
        mesh.albedo.emplace_back(0.2f + 0.6f * static_cast<float>(v % 5) / 4.0f, 0.5f, 0.3f);
    if (c.vertex_rays) o.vertex_rays = std::vector<int>(mesh.positions.size(), 16);
    if (c.vertex_rays)
      for (std::size_t v = 0; v < mesh.positions.size(); v += 3) o.vertex_rays[v] = 32;
    write_bake(path("whole.prtb"), bake(mesh, o));
    BakeStats stats;
    const BakeFile streamed = bake_to_file(Mesh(mesh), path("streamed.prtb"), o, &stats);
    EXPECT_TRUE(streamed.transfer.empty()) << c.name;
    EXPECT_EQ(stats.vertices, mesh.positions.size()) << c.name;
    EXPECT_EQ(prt::test::read_bytes(path("streamed.prtb")),
              prt::test::read_bytes(path("whole.prtb")))
        << c.name;
  }
  EXPECT_EQ(files(), (std::vector<std::string>{"streamed.prtb", "whole.prtb"}));
}

// A file that cannot be written fails the bake before any pass, leaving nothing.
TEST_F(BakeToFile, AnUnwritableFileFailsTheBake) {
  const std::string p = path("missing/out.prtb");
  prt::test::expect_input_error([&] { bake_to_file(flat_square(), p, diffuse_options(2, 16)); }, p,
                                "");
  EXPECT_TRUE(files().empty());
}

// ---- Rays per vertex (BakeOptions::vertex_rays) ----

// Counts cycling over three levels, so every level is spread over the whole mesh (the
// permutation into contiguous levels is exercised, not a no-op).
std::vector<int> cycling_counts(std::size_t vertices, std::initializer_list<int> levels) {
  std::vector<int> counts(vertices);
  const std::vector<int> l(levels);
  for (std::size_t v = 0; v < vertices; ++v) counts[v] = l[(v * 7 + v / 5) % l.size()];
  return counts;
}

TEST(BakeAdaptive, EachVertexMatchesTheUniformBakeAtItsCountBitForBit) {
  const Mesh scene = make_plane_occluder({4.0f, 8, 1.0f, 1.0f, 2});
  for (TransferKind kind : {TransferKind::Diffuse, TransferKind::Exit}) {
    BakeOptions o = diffuse_options(3, 64);
    if (kind == TransferKind::Exit) {
      o.kind = kind;
      o.material = parse_material("phong:8", {0.7f, 0.7f, 0.7f});
    }
    o.vertex_rays = cycling_counts(scene.positions.size(), {32, 256, 64});
    BakeStats stats;
    const BakeFile adaptive = bake(scene, o, &stats);
    ASSERT_EQ(stats.levels.size(), 3u);
    std::uint64_t expected_rays = 0;
    for (int r : o.vertex_rays) expected_rays += static_cast<std::uint64_t>(r);
    EXPECT_EQ(stats.rays, expected_rays);
    EXPECT_EQ(adaptive.header.rays, 256u);
    std::size_t level_vertices = 0;
    for (const auto& l : stats.levels) level_vertices += l.vertices;
    EXPECT_EQ(level_vertices, scene.positions.size());
    const std::size_t width = adaptive.transfer.size() / scene.positions.size();
    for (int rays : {32, 64, 256}) {
      BakeOptions u = o;
      u.vertex_rays.clear();
      u.rays = rays;
      const BakeFile uniform = bake(scene, u);
      std::size_t checked = 0;
      for (std::size_t v = 0; v < scene.positions.size(); ++v) {
        if (o.vertex_rays[v] != rays) continue;
        ++checked;
        for (std::size_t i = 0; i < width; ++i)
          ASSERT_EQ(adaptive.transfer[v * width + i], uniform.transfer[v * width + i])
              << to_string(kind) << " vertex " << v << " at " << rays << " rays, entry " << i;
      }
      EXPECT_GT(checked, 10u);
    }
    EXPECT_EQ(adaptive.mesh.positions, scene.positions);  // the file keeps the mesh's order
  }
}

TEST(BakeAdaptive, BouncesCastEachVertexsCountAndStayCloseToTheUniformBake) {
  const Mesh scene = make_plane_occluder({4.0f, 8, 1.0f, 1.0f, 2});
  for (TransferKind kind : {TransferKind::Diffuse, TransferKind::Exit}) {
    BakeOptions o = diffuse_options(3, 512);
    o.bounces = 1;
    o.material.albedo = {0.8f, 0.6f, 0.4f};
    if (kind == TransferKind::Exit) {
      o.kind = kind;
      o.material = parse_material("phong:4", {0.8f, 0.6f, 0.4f});
    }
    const BakeFile uniform = bake(scene, o);
    o.vertex_rays = cycling_counts(scene.positions.size(), {256, 1024, 512});
    BakeStats stats;
    const BakeFile adaptive = bake(scene, o, &stats);
    std::uint64_t expected_rays = 0;
    for (int r : o.vertex_rays) expected_rays += 2 * static_cast<std::uint64_t>(r);
    EXPECT_EQ(stats.rays, expected_rays);  // direct and bounce rays, each vertex's own count
    ASSERT_EQ(adaptive.transfer.size(), uniform.transfer.size());
    double num = 0, den = 0;
    for (std::size_t i = 0; i < uniform.transfer.size(); ++i) {
      ASSERT_TRUE(std::isfinite(adaptive.transfer[i]));
      num += std::pow(adaptive.transfer[i] - uniform.transfer[i], 2);
      den += std::pow(uniform.transfer[i], 2);
    }
    // Two estimates of one transfer with 256-1024 stratified rays: a mix-up of vertices
    // (a wrong permutation, a bounce reading the wrong rows) differs by O(1).
    const double rel = std::sqrt(num / den);
    EXPECT_LT(rel, 0.02) << to_string(kind);
    std::cout << "[ measure  ] " << to_string(kind) << " 1 bounce, 256/512/1024 rays per vertex "
              << "against 512 everywhere: relative RMS difference " << rel << "\n";
    // One count for every vertex through vertex_rays is the uniform bake exactly.
    o.vertex_rays.assign(scene.positions.size(), 512);
    EXPECT_EQ(bake(scene, o).transfer, uniform.transfer) << to_string(kind);
  }
}

TEST(BakeAdaptive, BadCountsAreRejectedNamingTheOption) {
  const Mesh scene = flat_square();
  auto rejects = [&](std::vector<int> counts, const std::string& what) {
    BakeOptions o = diffuse_options(2, 64);
    o.vertex_rays = std::move(counts);
    try {
      bake(scene, o);
      ADD_FAILURE() << "accepted " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("vertex_rays"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  rejects({64, 64, 64}, "3 counts for a mesh of 4 vertices");
  rejects({64, 0, 64, 64}, "vertex 1 has 0 rays");
  rejects({64, 64, 64, (1 << 24) + 1}, "vertex 3");
  Mesh big = make_plane_occluder({4.0f, 8, 1.0f, 1.0f, 2});
  BakeOptions o = diffuse_options(2, 64);
  for (std::size_t v = 0; v < big.positions.size(); ++v)
    o.vertex_rays.push_back(1 + static_cast<int>(v % (kMaxRayLevels + 1)));
  EXPECT_THROW(validate_bake_options(o), InputError);
}

}  // namespace
