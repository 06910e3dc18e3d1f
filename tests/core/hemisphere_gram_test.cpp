// Tests of host/core/hemisphere_gram.h: the exact hemisphere Gram matrix against brute-force
// integration, its symmetry and definiteness, the reflection identity, condition numbers.
#include "host/core/hemisphere_gram.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"
#include "host/core/sh_check.h"

namespace prt::sh {
namespace {

// Entries are integrals of products of values <= ~1 over half the sphere, summed over
// order nodes: a few ulps each. Measured below 2e-15 against the brute-force rule at order 6
// and for the reflection identity at order 10; 1e-14 is the header's bound.
constexpr double kGramTolerance = 1e-14;

// Brute force: the full 2D integral over the chosen hemisphere of evaluate() products, with
// Gauss-Legendre in z on [0, 1] (or [-1, 0]) and uniform azimuths, exact for these
// polynomial integrands (no closed-form azimuth, no separation into Legendre parts).
Eigen::MatrixXd brute_force_gram(int order, bool upper) {
  const Rule1D rz = gauss_legendre(order + 1, upper ? 0.0 : -1.0, upper ? 1.0 : 0.0);
  const int n_phi = 2 * order + 1;
  const int n = num_coeffs(order);
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(n, n);
  for (std::size_t i = 0; i < rz.nodes.size(); ++i) {
    const double z = rz.nodes[i];
    const double r = std::sqrt((1.0 - z) * (1.0 + z));
    for (int k = 0; k < n_phi; ++k) {
      // An azimuth offset keeps the nodes off the symmetry planes of the basis.
      const double phi = 2.0 * std::numbers::pi * (k + 0.3) / n_phi;
      const std::vector<double> y = evaluate(order, {r * std::cos(phi), r * std::sin(phi), z});
      const Eigen::Map<const Eigen::VectorXd> v(y.data(), n);
      G += rz.weights[i] * (2.0 * std::numbers::pi / n_phi) * v * v.transpose();
    }
  }
  return G;
}

TEST(HemisphereGram, MatchesBruteForceIntegration) {
  for (int order : {1, 2, 3, 6}) {
    const Eigen::MatrixXd A = hemisphere_gram(order);
    const Eigen::MatrixXd B = brute_force_gram(order, true);
    ASSERT_EQ(A.rows(), num_coeffs(order));
    const double err = (A - B).cwiseAbs().maxCoeff();
    EXPECT_LE(err, kGramTolerance) << "order " << order;
  }
  // A few closed-form entries: the diagonal is 1/2 (each y^2 is even under z -> -z), and
  // integral_H y_0^0 y_1^0 = 2 pi (1/sqrt(4 pi)) sqrt(3/(4 pi)) integral_0^1 z dz = sqrt(3)/4.
  const Eigen::MatrixXd A = hemisphere_gram(3);
  EXPECT_NEAR(A(0, 0), 0.5, kGramTolerance);
  EXPECT_NEAR(A(0, 2), std::sqrt(3.0) / 4.0, kGramTolerance);
  EXPECT_NEAR(A(2, 0), std::sqrt(3.0) / 4.0, kGramTolerance);
  EXPECT_EQ(A(0, 1), 0.0);  // different m
  EXPECT_EQ(A(1, 3), 0.0);  // m = -1 against m = +1
}

TEST(HemisphereGram, SymmetricWithDiagonalOneHalfAndOnlySameMCoupled) {
  for (int order = 1; order <= 10; ++order) {
    const Eigen::MatrixXd A = hemisphere_gram(order);
    for (int l1 = 0; l1 < order; ++l1) {
      for (int m1 = -l1; m1 <= l1; ++m1) {
        const int i = index(l1, m1);
        EXPECT_NEAR(A(i, i), 0.5, kGramTolerance);
        for (int l2 = 0; l2 < order; ++l2) {
          for (int m2 = -l2; m2 <= l2; ++m2) {
            const int j = index(l2, m2);
            EXPECT_EQ(A(i, j), A(j, i));
            if (m1 != m2) {
              EXPECT_EQ(A(i, j), 0.0) << i << " " << j;
            }
          }
        }
      }
    }
  }
}

TEST(HemisphereGram, UpperPlusLowerIsIdentity) {
  // y_l^m(x, y, -z) = (-1)^(l+m) y_l^m, so the lower-hemisphere Gram is D A D with
  // D = diag((-1)^(l+m)), and upper + lower = the sphere's Gram = I.
  for (int order : {1, 4, 10, 20}) {
    const Eigen::MatrixXd A = hemisphere_gram(order);
    Eigen::VectorXd d(A.rows());
    for (int l = 0; l < order; ++l) {
      for (int m = -l; m <= l; ++m) d(index(l, m)) = (l + m) % 2 == 0 ? 1.0 : -1.0;
    }
    const Eigen::MatrixXd lower = d.asDiagonal() * A * d.asDiagonal();
    const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(A.rows(), A.cols());
    EXPECT_LE((A + lower - I).cwiseAbs().maxCoeff(), kGramTolerance) << "order " << order;
  }
  // And the reflection formula itself, against a brute-force lower hemisphere.
  const Eigen::MatrixXd A = hemisphere_gram(5);
  const Eigen::MatrixXd lower = brute_force_gram(5, false);
  EXPECT_LE((A + lower - Eigen::MatrixXd::Identity(25, 25)).cwiseAbs().maxCoeff(), kGramTolerance);
}

TEST(HemisphereGram, PositiveDefiniteWithEigenvaluesInZeroOne) {
  const std::vector<double> cond = gram_condition_numbers(10);
  ASSERT_EQ(cond.size(), 10u);
  for (int order = 1; order <= 10; ++order) {
    const Eigen::MatrixXd A = hemisphere_gram(order);
    const Eigen::LLT<Eigen::MatrixXd> llt(A);
    EXPECT_EQ(llt.info(), Eigen::Success) << "order " << order;
    const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(A).eigenvalues();
    // 0 < lambda and lambda < 1 (since I - A, the lower Gram, is also positive definite).
    EXPECT_GT(ev.minCoeff(), 0.0) << "order " << order;
    EXPECT_LT(ev.maxCoeff(), 1.0) << "order " << order;
    const double c = cond[static_cast<std::size_t>(order - 1)];
    EXPECT_NEAR(c, ev.maxCoeff() / ev.minCoeff(), 1e-6 * c);
    std::printf("hemisphere Gram order %d: condition number %.4g (min eigenvalue %.3g)\n", order, c,
                ev.minCoeff());
    RecordProperty("gram_condition_order_" + std::to_string(order), std::to_string(c));
    // It grows with the order (band-limited functions concentrate ever better on the lower
    // hemisphere, the Slepian concentration problem); order 1 is the constant, A = [1/2].
    if (order == 1) {
      EXPECT_NEAR(c, 1.0, 1e-14);
    } else {
      EXPECT_GT(c, cond[static_cast<std::size_t>(order - 2)]);
    }
  }
}

TEST(ConditionNumber, KnownMatricesAndErrors) {
  EXPECT_NEAR(condition_number(Eigen::MatrixXd::Identity(4, 4)), 1.0, 1e-15);
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(3, 3);
  d.diagonal() << 1.0, 4.0, 2.0;
  EXPECT_NEAR(condition_number(d), 4.0, 1e-14);
  d(0, 0) = 0.0;  // singular
  EXPECT_EQ(condition_number(d), std::numeric_limits<double>::infinity());
  d(0, 0) = -1.0;  // indefinite
  EXPECT_EQ(condition_number(d), std::numeric_limits<double>::infinity());
  EXPECT_THROW(condition_number(Eigen::MatrixXd(0, 0)), std::invalid_argument);
  EXPECT_THROW(condition_number(Eigen::MatrixXd::Identity(2, 3)), std::invalid_argument);
}

TEST(HemisphereGram, BadOrdersThrow) {
  EXPECT_THROW(hemisphere_gram(0), std::invalid_argument);
  EXPECT_THROW(hemisphere_gram(kMaxOrder + 1), std::invalid_argument);
  EXPECT_THROW(gram_condition_numbers(0), std::invalid_argument);
}

// ---- Stability at the extremes (docs/stability.md) ------------------------------------------

// What the least-squares projection does where the Gram matrix's condition number grows
// (host/core/brdf.h REGULARISATION POLICY), order 2 to 10, with the policy's floor and without.
// The bounds asserted are derived, not fitted: for P = V diag(1 / max(lambda, f)) V^T,
//   |P|_2 = 1 / max(lambda_min, f) <= 1 / f = 1e6, and
//   |y.(P e)|_H / |e| <= max_lambda sqrt(lambda) / max(lambda, f) <= 1 / sqrt(f) = 1e3
// (lambda / max(lambda, f)^2 <= 1 / f on both sides of f); kAmplificationSlack covers the
// eigensolver's rounding of the measured norms (relative ~1e-10 of 1e6). The noise-free round
// trip loses only the floored components: in the eigenbasis, error_H^2 = sum over lambda_k < f
// of lambda_k (1 - lambda_k / f)^2 c_k^2 <= (4 f / 27) |c|^2 (the maximum of
// lambda (1 - lambda / f)^2 on [0, f] is at lambda = f / 3), so the relative error is at most
// sqrt(4 f / 27) |c| / |c|_H; random c have |c|^2 / |c|_H^2 ~ 2 (mean eigenvalue 1/2), bounded
// here by 4: kRoundTripBound = 2 sqrt(4 f / 27) = 7.7e-4. Measured (printed): P_H 490 to 990
// with the floor against 2.0e3 to 1.8e6 without (orders 6-10); round trip 6.8e-5 to 1.9e-4
// with the floor (the floored functions lost) against 7e-11 to 1.0e-4 without (rounding times
// the condition number: at order 10 the plain inverse is no more accurate even noise-free).
constexpr double kAmplificationSlack = 1.0 + 1e-6;
TEST(HemisphereGramStability, LeastSquaresAmplificationIsBoundedByTheFloor) {
  const double floor = kGramEigenFloor;
  const double kRoundTripBound = 2.0 * std::sqrt(4.0 * floor / 27.0);
  std::printf(
      "order  cond(A)    min eig    floored | |P|: floor   none      | |P|_H: floor  "
      "none      | round trip: floor  none\n");
  for (int order = 2; order <= 10; ++order) {
    const LeastSquaresStability with = least_squares_stability(order, floor);
    const LeastSquaresStability without = least_squares_stability(order, 0.0);
    std::printf("%5d  %.3e  %.3e  %3d     | %.3e  %.3e | %.3e  %.3e | %.3e  %.3e\n", order,
                with.condition_number, with.min_eigenvalue, with.floored, with.amplification,
                without.amplification, with.hemisphere_amplification,
                without.hemisphere_amplification, with.round_trip_error, without.round_trip_error);
    RecordProperty("ls_amplification_order_" + std::to_string(order),
                   std::to_string(with.amplification));
    EXPECT_EQ(with.order, order);
    EXPECT_NEAR(with.condition_number, condition_number(hemisphere_gram(order)),
                1e-9 * with.condition_number);
    // The policy's bounds.
    EXPECT_LE(with.amplification, kAmplificationSlack / floor) << "order " << order;
    EXPECT_LE(with.hemisphere_amplification, kAmplificationSlack / std::sqrt(floor))
        << "order " << order;
    EXPECT_LE(with.round_trip_error, kRoundTripBound) << "order " << order;
    // Where nothing is floored the floor changes nothing: the plain inverse, 1 / lambda_min.
    if (with.floored == 0) {
      EXPECT_NEAR(with.amplification, 1.0 / with.min_eigenvalue, 1e-6 / with.min_eigenvalue)
          << "order " << order;
      EXPECT_NEAR(with.amplification, without.amplification, 1e-6 * without.amplification);
    } else {
      // Where it floors, the plain inverse exceeds the bound it guarantees: the floor matters.
      EXPECT_GT(without.amplification, 1.0 / floor) << "order " << order;
      EXPECT_GT(without.hemisphere_amplification, 1.0 / std::sqrt(floor)) << "order " << order;
    }
  }
  EXPECT_THROW(least_squares_stability(0), std::invalid_argument);
  EXPECT_THROW(least_squares_stability(5, 1.0), std::invalid_argument);
}

}  // namespace
}  // namespace prt::sh
