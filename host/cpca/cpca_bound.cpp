// The candidate search's lower bound (host/cpca/cpca_bound.h).
//
// With d = c_a - c_k, beta_j = u_kj . d and C_ji = u_kj . u_ai,
//   s_k(Y) = |d + sum_i w_i u_ai|^2 - sum_j (beta_j + sum_i C_ji w_i)^2
// gives theta_ak: constant |d|^2 - |beta|^2; linear 2 (u_ai . d - sum_j beta_j C_ji); quadratic
// (i, l) (u_ai . u_al - sum_j C_ji C_jl), doubled for i < l. The products come from the float
// dot products h; the sums are in double.
#include "host/cpca/cpca_bound.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace prt::cpca::detail {

std::size_t bound_terms(int n) {
  const std::size_t m = static_cast<std::size_t>(n);
  return 1 + m + m * (m + 1) / 2;
}

void pair_terms(const float* h, std::size_t ldh, std::size_t clusters, int n, std::size_t a,
                const double* cc, const double* cb, double* theta) {
  const std::size_t m = static_cast<std::size_t>(n), per = m + 1, L = bound_terms(n);
  // H(r, k, j): row r of a (0: the mean) with row j of k.
  auto H = [&](std::size_t r, std::size_t k, std::size_t j) {
    return static_cast<double>(h[r * ldh + k * per + j]);
  };
  std::vector<double> beta(m), ud(m), c(m * m);  // c[j m + i] = C_ji
  for (std::size_t k = 0; k < clusters; ++k) {
    double* t = theta + k * L;
    const double dd = cc[a] - 2.0 * H(0, k, 0) + cc[k];
    double constant = dd;
    for (std::size_t j = 0; j < m; ++j) {
      beta[j] = H(0, k, j + 1) - cb[k * m + j];
      constant -= beta[j] * beta[j];
    }
    t[0] = constant;
    for (std::size_t i = 0; i < m; ++i) {
      ud[i] = cb[a * m + i] - H(i + 1, k, 0);
      for (std::size_t j = 0; j < m; ++j) c[j * m + i] = H(i + 1, k, j + 1);
    }
    for (std::size_t i = 0; i < m; ++i) {
      double lin = ud[i];
      for (std::size_t j = 0; j < m; ++j) lin -= beta[j] * c[j * m + i];
      t[1 + i] = 2.0 * lin;
    }
    std::size_t q = 1 + m;
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t l = i; l < m; ++l) {
        double v = H(i + 1, a, l + 1);
        for (std::size_t j = 0; j < m; ++j) v -= c[j * m + i] * c[j * m + l];
        t[q++] = i == l ? v : 2.0 * v;
      }
  }
}

void bound_features(const double* w, int n, double* phi) {
  const std::size_t m = static_cast<std::size_t>(n);
  phi[0] = 1.0;
  std::copy_n(w, m, phi + 1);
  std::size_t q = 1 + m;
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t l = i; l < m; ++l) phi[q++] = w[i] * w[l];
}

double score_lower_bound(double q, double s, double tol) {
  const double gap = std::sqrt(std::max(q - tol, 0.0)) - std::sqrt(std::max(s + tol, 0.0));
  return gap > 0 ? gap * gap - tol : -tol;
}

}  // namespace prt::cpca::detail
