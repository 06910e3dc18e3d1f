// The PIFu transfer: their basis, direction map, vertex normals, offset and estimate.
#include "host/bake/pifu.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/mesh/mesh_gen.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;
// Rounding of the hard-coded polynomials against sh::evaluate's recurrence.
constexpr double kBasisTolerance = 1e-12;

// Their basis has the Condon-Shortley phase: Y_1^1 = -sqrt(3/(4 pi)) sin(theta) cos(phi).
TEST(PifuSh, HasTheCondonShortleyPhaseInTheirAngles) {
  double y[kPifuCoeffs];
  pifu_sh(kPi / 2, 0, y);  // theta = 90 degrees, phi = 0
  EXPECT_NEAR(y[3], -std::sqrt(3 / (4 * kPi)), kBasisTolerance);
  EXPECT_NEAR(y[1], 0, kBasisTolerance);
  EXPECT_NEAR(y[0], std::sqrt(1 / (4 * kPi)), kBasisTolerance);
  pifu_sh(kPi / 2, kPi / 2, y);
  EXPECT_NEAR(y[1], -std::sqrt(3 / (4 * kPi)), kBasisTolerance);
  // Band 2, m = 1 at theta = 45 degrees, phi = 0: sqrt(2) K_2^1 P_2^1 = -sqrt(15/(4 pi)) c s.
  pifu_sh(kPi / 4, 0, y);
  EXPECT_NEAR(y[7], -std::sqrt(15 / (4 * kPi)) * 0.5, kBasisTolerance);
}

// The identity docs/datasets.md states: their basis at (theta, phi) is prt's basis (no
// Condon-Shortley phase, host/core/sh.h) at their direction d(theta, phi), because their
// direction map turns the azimuth by pi, which flips odd m exactly as the phase does.
TEST(PifuSh, EqualsPrtsBasisAtTheirDirection) {
  for (double theta = 0.05; theta < kPi; theta += 0.3)
    for (double phi = 0; phi < 2 * kPi; phi += 0.4) {
      double theirs[kPifuCoeffs], ours[kPifuCoeffs];
      pifu_sh(theta, phi, theirs);
      const Eigen::Vector3d d = pifu_direction(theta, phi);
      EXPECT_NEAR(d.norm(), 1, 1e-15);
      EXPECT_NEAR(d.z(), std::cos(theta), 1e-15);
      sh::evaluate(3, d, ours);
      for (int k = 0; k < kPifuCoeffs; ++k)
        EXPECT_NEAR(theirs[k], ours[k], kBasisTolerance) << theta << " " << phi << " " << k;
    }
}

// trimesh's vertex_normals: angle-weighted unit face normals; unreferenced vertices zero.
TEST(PifuNormals, AngleWeightedAndZeroWhenUnused) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {7, 7, 7}};
  // Three faces of the corner of a cube at the origin, facing away (-x, -y, -z).
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}};
  const auto n = trimesh_vertex_normals(m);
  EXPECT_TRUE(n[0].isApprox(Eigen::Vector3d(-1, -1, -1).normalized(), 1e-12));
  EXPECT_EQ(n[4], Eigen::Vector3d::Zero());
  // Vertex 1 (x = 1): faces -z and -y, each with a 45-degree corner: equal weights.
  EXPECT_TRUE(n[1].isApprox(Eigen::Vector3d(0, -1, -1).normalized(), 1e-12));
  // The offset: 1e-3 x the smallest extent of the used vertices (the unused one ignored).
  EXPECT_DOUBLE_EQ(pifu_offset(m), 1e-3);
}

// An open upward square, lit from the whole upper hemisphere: the clamped-cosine integrals
// pi Y_0^0 (coefficient 0), (2 pi / 3) sqrt(3/(4 pi)) (coefficient 2, z), 0 for x and y. A small
// downward triangle 1 below gives the box a height (a flat mesh's offset is 0, as theirs).
TEST(PifuBounce, UnoccludedIntegralsAndZeroRows) {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {3, 3, 3},
                 {0, 0, -1}, {0.1f, 0, -1}, {0, 0.1f, -1}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {5, 7, 6}};
  PifuOptions o;
  o.n = 64;
  const std::vector<double> b = pifu_bounce(m, o);
  ASSERT_EQ(b.size(), 8u * kPifuCoeffs);
  // Monte Carlo error of 4096 stratified directions on these smooth integrands: below 5e-3.
  constexpr double kMonteCarlo = 5e-3;
  for (int v = 0; v < 4; ++v) {
    EXPECT_NEAR(b[v * 9 + 0], kPi * std::sqrt(1 / (4 * kPi)), kMonteCarlo);
    EXPECT_NEAR(b[v * 9 + 2], 2 * kPi / 3 * std::sqrt(3 / (4 * kPi)), kMonteCarlo);
    EXPECT_NEAR(b[v * 9 + 1], 0, kMonteCarlo);
    EXPECT_NEAR(b[v * 9 + 3], 0, kMonteCarlo);
  }
  for (int k = 0; k < kPifuCoeffs; ++k) EXPECT_EQ(b[4 * 9 + k], 0.0);  // unreferenced
  // Deterministic for a seed; another seed moves the estimate within the noise.
  EXPECT_EQ(pifu_bounce(m, o), b);
  o.seed = 1;
  EXPECT_NE(pifu_bounce(m, o), b);
  o.n = 0;
  EXPECT_THROW(pifu_bounce(m, o), InputError);
}

}  // namespace
}  // namespace prt
