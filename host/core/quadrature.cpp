// Gauss-Legendre and the product sphere rule. Contracts: host/core/quadrature.h.
#include "host/core/quadrature.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace prt {
namespace {

// P_n(x) and P_n'(x) by the three-term recurrence (k+1) P_{k+1} = (2k+1) x P_k - k P_{k-1},
// which is stable in the forward direction on [-1, 1]; the derivative from
// (1 - x^2) P_n' = n (P_{n-1} - x P_n), valid away from x = +-1 (the nodes never reach them).
void legendre_and_derivative(int n, double x, double& p, double& dp) {
  double p0 = 1.0, p1 = x;
  for (int k = 1; k < n; ++k) {
    const double dk = k;
    const double p2 = ((2.0 * dk + 1.0) * x * p1 - dk * p0) / (dk + 1.0);
    p0 = p1;
    p1 = p2;
  }
  p = n == 0 ? 1.0 : p1;
  dp = static_cast<double>(n) * (p0 - x * p1) / ((1.0 - x) * (1.0 + x));
}

}  // namespace

Rule1D gauss_legendre(int n, double a, double b) {
  if (n < 1) {
    throw std::invalid_argument("gauss_legendre: need n >= 1 nodes, got " + std::to_string(n));
  }
  if (!std::isfinite(a) || !std::isfinite(b) || !(a <= b)) {
    throw std::invalid_argument("gauss_legendre: need finite a <= b, got [" + std::to_string(a) +
                                ", " + std::to_string(b) + "]");
  }
  const auto un = static_cast<std::size_t>(n);
  std::vector<double> x(un), w(un);
  const double dn = n;
  // The nodes are symmetric about 0: solve for the positive half (largest first) and mirror,
  // so the rule is exactly symmetric (odd integrands integrate to 0 to rounding).
  for (int i = 0; i < (n + 1) / 2; ++i) {
    // Initial guess: Tricomi's asymptotic cos(pi (i + 3/4) / (n + 1/2)) for the (i+1)-th
    // largest root, good enough that Newton converges quadratically from the first step.
    double r = std::cos(std::numbers::pi * (i + 0.75) / (dn + 0.5));
    double p = 0.0, dp = 1.0;
    for (int iter = 0; iter < 100; ++iter) {
      legendre_and_derivative(n, r, p, dp);
      const double step = p / dp;
      r -= step;
      // Stop once the correction is at the rounding level of r (|r| <= 1).
      if (std::abs(step) <= 4.0 * std::numeric_limits<double>::epsilon()) break;
    }
    // One more evaluation at the converged root for the weight 2 / ((1 - x^2) P_n'(x)^2).
    legendre_and_derivative(n, r, p, dp);
    const double weight = 2.0 / ((1.0 - r) * (1.0 + r) * dp * dp);
    const int hi = n - 1 - i;
    if (hi == i) r = 0.0;  // the middle node of an odd rule is exactly 0
    x[static_cast<std::size_t>(hi)] = r;
    x[static_cast<std::size_t>(i)] = -r;
    w[static_cast<std::size_t>(hi)] = weight;
    w[static_cast<std::size_t>(i)] = weight;
  }
  // Affine map [-1, 1] -> [a, b].
  const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
  Rule1D rule;
  rule.nodes.resize(un);
  rule.weights.resize(un);
  for (std::size_t k = 0; k < un; ++k) {
    rule.nodes[k] = mid + half * x[k];
    rule.weights[k] = half * w[k];
  }
  return rule;
}

SphereRule sphere_rule(int n_theta, int n_phi) {
  if (n_theta < 1 || n_phi < 1) {
    throw std::invalid_argument("sphere_rule: need n_theta >= 1 and n_phi >= 1, got " +
                                std::to_string(n_theta) + " x " + std::to_string(n_phi));
  }
  const Rule1D gl = gauss_legendre(n_theta);
  SphereRule rule;
  const std::size_t count = static_cast<std::size_t>(n_theta) * static_cast<std::size_t>(n_phi);
  rule.directions.reserve(count);
  rule.weights.reserve(count);
  const double dphi = 2.0 * std::numbers::pi / n_phi;
  for (int i = 0; i < n_theta; ++i) {
    const double z = gl.nodes[static_cast<std::size_t>(i)];
    const double r = std::sqrt((1.0 - z) * (1.0 + z));
    const double w = gl.weights[static_cast<std::size_t>(i)] * dphi;
    for (int k = 0; k < n_phi; ++k) {
      const double phi = dphi * k;
      rule.directions.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
      rule.weights.push_back(w);
    }
  }
  return rule;
}

}  // namespace prt
