// Exact hemisphere Gram matrix and condition numbers. Contracts: host/core/hemisphere_gram.h.
#include "host/core/hemisphere_gram.h"

#include <Eigen/Eigenvalues>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/quadrature.h"
#include "host/core/sh.h"

namespace prt::sh {

Eigen::MatrixXd hemisphere_gram(int order) {
  if (order < 1 || order > kMaxOrder) {
    throw std::invalid_argument("sh::hemisphere_gram: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxOrder) + "]");
  }
  // Azimuth: integral_0^{2pi} of (sqrt 2 cos m phi)^2 = (sqrt 2 sin m phi)^2 = 2 pi for m > 0,
  // and of 1 for m = 0, also 2 pi; mixed cos/sin or different |m| integrate to 0. So
  // A_(l,m),(l',m) = 2 pi integral_0^1 Pbar_l^|m|(z) Pbar_l'^|m|(z) dz.
  const Rule1D rule = gauss_legendre(order, 0.0, 1.0);
  const int n = num_coeffs(order);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  const auto nl = static_cast<std::size_t>(num_legendre(order));
  // pbar[k][legendre_index(l, m)] at node k.
  std::vector<std::vector<double>> pbar(rule.nodes.size(), std::vector<double>(nl));
  for (std::size_t k = 0; k < rule.nodes.size(); ++k) {
    legendre(order, rule.nodes[k], pbar[k].data());
  }
  for (int m = 0; m < order; ++m) {
    for (int l1 = m; l1 < order; ++l1) {
      for (int l2 = m; l2 <= l1; ++l2) {
        const auto i1 = static_cast<std::size_t>(legendre_index(l1, m));
        const auto i2 = static_cast<std::size_t>(legendre_index(l2, m));
        double sum = 0.0;
        for (std::size_t k = 0; k < rule.nodes.size(); ++k) {
          sum += rule.weights[k] * pbar[k][i1] * pbar[k][i2];
        }
        const double value = 2.0 * std::numbers::pi * sum;
        for (int sign : {1, -1}) {
          if (m == 0 && sign < 0) break;
          const int a = index(l1, sign * m), b = index(l2, sign * m);
          A(a, b) = value;
          A(b, a) = value;
        }
      }
    }
  }
  return A;
}

double condition_number(const Eigen::MatrixXd& symmetric) {
  if (symmetric.rows() == 0 || symmetric.rows() != symmetric.cols()) {
    throw std::invalid_argument("sh::condition_number: need a non-empty square matrix, got " +
                                std::to_string(symmetric.rows()) + " x " +
                                std::to_string(symmetric.cols()));
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(symmetric, Eigen::EigenvaluesOnly);
  if (solver.info() != Eigen::Success) {
    throw std::invalid_argument("sh::condition_number: eigenvalue iteration did not converge");
  }
  const Eigen::VectorXd& ev = solver.eigenvalues();  // ascending
  const double lo = ev(0), hi = ev(ev.size() - 1);
  if (!(lo > 0.0)) return std::numeric_limits<double>::infinity();
  return hi / lo;
}

}  // namespace prt::sh
