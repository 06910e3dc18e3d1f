// The bake end to end on generated scenes with closed-form answers (DESIGN.md 2.3, 2.4).
#include "host/bake.h"

#include <gtest/gtest.h>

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
