// CPCA's eigen-solvers (host/cpca/cpca_eigen.h): the top eigenpairs against Eigen's full
// solver, the floor on small eigenvalues, and the orthonormal completion of a basis.
#include "host/cpca/cpca_eigen.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

namespace {

using prt::cpca::detail::orthonormal_basis;
using prt::cpca::detail::top_eigen;

Eigen::MatrixXd random_gram(int m, int rank, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::MatrixXd y(m, rank);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < rank; ++j) y(i, j) = g(rng) * (1.0 + j);
  return y * y.transpose();
}

TEST(CpcaEigen, TopEigenpairsMatchTheFullSolver) {
  for (int m : {1, 5, 40, 140}) {
    const Eigen::MatrixXd s = random_gram(m, m, 3 + static_cast<unsigned>(m));
    const int n = std::min(m, 8);
    Eigen::VectorXd values;
    Eigen::MatrixXd vectors;
    top_eigen(s, n, 0.0, values, vectors);
    ASSERT_EQ(values.size(), n) << m;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> full(s);
    for (int i = 0; i < n; ++i) {
      const double want = full.eigenvalues()(m - 1 - i);
      EXPECT_NEAR(values(i), want, 1e-10 * full.eigenvalues()(m - 1)) << m << " " << i;
      // The vector up to its sign: |v . w| = 1, and s v = lambda v.
      const Eigen::VectorXd v = vectors.col(i);
      EXPECT_NEAR(std::abs(v.dot(full.eigenvectors().col(m - 1 - i))), 1.0, 1e-8) << m << " " << i;
      EXPECT_LT((s * v - values(i) * v).norm(), 1e-9 * full.eigenvalues()(m - 1)) << m << " " << i;
    }
  }
}

TEST(CpcaEigen, EigenvaluesBelowTheFloorGiveNoVector) {
  // Rank 3 in 20 dimensions: asked for 8, the floor leaves the 3 that are not rounding.
  const Eigen::MatrixXd s = random_gram(20, 3, 11);
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
  top_eigen(s, 8, 1e-10, values, vectors);
  EXPECT_EQ(values.size(), 3);
  EXPECT_EQ(vectors.cols(), 3);
}

TEST(CpcaEigen, TheBasisIsOrthonormalDropsDependentCandidatesAndCompletes) {
  Eigen::MatrixXd c(6, 3);
  c.setZero();
  c(0, 0) = 1;
  c(0, 1) = 1;
  c(1, 1) = 1e-3;  // nearly the first: loses more than half its length, dropped
  c(2, 2) = 2;
  const Eigen::VectorXd lambda = Eigen::Vector3d(5, 4, 3);
  Eigen::VectorXd lambda_out;
  const Eigen::MatrixXd q = orthonormal_basis(c, lambda, 4, 6, lambda_out);
  ASSERT_EQ(q.cols(), 4);
  EXPECT_LT((q.transpose() * q - Eigen::MatrixXd::Identity(4, 4)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(lambda_out(0), 5);
  EXPECT_DOUBLE_EQ(lambda_out(1), 3);  // the second candidate was dropped
  EXPECT_DOUBLE_EQ(lambda_out(2), 0);  // completion vectors carry lambda 0
  EXPECT_DOUBLE_EQ(lambda_out(3), 0);
}

}  // namespace
