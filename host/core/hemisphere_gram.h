// The hemisphere Gram matrix of the SH basis, used by the least-squares hemispherical
// projection (docs/brdf.md): A_ij = integral over the upper hemisphere (z >= 0) of y_i y_j.
#pragma once

#include <Eigen/Core>

namespace prt::sh {

// Returns the order^2 x order^2 symmetric positive-definite matrix A for 1 <= order <= kMaxOrder
// (else std::invalid_argument). Computed exactly up to rounding: the azimuthal integral is done
// in closed form (A_ij = 0 unless m_i == m_j, and the (l, m), (l', m) entry equals the
// (l, -m), (l', -m) one), and the polar one by Gauss-Legendre on z in [0, 1] with order nodes,
// exact for the polynomial integrand Pbar_l^m Pbar_l'^m of degree l + l' <= 2 order - 2.
// Error: below 1e-14 per entry (tests/core/hemisphere_gram_test.cpp). Structure used by the tests:
// the lower-hemisphere Gram is (-1)^(l_i + l_j) A_ij, so A + A_lower = I and the diagonal is 1/2.
Eigen::MatrixXd hemisphere_gram(int order);

// 2-norm condition number of a symmetric positive semi-definite matrix
// (largest over smallest eigenvalue, Eigen::SelfAdjointEigenSolver, which reads the lower
// triangle); +infinity if the smallest is <= 0. Throws std::invalid_argument for an empty or
// non-square matrix.
double condition_number(const Eigen::MatrixXd& symmetric);

}  // namespace prt::sh
