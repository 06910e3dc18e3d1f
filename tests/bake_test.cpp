// The bake end to end on generated scenes with closed-form answers (DESIGN.md 2.3, 2.4).
#include "host/bake.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "host/brdf.h"
#include "host/error.h"
#include "host/hemisphere_gram.h"
#include "host/mesh_frames.h"
#include "host/mesh_gen.h"
#include "host/quadrature.h"
#include "host/sampling.h"
#include "host/sh.h"
#include "host/sh_projection.h"
#include "host/sh_rotation.h"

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
// host/sampling.h do better, so a failure means a wrong integrand, not bad luck.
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
        const double expect = m == 0 ? zonal[l] / M_PI : 0.0;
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
    EXPECT_NEAR(f.transfer[v * 9] * 2.0 * std::sqrt(M_PI), 1.0, kFloatSum);
}

TEST(Bake, VertexAtBottomOfClosedBoxGetsZero) {
  Mesh box = make_box();
  for (auto& t : box.triangles) std::swap(t[1], t[2]);  // normals inwards: every ray hits a wall
  const BakeFile f = bake(box, diffuse_options(3, 256));
  // Vertices of the floor away from its edges. (Rays from a vertex on a concave edge that
  // graze the neighbouring wall within the self-intersection offset pass it: a known light
  // leak in creases, bounded by the offset, host/ray_caster.h.)
  int checked = 0;
  for (std::size_t v = 0; v < box.positions.size(); ++v) {
    const Eigen::Vector3f p = box.positions[v];
    if (p.z() != -1.0f || std::abs(p.x()) > 0.9f || std::abs(p.y()) > 0.9f) continue;
    for (int j = 0; j < 9; ++j) ASSERT_EQ(f.transfer[v * 9 + j], 0.0f) << "vertex " << v;
    ++checked;
  }
  EXPECT_EQ(checked, 49);  // make_box(): 8 x 8 segments, the 7 x 7 interior floor vertices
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
        M_PI - plane_occluder_projected_solid_angle(params, p.x(), p.y());
    // t_0 = (1/pi) y_0 * integral of V cos = y_0 * unoccluded / pi.
    const double expect = 0.5 / std::sqrt(M_PI) * unoccluded / M_PI;
    EXPECT_NEAR(f.transfer[v], expect, mc_tolerance(0.5 / std::sqrt(M_PI), kRays))
        << "at (" << p.x() << ", " << p.y() << ")";
    ++checked;
  }
  EXPECT_GT(checked, 100);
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
// matrix), so the exit matrix must equal C A Rot(F^T) with C = local_operator (host/bake.h).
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
      const double tol =
          cy.norm() * l.norm() * 2 * std::sqrt(double(N)) * mc_tolerance(2 * M_PI * 0.6, kRays);
      EXPECT_NEAR(baked, expect, tol) << "vertex " << v;
    }
  }
}

// The frame the bake used for vertex v, as an exit bake stores it: the file's (tangent,
// bitangent, normal) are F_p, the mesh's frame turned about the normal by the vertex's azimuth
// (host/bake.h). The exit side of M_p, and the BRDF's tangent, are in this frame.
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
      const double phi = 2 * M_PI * (k + 0.37) / kPhi;
      const Eigen::Vector3d s(r * std::cos(phi), r * std::sin(phi), sz);
      sh::evaluate(order, (F * s).normalized(), y.data());
      const double L = Eigen::Map<const Eigen::VectorXd>(y.data(), l.size()).dot(l);
      sum += z.weights[i] * (2 * M_PI / kPhi) * L * brdf(m, v_local, s) * sz;
    }
  }
  return sum;
}

// How much better than plain Monte Carlo the bake's samples (Owen-scrambled Sobol,
// host/sampling.h) integrate a smooth integrand: tests/sampling_test.cpp asserts at least 10 at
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
      const double phi = 2 * M_PI * (k + 0.5) / kPhi;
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
  return mc_tolerance(2 * M_PI * sd, samples) / kSobolGain;
}

// For an unshadowed vertex, y(v_local) . (M_p l) must be the exit radiance
//   integral over H of L(s) f(v, s) s_z ds,
// computed here by brute force with host/brdf.h's brdf(), for Phong and isotropic and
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
  // The untruncated exit radiance g(v) . l_local (host/brdf.h brdf_light_row) against the brute
  // force: both integrate the same BRDF, with different rules (~1e-7 apart).
  constexpr double kExactRow = 1e-5;
  const int N = kOrder * kOrder;
  Eigen::VectorXd l(N);  // a smooth, mostly positive sky: 1 + 0.3 x + 0.5 z + ...
  l << 2 * std::sqrt(M_PI), 0.2, 0.9, -0.3, 0.15, -0.1, 0.25, 0.1, -0.12;
  const Eigen::MatrixXd A = sh::hemisphere_gram(kOrder);
  // Global views (over the plane, normal +z): normal, 30, 45 and 60 degrees at assorted azimuths.
  std::vector<Eigen::Vector3d> views;
  for (auto [theta, phi] : {std::pair{0.0, 0.0}, std::pair{30.0, 40.0}, std::pair{45.0, 200.0},
                            std::pair{60.0, 300.0}, std::pair{60.0, 110.0}}) {
    const double t = theta * M_PI / 180, p = phi * M_PI / 180;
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
        EXPECT_NEAR(fit, brute, c.truncation) << c.material << ", vertex " << v << ", view "
                                              << w.transpose();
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
              << "), |baked - brute force| <= " << worst_baked << " (sampling allowance <= "
              << worst_tol << ")\n";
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
  l[0] = 2 * std::sqrt(M_PI);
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

// Matrices are baked in the mesh's own frame, the one the file stores (host/bake.h): a turn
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
              << "radiance to the normal under L = 1, summed over vertices: " << energy[0]
              << ", " << energy[1] << ", " << energy[2] << " for 0, 1, 2 bounces\n";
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
    const double y0 = 0.5 / std::sqrt(M_PI), scale = kind == TransferKind::Diffuse ? 1.0 : y0;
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
    const Eigen::MatrixXd M = Eigen::Map<const Mat>(exit.transfer.data() + v * N * N, N, N)
                                  .cast<double>();
    const Eigen::MatrixXd T = Eigen::Map<const Mat>(incident.transfer.data() + v * N * N, N, N)
                                  .cast<double>();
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
  expect_error(o, "--order");
  o = {};
  o.rays = -5;
  expect_error(o, "--rays");
  o = {};
  o.bounces = -1;
  expect_error(o, "--bounces");
  o = {};
  o.material = parse_material("phong:10", {1, 1, 1});
  expect_error(o, "--kind");  // glossy material with diffuse vectors
  o.kind = TransferKind::Exit;
  o.order = 11;
  expect_error(o, "--order");
  EXPECT_THROW(parse_material("blinn:3", {1, 1, 1}), InputError);
  EXPECT_THROW(parse_material("phong:-2", {1, 1, 1}), InputError);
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

}  // namespace
