// Tests of host/core/sh_rotation.h: the rotation contract g(s) = f(R^T s) against evaluation, group
// properties (composition, inverse, orthogonality), the closed form about z, bad input.
#include "host/core/sh_rotation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <stdexcept>
#include <vector>

#include "host/core/sh.h"
#include "host/core/sh_check.h"

namespace prt::sh {
namespace {

constexpr double kPi = std::numbers::pi;

// Rotation accuracy up to order 31, the header's bound. Measured: evaluation-at-rotated-
// directions 6e-15 (order 10) to 4e-14 (order 31) on basis functions; composition and
// inverse 2e-14; block orthogonality 5e-15. The Ivanic-Ruedenberg recurrence builds band l
// from band l-1, so rounding grows slowly with l; 1e-12 leaves more than 10x margin while a
// wrong sign or index in any of the u, v, w terms gives errors of order 0.1.
constexpr double kRotationTolerance = 1e-12;
// The closed form about z uses cos(m a), sin(m a) from libm (1 ulp); the recurrence reaches
// the same numbers through 30 bands of products. Same budget.
constexpr double kZRotationTolerance = 1e-12;

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  // A normalised 4D Gaussian is a uniform unit quaternion, hence a uniform rotation.
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
      .normalized()
      .toRotationMatrix();
}

std::vector<Eigen::Vector3d> random_directions(int count, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  while (static_cast<int>(out.size()) < count) {
    Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
    if (v.norm() > 1e-3) out.push_back(v.normalized());
  }
  return out;
}

Eigen::MatrixXd full_matrix(const Rotation& rot) {
  const int n = num_coeffs(rot.order());
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(n, n);
  for (int l = 0; l < rot.order(); ++l) D.block(l * l, l * l, 2 * l + 1, 2 * l + 1) = rot.band(l);
  return D;
}

TEST(ShRotation, BandOneIsRPermutedToYZX) {
  std::mt19937 rng(1);
  const Eigen::Matrix3d R = random_rotation(rng);
  const Rotation rot(2, R);
  const int perm[3] = {1, 2, 0};  // m = -1, 0, 1 are y, z, x
  ASSERT_EQ(rot.band(0).rows(), 1);
  EXPECT_EQ(rot.band(0)(0, 0), 1.0);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(rot.band(1)(i, j), R(perm[i], perm[j]), 1e-15);
  }
}

TEST(ShRotation, QuarterTurnAboutXMovesYToZ) {
  // Rx(90 deg) maps +y to +z. f(s) = s_y rotated is g(s) = f(R^T s) = s_z: the whole y
  // coefficient moves to z (index 1 -> index 2).
  const Eigen::Matrix3d R = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Rotation rot(2, R);
  const std::vector<double> g = rot.apply(std::vector<double>{0.0, 1.0, 0.0, 0.0});
  EXPECT_NEAR(g[0], 0.0, 1e-15);
  EXPECT_NEAR(g[1], 0.0, 1e-15);
  EXPECT_NEAR(g[2], 1.0, 1e-15);
  EXPECT_NEAR(g[3], 0.0, 1e-15);
}

// Every column at once: g = D e_i must satisfy y(R s) . D e_i = y_i(s), i.e.
// D^T y(R s) = y(s) for every s. Returns the max error over directions.
double basis_rotation_error(int order, const Eigen::Matrix3d& R,
                            const std::vector<Eigen::Vector3d>& dirs) {
  const Rotation rot(order, R);
  const Eigen::MatrixXd D = full_matrix(rot);
  double worst = 0.0;
  for (const Eigen::Vector3d& s : dirs) {
    const std::vector<double> ys = evaluate(order, s);
    const std::vector<double> yrs = evaluate(order, R * s);
    const Eigen::VectorXd lhs =
        D.transpose() * Eigen::Map<const Eigen::VectorXd>(yrs.data(), D.rows());
    for (Eigen::Index i = 0; i < lhs.size(); ++i) {
      worst = std::max(worst, std::abs(lhs(i) - ys[static_cast<std::size_t>(i)]));
    }
  }
  return worst;
}

TEST(ShRotation, RotatingCoefficientsEqualsEvaluatingAtRotatedDirections) {
  std::mt19937 rng(2);
  for (int order : {2, 3, 10, 30, 31}) {
    double worst = 0.0;
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::Matrix3d R = random_rotation(rng);
      worst = std::max(worst, basis_rotation_error(order, R, random_directions(40, rng)));
    }
    const double check = rotation_error(order, 17);
    std::printf("rotation order %d: basis max err = %.3g, sh_check rotation_error = %.3g\n", order,
                worst, check);
    RecordProperty("rotation_error_order_" + std::to_string(order), std::to_string(check));
    EXPECT_LE(worst, kRotationTolerance) << "order " << order;
    EXPECT_LE(check, kRotationTolerance) << "order " << order;
  }
}

