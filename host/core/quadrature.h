// Quadrature rules for integrals on [-1, 1] and on the sphere.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace prt {

// n-point Gauss-Legendre rule on [a, b]: exact for polynomials of degree <= 2n - 1.
// Nodes ascending, symmetric about (a + b) / 2 with equal mirrored weights (an odd rule has
// its middle node exactly at the midpoint); weights sum to b - a. Nodes by Newton iteration on
// the Legendre recurrence to full double precision (measured in tests/core/quadrature_test.cpp:
// every monomial of degree <= 2n - 1 integrates to within 1e-14 relative for n <= 64, and
// smooth integrands to 1e-14 at n = 500).
// Preconditions: n >= 1, a and b finite, a <= b (a == b gives zero weights); else
// std::invalid_argument.
struct Rule1D {
  std::vector<double> nodes, weights;
};
Rule1D gauss_legendre(int n, double a = -1.0, double b = 1.0);

// Product rule on the unit sphere: Gauss-Legendre in z = cos theta (n_theta nodes) times
// n_phi equally spaced azimuths phi_k = 2 pi k / n_phi (k = 0 is +x). Integrates exactly every
// spherical polynomial of band < min(2 n_theta, n_phi) (so the product of two SH of band < L
// needs n_theta >= L, n_phi >= 2L - 1). Weights sum to 4 pi. Directions are unit length to
// rounding, ring by ring (z ascending), azimuth ascending within a ring.
// Preconditions: n_theta >= 1, n_phi >= 1, else std::invalid_argument.
struct SphereRule {
  std::vector<Eigen::Vector3d> directions;
  std::vector<double> weights;
};
SphereRule sphere_rule(int n_theta, int n_phi);

}  // namespace prt
