#include "host/bake/subsurface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <numbers>

#include "host/core/dipole.h"
#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"

namespace prt {
namespace {

const char* kDevice = "pthread";
// Two PoCL devices, for the split across devices.
const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();

// The square [-1, 1]^2 in z = 0, n x n vertices, facing +z.
Mesh grid_plane(int n) {
  Mesh m;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      m.positions.push_back({-1.0f + 2.0f * static_cast<float>(i) / static_cast<float>(n - 1),
                             -1.0f + 2.0f * static_cast<float>(j) / static_cast<float>(n - 1),
                             0.0f});
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const std::uint32_t a = static_cast<std::uint32_t>(j * n + i), b = a + 1,
                          c = a + static_cast<std::uint32_t>(n), d = c + 1;
      m.triangles.push_back({a, b, d});
      m.triangles.push_back({a, d, c});
    }
  return m;
}

Medium grey_medium(double sigma_s, double sigma_a) {
  Medium m;
  m.sigma_s.setConstant(sigma_s);
  m.sigma_a.setConstant(sigma_a);
  return m;
}

BakeOptions subsurface_options(const Medium& medium, int order, int rays) {
  BakeOptions o;
  o.order = order;
  o.rays = rays;
  o.device = kDevice;
  o.material.medium = medium;
  o.material.albedo = total_diffuse_reflectance(medium).cast<float>();
  return o;
}

// The radiance of vertex v, channel c, under constant unit radiance (l_0 = 2 sqrt(pi)).
double uniform_radiance(const BakeFile& f, std::size_t v, int c) {
  const std::size_t cols = f.header.cols(), ch = f.header.channels;
  return f.transfer[(v * ch + static_cast<std::size_t>(c)) * cols] * 2 * std::sqrt(std::numbers::pi);
}

// The flat slab of a grid point sampling: the profile peaks at the scale z_r, here 2.4 edges,
// and the vertex sum of a peaked integrand is good to about a percent at that resolution
// (measured: 0.13% for the brute-force sum, 0.5% with the default tree).
constexpr double kSlabTol = 0.01;

TEST(Subsurface, FlatSlabUnderUniformLightReflectsTotalDiffuseReflectance) {
  const Medium m = grey_medium(20, 1);  // alpha' 0.952, z_r 0.048, 1 / sigma_tr 0.126
  const double rd = make_dipole(m, 0).total();
  const BakeFile f = bake(grid_plane(101), subsurface_options(m, 1, 64));
  ASSERT_EQ(f.header.channels, 1u);
  double worst = 0;
  std::size_t inner = 0;
  for (std::size_t v = 0; v < f.mesh.positions.size(); ++v) {
    const double L = uniform_radiance(f, v, 0);
    // Energy: no vertex leaves more than the unit irradiance it receives (E / pi = 1).
    EXPECT_LE(L, 1.0) << "vertex " << v;
    const Eigen::Vector3f p = f.mesh.positions[v];
    if (std::max(std::abs(p.x()), std::abs(p.y())) > 0.2f) continue;  // 0.8 from the edge
    worst = std::max(worst, std::abs(L / rd - 1));
    ++inner;
  }
  std::cout << "[ measure  ] slab: R_d " << rd << ", worst relative error over " << inner
            << " inner vertices " << worst << "\n";
  EXPECT_LE(worst, kSlabTol);
}

TEST(Subsurface, NoLightLeavesMoreThanEnters) {
  // A closed sphere under constant light: the area-weighted exitance never exceeds the
  // area-weighted irradiance (R_d < 1 and the sum is a convolution of unit-or-less mass).
  Medium m;
  m.sigma_s = Eigen::Vector3d(5, 8, 12);
  m.sigma_a = Eigen::Vector3d(0.01, 0.05, 0.2);
  const BakeFile f = bake(make_sphere(3), subsurface_options(m, 1, 64));
  ASSERT_EQ(f.header.channels, 3u);
  for (int c = 0; c < 3; ++c)
    for (std::size_t v = 0; v < f.mesh.positions.size(); ++v)
      EXPECT_LE(uniform_radiance(f, v, c), 1.0) << "vertex " << v << " channel " << c;
}

// The hierarchy's error against the brute-force sum over every point (relative RMS over every
// value), at the default theta, size limit and cut-off: measured 2e-3 here (docs/subsurface.md).
constexpr double kHierarchyTol = 5e-3;

TEST(Subsurface, HierarchyMatchesBruteForceSum) {
  Medium m;
  m.sigma_s = Eigen::Vector3d(7, 9, 10);
  m.sigma_a = Eigen::Vector3d(0.3, 1.5, 4);
  const Mesh sphere = make_sphere(4);
  const BakeOptions o = subsurface_options(m, 3, 64);
  DipoleTreeOptions brute;
  brute.theta = 0;
  brute.tail_fraction = 0;
  const BakeFile tree = bake(sphere, o);
  const BakeFile all = bake_subsurface(sphere, o, nullptr, {}, brute);
  ASSERT_EQ(tree.transfer.size(), all.transfer.size());
  double e2 = 0, r2 = 0;
  for (std::size_t i = 0; i < all.transfer.size(); ++i) {
    e2 += std::pow(double(tree.transfer[i]) - all.transfer[i], 2);
    r2 += std::pow(double(all.transfer[i]), 2);
  }
  const double rel = std::sqrt(e2 / r2);
  std::cout << "[ measure  ] hierarchy vs brute force: relative RMS " << rel << "\n";
  EXPECT_LE(rel, kHierarchyTol);
  EXPECT_GT(rel, 0.0);  // the tree did stand in for points
}

TEST(Subsurface, NoScatteringGivesNoSubsurfaceLight) {
  const BakeFile f = bake(make_sphere(2), subsurface_options(grey_medium(1e-9, 1), 2, 32));
  for (float x : f.transfer) EXPECT_LE(std::abs(x), 1e-8f);
}

TEST(Subsurface, TinyMeanFreePathIsLambertWithAlbedoRd) {
  // Mean free path 1e-5 against edges near 0.1: the light leaves where it entered.
  const Medium m = grey_medium(1e5, 1e3);
  const float rd = static_cast<float>(make_dipole(m, 0).total());
  for (int bounces : {0, 1}) {
    BakeOptions o = subsurface_options(m, 3, 64);
    o.bounces = bounces;
    const Mesh mesh = make_torus(1.0f, 0.4f, 24, 12);
    const BakeFile ss = bake(mesh, o);
    BakeOptions l = o;
    l.material = Material();
    l.material.albedo.setConstant(rd);
    const BakeFile lambert = bake(mesh, l);
    ASSERT_EQ(ss.transfer.size(), lambert.transfer.size());
    double worst = 0, scale = 0;
    for (std::size_t i = 0; i < ss.transfer.size(); ++i) {
      worst = std::max(worst, std::abs(double(ss.transfer[i]) - lambert.transfer[i]));
      scale = std::max(scale, std::abs(double(lambert.transfer[i])));
    }
    EXPECT_LE(worst, 1e-5 * scale) << bounces << " bounces";
  }
}

TEST(Subsurface, ExitMatricesAreTheLayerOverTheMedium) {
  Medium m;
  m.sigma_s = Eigen::Vector3d(7, 9, 10);
  m.sigma_a = Eigen::Vector3d(0.3, 1.5, 4);
  const Mesh sphere = make_sphere(2);
  BakeOptions d = subsurface_options(m, 3, 64);
  const BakeFile vec = bake(sphere, d);
  BakeOptions e = d;
  e.kind = TransferKind::Exit;
  e.material.kind = Material::Kind::Phong;
  e.material.exponent = 16;
  const BakeFile mat = bake(sphere, e);
  BakeOptions g;
  g.order = 3;
  g.rays = 64;
  g.device = kDevice;
  g.kind = TransferKind::Exit;
  g.material.kind = Material::Kind::Phong;
  g.material.exponent = 16;
  const BakeFile layer = bake(sphere, g);
  ASSERT_EQ(mat.header.channels, 3u);
  ASSERT_EQ(mat.header.kind, TransferKind::Exit);
  const std::size_t V = sphere.positions.size(), per = 81, cols = 9;
  const double f0 = normal_fresnel_reflectance(m.eta);
  const double w = (1 - f0) * std::sqrt(4 * std::numbers::pi);
  double worst = 0;
  for (std::size_t v = 0; v < V; ++v)
    for (std::size_t c = 0; c < 3; ++c)
      for (std::size_t i = 0; i < per; ++i) {
        double want = f0 * layer.transfer[v * per + i];
        if (i < cols) want += w * vec.transfer[(v * 3 + c) * cols + i];
        worst = std::max(worst, std::abs(mat.transfer[(v * 3 + c) * per + i] - want));
      }
  EXPECT_LE(worst, 1e-6);
  EXPECT_EQ(mat.header.material, "subsurface:7,9,10,0.3,1.5,4,1.3+phong:16");
}

TEST(Subsurface, TheGatherSplitOverDevicesChangesNothing) {
  ASSERT_TRUE(kPoclDevicesSet);
  Medium m;
  m.sigma_s = Eigen::Vector3d(7, 9, 10);
  m.sigma_a = Eigen::Vector3d(0.3, 1.5, 4);
  BakeOptions o = subsurface_options(m, 2, 16);
  const Mesh big = make_sphere(5);  // 10242 vertices: three chunks of 4096 over two devices
  o.device = "basic,pthread";
  const BakeFile both = bake(big, o);
  o.device = "pthread";
  const BakeFile alone = bake(big, o);
  EXPECT_EQ(both.transfer, alone.transfer);
}

TEST(Subsurface, ExtremeScalesGiveTheSameTransfer) {
  // The mesh times 2^-70 and 2^85 with the coefficients times 2^70 and 2^-85: the same
  // material in other units. The gather runs in the range-scaled frame, where every quantity
  // is the unit scale's times an exact power of two.
  Medium m;
  m.sigma_s = Eigen::Vector3d(7, 9, 10);
  m.sigma_a = Eigen::Vector3d(0.3, 1.5, 4);
  const Mesh unit = make_sphere(3);
  const BakeFile ref = bake(unit, subsurface_options(m, 2, 16));
  for (int e : {-70, 85}) {
    Mesh mesh = unit;
    for (auto& p : mesh.positions) p *= std::ldexp(1.0f, e);
    Medium scaled = m;
    scaled.sigma_s *= std::ldexp(1.0, -e);
    scaled.sigma_a *= std::ldexp(1.0, -e);
    const BakeFile f = bake(mesh, subsurface_options(scaled, 2, 16));
    EXPECT_EQ(f.transfer, ref.transfer) << "2^" << e;
  }
}

TEST(Subsurface, KindsItCannotBakeAreRefused) {
  BakeOptions o = subsurface_options(grey_medium(1, 0.1), 2, 16);
  o.kind = TransferKind::Incident;
  EXPECT_THROW(validate_bake_options(o), InputError);
  o.kind = TransferKind::Exit;  // no layer
  EXPECT_THROW(validate_bake_options(o), InputError);
  o.kind = TransferKind::Diffuse;
  o.material.kind = Material::Kind::Phong;
  o.material.exponent = 8;
  try {
    validate_bake_options(o);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "kind");
  }
  o.material.kind = Material::Kind::Lambert;
  o.material.medium->sigma_a[1] = -1;
  EXPECT_THROW(validate_bake_options(o), InputError);
}

TEST(Subsurface, MediumScaleIsClassified) {
  std::string why;
  EXPECT_EQ(classify_medium_scale(grey_medium(1e5, 1e3), 0.1, 2, &why),
            MediumScale::BelowVertexSpacing);
  EXPECT_NE(why.find("Lambert"), std::string::npos);
  EXPECT_EQ(classify_medium_scale(grey_medium(0.01, 0.001), 0.1, 2, &why),
            MediumScale::BeyondMesh);
  EXPECT_NE(why.find("extent"), std::string::npos);
  EXPECT_EQ(classify_medium_scale(grey_medium(20, 1), 0.02, 2, &why), MediumScale::Resolved);
  EXPECT_TRUE(why.empty());
}

}  // namespace
}  // namespace prt
