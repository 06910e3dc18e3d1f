// Numerical self-checks of the SH core, used by the command line and quoted in the README.
// Each returns a measured error of the shipped code, not a formula.
#pragma once

#include <vector>

namespace prt::sh {

struct OrthonormalityResult {
  int order;
  double max_abs_error;  // max over all i, j of |G_ij - delta_ij|
};

// Gram matrix G_ij = sum_k w_k y_i(s_k) y_j(s_k) of sh::evaluate over an exact product rule
// (host/core/quadrature.h: sphere_rule(order rounded up to even, 2 order - 1), exact for products of
// SH of band < order), so G - I is pure rounding of the evaluation and of the rule.
// The rule's z -> -z symmetry and the bitwise parity of evaluate() (verified at every node;
// the plain full product is used if it ever failed) make the blocks of mixed (l + m) parity
// exactly zero, so only the two parity blocks are multiplied: a quarter of the full work.
// Cost O(order^6) (timings: docs/stability.md).
// Throws std::invalid_argument for order outside [1, kMaxOrder].
OrthonormalityResult orthonormality_error(int order);

// Rotation invariance of reconstruction: for random unit-norm coefficient vectors f
// (i.i.d. normal entries, normalised), random rotations R (uniform unit quaternions) and
// random directions s, the max over all of
//   | reconstruct(Rotation(R).apply(f), R s) - reconstruct(f, s) |.
// The RMS of f(s) over the sphere is 1/sqrt(4 pi) ~ 0.28 for such f (Parseval), so this is
// close to a relative error. 8 rotations x 64 directions; deterministic for a given seed and
// standard library (std::mt19937 with std::normal_distribution).
// Throws std::invalid_argument for order outside [1, kMaxOrder].
double rotation_error(int order, unsigned seed);

// Band-block orthogonality of Rotation: the max over 8 random rotations (uniform unit
// quaternions, seeded as rotation_error) and every band l < order of max |D_l D_l^T - I|.
// Throws std::invalid_argument for order outside [1, kMaxOrder].
double rotation_orthogonality_error(int order, unsigned seed);

struct ComposedRotationResult {
  int order;
  int count;
  // | |v_count| / |v_0| - 1 | for v_k = Rotation(order, R_k).apply(v_{k-1}), count random R_k
  // and a random v_0 (i.i.d. normal entries).
  double norm_drift;
  // max_i |v_count - Rotation(order, M).apply(v_0)|_i / |v_0| with M = R_count ... R_1, the
  // plain product of the 3x3 matrices in double, not re-orthonormalised (Rotation's
  // constructor replaces M by its polar factor anyway).
  double sequence_vs_single;
  // max |M^T M - I| of that product: how far the double product drifts from a rotation.
  double product_orthogonality;
  // max |M - M_ld| against the same product in long double (x87 80-bit where available):
  // the rounding of the product itself, the part of sequence_vs_single the polar factor
  // cannot remove (it only removes the symmetric, non-rotation part).
  double product_rounding;
};

// count composed random rotations applied one after another (see ComposedRotationResult).
// Deterministic for a given seed and standard library. Cost: count constructions of Rotation.
// Throws std::invalid_argument for order outside [1, kMaxOrder] or count < 1.
ComposedRotationResult composed_rotations(int order, int count, unsigned seed);

// Condition number of hemisphere_gram(n) for n = 1..max_order (element n - 1).
// Throws std::invalid_argument for max_order outside [1, kMaxOrder].
std::vector<double> gram_condition_numbers(int max_order);

}  // namespace prt::sh
