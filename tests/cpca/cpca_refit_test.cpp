// Tests of host/cpca/cpca_refit.h: started from the exact top-n eigenvectors the step returns
// them (same subspace, same variances); from a perturbed start it captures at least the
// start's variance and at most the exact optimum; the vectors are orthonormal; pieces give the
// same result as one gather; the energy is sum |y|^2.
#include "host/cpca/cpca_refit.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

namespace prt::cpca::detail {
namespace {

// Double arithmetic on O(1) data of D = 30: 1e-9 relative holds the rounding of every sum.
constexpr double kDoubleTolerance = 1e-9;

// m points of D dims with a dominant n-dimensional spread (scales 10, 9, ..) and small noise.
RowMatD spread_points(std::size_t m, std::size_t dims, int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  const Eigen::MatrixXd rotation =
      Eigen::HouseholderQR<Eigen::MatrixXd>(
          Eigen::MatrixXd::NullaryExpr(static_cast<Index>(dims), static_cast<Index>(dims),
                                       [&] { return normal(rng); }))
          .householderQ();
  RowMatD y(static_cast<Index>(m), static_cast<Index>(dims));
  for (Index r = 0; r < y.rows(); ++r) {
    Eigen::VectorXd v(static_cast<Index>(dims));
    for (Index j = 0; j < v.size(); ++j)
      v(j) = normal(rng) * (j < n ? 10.0 - static_cast<double>(j) : 0.3);
    y.row(r) = (rotation * v).transpose();
  }
  y.rowwise() -= y.colwise().mean();
  return y;
}

// The variance the orthonormal columns of b capture: |Y b|^2.
double captured(const RowMatD& y, const Eigen::MatrixXd& b) { return (y * b).squaredNorm(); }

struct Exact {
  Eigen::VectorXd values;   // n largest, descending
  Eigen::MatrixXd vectors;  // D x n
};

Exact exact_top(const RowMatD& y, int n) {
  const Eigen::MatrixXd c = y.transpose() * y;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
  const Index D = c.rows();
  Exact e{Eigen::VectorXd(n), Eigen::MatrixXd(D, n)};
  for (int i = 0; i < n; ++i) {
    e.values(i) = eig.eigenvalues()(D - 1 - i);
    e.vectors.col(i) = eig.eigenvectors().col(D - 1 - i);
  }
  return e;
}

void warm(const RowMatD& y, std::size_t piece, const Eigen::MatrixXd& start,
          Eigen::VectorXd& values, Eigen::MatrixXd& vectors, double& energy) {
  RowMatD block;
  const GatherRows gather = [&](std::size_t r0, std::size_t rows) -> const RowMatD& {
    block = y.middleRows(static_cast<Index>(r0), static_cast<Index>(rows));
    return block;
  };
  warm_pca(static_cast<std::size_t>(y.rows()), static_cast<std::size_t>(y.cols()), piece, gather,
           start, values, vectors, energy);
}

TEST(CpcaRefit, ExactStartIsAFixedPoint) {
  const RowMatD y = spread_points(200, 30, 4, 1);
  const Exact e = exact_top(y, 4);
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
  double energy = 0;
  warm(y, 200, e.vectors, values, vectors, energy);
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(values(i), e.values(i), kDoubleTolerance * e.values(0)) << i;
  // Same subspace: the projector onto it is the same.
  const Eigen::MatrixXd gap = vectors * vectors.transpose() - e.vectors * e.vectors.transpose();
  EXPECT_LT(gap.norm(), 1e-6);
  EXPECT_NEAR(energy, y.squaredNorm(), kDoubleTolerance * y.squaredNorm());
}

TEST(CpcaRefit, PerturbedStartImprovesAndStaysOrthonormal) {
  const RowMatD y = spread_points(300, 30, 5, 2);
  const int n = 5;
  const Exact e = exact_top(y, n);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd noisy =
      e.vectors + 0.3 * Eigen::MatrixXd::NullaryExpr(30, n, [&] { return normal(rng); });
  const Eigen::MatrixXd start = Eigen::HouseholderQR<Eigen::MatrixXd>(noisy).householderQ() *
                                Eigen::MatrixXd::Identity(30, n);
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
  double energy = 0;
  warm(y, 300, start, values, vectors, energy);
  const double before = captured(y, start), after = captured(y, vectors), best = e.values.sum();
  EXPECT_GT(after, before);  // a strict gain from a start 0.3 off
  EXPECT_LE(after, best * (1 + kDoubleTolerance));
  EXPECT_NEAR(values.sum(), after, kDoubleTolerance * best);
  for (int i = 1; i < n; ++i) EXPECT_GE(values(i - 1), values(i));
  EXPECT_LT((vectors.transpose() * vectors - Eigen::MatrixXd::Identity(n, n)).norm(),
            kDoubleTolerance);
}

TEST(CpcaRefit, PiecesMatchOneGather) {
  const RowMatD y = spread_points(250, 30, 3, 4);
  const Exact e = exact_top(y, 3);
  const Eigen::MatrixXd start = e.vectors.rowwise().reverse();  // a poor but valid start
  Eigen::VectorXd v1, v2;
  Eigen::MatrixXd b1, b2;
  double e1 = 0, e2 = 0;
  warm(y, 250, start, v1, b1, e1);
  warm(y, 64, start, v2, b2, e2);
  EXPECT_LT((v1 - v2).norm(), kDoubleTolerance * v1(0));
  EXPECT_NEAR(e1, e2, kDoubleTolerance * e1);
}

}  // namespace
}  // namespace prt::cpca::detail
