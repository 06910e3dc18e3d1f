// The eigen-solvers of CPCA's per-cluster PCA (host/cpca/cpca.cpp), in namespace
// prt::cpca::detail: not an API.
#pragma once

#include <Eigen/Core>
#include <cstddef>

namespace prt::cpca::detail {

// The eigenpairs of the symmetric matrix s (lower triangle read) among its n largest whose
// eigenvalue exceeds floor_fraction of the largest (and 0), largest first: Householder
// tridiagonalisation and the eigenvalues by implicit QL (Eigen; values only, O(m^2) after the
// 4/3 m^3 reduction), eigenvectors by inverse iteration, back through the reflectors (O(n m^2)).
// Eigen's full solver with vectors costs ~9 m^3 (the figures: docs/cpca.md). Vectors come out
// orthonormal to ~1e-12 (CPCA re-orthonormalises them: orthonormal_basis).
void top_eigen(const Eigen::MatrixXd& s, int n, double floor_fraction, Eigen::VectorXd& values,
               Eigen::MatrixXd& vectors);

// n orthonormal columns (D x n): the candidates in order (modified Gram-Schmidt, twice; one that
// loses more than half its length to the earlier ones is dropped, with its lambda), then unit
// vectors e_j, each the one least covered by the columns so far (its residual 1 - |row_j|^2 is
// at least (D - r) / D > 0, so this never fails for n <= D). Completion vectors get lambda 0.
Eigen::MatrixXd orthonormal_basis(const Eigen::MatrixXd& candidates, const Eigen::VectorXd& lambda,
                                  int n, std::size_t dims, Eigen::VectorXd& lambda_out);

}  // namespace prt::cpca::detail