TEST(ShRotation, CompositionMatchesProductOfMatrices) {
  std::mt19937 rng(3);
  for (int order : {10, 30, 31}) {
    const Eigen::Matrix3d A = random_rotation(rng), B = random_rotation(rng);
    const Rotation ra(order, A), rb(order, B), rab(order, A * B);
    double worst = 0.0;
    for (int l = 0; l < order; ++l) {
      worst = std::max(worst, (ra.band(l) * rb.band(l) - rab.band(l)).cwiseAbs().maxCoeff());
    }
    // Through apply(): Rotation(A) after Rotation(B) on a random vector.
    std::normal_distribution<double> normal(0.0, 1.0);
    std::vector<double> c(static_cast<std::size_t>(num_coeffs(order)));
    for (double& v : c) v = normal(rng);
    const std::vector<double> two_steps = ra.apply(rb.apply(c));
    const std::vector<double> one_step = rab.apply(c);
    for (std::size_t i = 0; i < c.size(); ++i) {
      EXPECT_NEAR(two_steps[i], one_step[i], kRotationTolerance * std::sqrt(c.size()));
    }
    std::printf("rotation order %d: max |D(A) D(B) - D(AB)| = %.3g\n", order, worst);
    EXPECT_LE(worst, kRotationTolerance) << "order " << order;
  }
}

TEST(ShRotation, TransposeUndoesRotation) {
  std::mt19937 rng(4);
  for (int order : {10, 30, 31}) {
    const Eigen::Matrix3d R = random_rotation(rng);
    const Rotation fwd(order, R), back(order, R.transpose());
    double worst = 0.0;
    for (int l = 0; l < order; ++l) {
      const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(2 * l + 1, 2 * l + 1);
      worst = std::max(worst, (back.band(l) * fwd.band(l) - I).cwiseAbs().maxCoeff());
    }
    std::printf("rotation order %d: max |D(R^T) D(R) - I| = %.3g\n", order, worst);
    EXPECT_LE(worst, kRotationTolerance) << "order " << order;
  }
}

TEST(ShRotation, EveryBandBlockIsOrthogonal) {
  std::mt19937 rng(5);
  for (int order : {10, 31, kMaxOrder}) {
    const Rotation rot(order, random_rotation(rng));
    double worst = 0.0, worst31 = 0.0;
    for (int l = 0; l < order; ++l) {
      const Eigen::MatrixXd& D = rot.band(l);
      ASSERT_EQ(D.rows(), 2 * l + 1);
      ASSERT_EQ(D.cols(), 2 * l + 1);
      const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(2 * l + 1, 2 * l + 1);
      const double e = (D.transpose() * D - I).cwiseAbs().maxCoeff();
      worst = std::max(worst, e);
      if (l < 31) worst31 = std::max(worst31, e);
    }
    std::printf("rotation order %d: max |D^T D - I| over bands = %.3g\n", order, worst);
    // The contract's bound holds to order 31; the top order is printed, not promised.
    EXPECT_LE(worst31, kRotationTolerance) << "order " << order;
  }
}

TEST(ShRotation, AboutZMatchesCosSinMixing) {
  // g(s) = f(Rz(a)^T s) shifts phi by a: for m > 0
  //   c'_m = c_m cos(m a) - c_-m sin(m a),   c'_-m = c_m sin(m a) + c_-m cos(m a),
  // and m = 0 is unchanged.
  constexpr int kOrder = 31;
  std::mt19937 rng(6);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<double> c(static_cast<std::size_t>(num_coeffs(kOrder)));
  for (double& v : c) v = normal(rng);
  for (double a : {0.0, 0.3, kPi / 2, 2.0, kPi, -1.1}) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const std::vector<double> g = Rotation(kOrder, R).apply(c);
    for (int l = 0; l < kOrder; ++l) {
      const auto i0 = static_cast<std::size_t>(index(l, 0));
      EXPECT_NEAR(g[i0], c[i0], kZRotationTolerance);
      for (int m = 1; m <= l; ++m) {
        const auto ip = static_cast<std::size_t>(index(l, m));
        const auto in = static_cast<std::size_t>(index(l, -m));
        const double cm = std::cos(m * a), sm = std::sin(m * a);
        EXPECT_NEAR(g[ip], c[ip] * cm - c[in] * sm, kZRotationTolerance) << l << " " << m;
        EXPECT_NEAR(g[in], c[ip] * sm + c[in] * cm, kZRotationTolerance) << l << " " << m;
      }
    }
  }
}

TEST(ShRotation, IdentityGivesIdentityBlocks) {
  const Rotation rot(20, Eigen::Matrix3d::Identity());
  for (int l = 0; l < 20; ++l) {
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(2 * l + 1, 2 * l + 1);
    EXPECT_LE((rot.band(l) - I).cwiseAbs().maxCoeff(), 1e-15) << "l=" << l;
  }
}

TEST(ShRotation, InPlaceAndColumnApplyMatchApply) {
  std::mt19937 rng(7);
  constexpr int kOrder = 8;
  const Rotation rot(kOrder, random_rotation(rng));
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::MatrixXd cols(num_coeffs(kOrder), 3);
  for (Eigen::Index i = 0; i < cols.size(); ++i) cols.data()[i] = normal(rng);
  const Eigen::MatrixXd rotated = rot.apply_columns(cols);
  for (Eigen::Index j = 0; j < 3; ++j) {
    std::vector<double> c(cols.col(j).data(), cols.col(j).data() + cols.rows());
    const std::vector<double> out = rot.apply(c);
    rot.apply(c.data(), c.data());  // in place
    for (std::size_t i = 0; i < c.size(); ++i) {
      EXPECT_EQ(c[i], out[i]);
      EXPECT_NEAR(rotated(static_cast<Eigen::Index>(i), j), out[i], 1e-15);
    }
  }
}

TEST(ShRotation, NearlyOrthonormalInputIsAcceptedAndSnapped) {
  std::mt19937 rng(8);
  Eigen::Matrix3d R = random_rotation(rng);
  R(0, 1) += 3e-7;  // inside the 1e-6 tolerance, as a float-precision matrix would be
  const Rotation rot(31, R);
  for (int l = 0; l < 31; ++l) {
    const Eigen::MatrixXd& D = rot.band(l);
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(2 * l + 1, 2 * l + 1);
    const double e = (D.transpose() * D - I).cwiseAbs().maxCoeff();
    EXPECT_LE(e, kRotationTolerance) << "l=" << l;
  }
}

TEST(ShRotation, InvalidMatricesAndOrdersThrow) {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_THROW(Rotation(3, 1.01 * I), std::invalid_argument);  // not orthonormal
  Eigen::Matrix3d shear = I;
  shear(0, 1) = 0.1;
  EXPECT_THROW(Rotation(3, shear), std::invalid_argument);
  Eigen::Matrix3d reflection = I;
  reflection(2, 2) = -1.0;  // orthonormal, det -1
  EXPECT_THROW(Rotation(3, reflection), std::invalid_argument);
  EXPECT_THROW(Rotation(3, -I), std::invalid_argument);  // point inversion, det -1
  Eigen::Matrix3d nan = I;
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Rotation(3, nan), std::invalid_argument);
  EXPECT_THROW(Rotation(0, I), std::invalid_argument);
  EXPECT_THROW(Rotation(kMaxOrder + 1, I), std::invalid_argument);
  const Rotation rot(3, I);
  EXPECT_THROW(rot.apply(std::vector<double>(8)), std::invalid_argument);
  EXPECT_THROW(rot.apply_columns(Eigen::MatrixXd::Zero(10, 3)), std::invalid_argument);
  EXPECT_THROW(rotation_error(0, 1), std::invalid_argument);
}

// ---- Stability at the extremes (docs/stability.md) ------------------------------------------

// Order 31 (the project's accuracy target) at the rotations where a recurrence could be
// special: the identity's neighbourhood (angle 1e-9), half turns (R_zz = -1 sends the pole to
// the pole, the Ivanic-Ruedenberg terms divide by nothing but mix signs), quarter turns about
// each axis and about a diagonal, and the sh_check functions the stability table prints.
// Tolerance: kRotationTolerance, the header's 1e-12 (see above). Measured: block orthogonality
// 0 (half turns about axes: signed permutations) to 3.5e-14, rotated evaluation 3.6e-15 to
// 5.3e-14; sh_check's rotation_orthogonality_error 2.8e-14, rotation_error 1.4e-14.
TEST(ShRotationStability, SpecialRotationsAtOrder31) {
  constexpr int kOrder = 31;
  std::mt19937 rng(9);
  const std::vector<Eigen::Vector3d> dirs = random_directions(40, rng);
  const Eigen::Vector3d diag = Eigen::Vector3d(1, 1, 1).normalized();
  const Eigen::Vector3d tilted = Eigen::Vector3d(0.3, -0.2, 0.93).normalized();
  const std::pair<const char*, Eigen::Matrix3d> cases[] = {
      {"1e-9 about a tilted axis", Eigen::AngleAxisd(1e-9, tilted).toRotationMatrix()},
      {"pi about x", Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix()},
      {"pi about y", Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitY()).toRotationMatrix()},
      {"pi about z", Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix()},
      {"pi about (1,1,1)", Eigen::AngleAxisd(kPi, diag).toRotationMatrix()},
      {"pi/2 about x", Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix()},
      {"pi/2 about y", Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix()},
      {"2pi/3 about (1,1,1)", Eigen::AngleAxisd(2 * kPi / 3, diag).toRotationMatrix()},
  };
  for (const auto& [name, R] : cases) {
    const Rotation rot(kOrder, R);
    double ortho = 0.0;
    for (int l = 0; l < kOrder; ++l) {
      const Eigen::MatrixXd& D = rot.band(l);
      ortho = std::max(ortho, (D * D.transpose() - Eigen::MatrixXd::Identity(D.rows(), D.cols()))
                                  .cwiseAbs()
                                  .maxCoeff());
    }
    const double eval = basis_rotation_error(kOrder, R, dirs);
    std::printf("order 31, %-22s max |B B^T - I| = %.3g, basis rotation error = %.3g\n", name,
                ortho, eval);
    EXPECT_LE(ortho, kRotationTolerance) << name;
    EXPECT_LE(eval, kRotationTolerance) << name;
  }
  // The functions the stability table (prt sh check --stability) prints.
  const double ortho = rotation_orthogonality_error(kOrder, 1);
  const double rot = rotation_error(kOrder, 1);
  std::printf("order 31: rotation_orthogonality_error = %.3g, rotation_error = %.3g\n", ortho, rot);
  EXPECT_LE(ortho, kRotationTolerance);
  EXPECT_LE(rot, kRotationTolerance);
  EXPECT_THROW(rotation_orthogonality_error(0, 1), std::invalid_argument);
  EXPECT_THROW(rotation_orthogonality_error(kMaxOrder + 1, 1), std::invalid_argument);
}

// 1000 random rotations applied one after another to an order-10 vector, against the single
// rotation by their product. Measured over seeds 1-3: norm drift 1.8e-13 to 1.9e-13 (each
// apply() is orthogonal to a few 1e-15 per band, and the drift is systematic, ~1.9e-16 per
// step, not a random walk); |sequence - single| / |v| 5.9e-14 to 7.7e-14. The product M of
// the 1000 3x3 matrices is taken in double and NOT re-orthonormalised: it drifts from a
// rotation by only 9e-15 to 3e-14 (max |M^T M - I|), far inside Rotation's 1e-6 acceptance, and
// Rotation's constructor replaces it by its polar factor (the nearest rotation) anyway.
// Re-orthonormalising would remove only that symmetric drift; the rotation part of the
// product's rounding (|M - M_long_double| measured 2e-15 to 3.4e-15) stays either way, and with
// the 1000 applies' rounding is what the two paths differ by. Tolerances: 5x the worst
// measurement; a per-step orthogonality error of 1e-14 (a band block off by a few ulps more)
// would already give a drift near 1e-11.
constexpr double kComposedNormDrift = 1e-12;
constexpr double kComposedDifference = 5e-13;
TEST(ShRotationStability, ThousandComposedRotationsKeepTheNormAndMatchTheProduct) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const ComposedRotationResult r = composed_rotations(10, 1000, seed);
    std::printf(
        "1000 composed rotations, order 10, seed %u: norm drift %.3g, |sequence - "
        "single| / |v| %.3g, product |M^T M - I| %.3g, |M - M_long_double| %.3g\n",
        seed, r.norm_drift, r.sequence_vs_single, r.product_orthogonality, r.product_rounding);
    RecordProperty("composed_norm_drift_seed_" + std::to_string(seed),
                   std::to_string(r.norm_drift));
    EXPECT_EQ(r.order, 10);
    EXPECT_EQ(r.count, 1000);
    EXPECT_LE(r.norm_drift, kComposedNormDrift) << "seed " << seed;
    EXPECT_LE(r.sequence_vs_single, kComposedDifference) << "seed " << seed;
    // Far inside Rotation's 1e-6 acceptance: re-orthonormalising the product is not needed.
    EXPECT_LE(r.product_orthogonality, 1e-12) << "seed " << seed;
  }
  // One rotation: the two paths are the same computation.
  const ComposedRotationResult one = composed_rotations(10, 1, 4);
  EXPECT_EQ(one.sequence_vs_single, 0.0);
  EXPECT_THROW(composed_rotations(10, 0, 1), std::invalid_argument);
  EXPECT_THROW(composed_rotations(0, 10, 1), std::invalid_argument);
}

}  // namespace
}  // namespace prt::sh
