// Rotation of SH coefficient vectors of any order by a 3x3 rotation matrix.
// Convention: host/core/sh.h.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace prt::sh {

// The block-diagonal SH rotation for bands 0..order-1 built from a proper rotation R
// (Ivanic-Ruedenberg recurrences, J. Phys. Chem. 1996 with the 1998 erratum, adapted to the
// convention of host/core/sh.h).
//
// Contract: if c holds the coefficients of f, apply(c) holds the coefficients of the rotated
// function g(s) = f(R^T s), so that reconstruct(g, R s) == reconstruct(f, s).
// Rotation(order, A) applied after Rotation(order, B) equals Rotation(order, A * B).
// Band 1 is R itself with rows and columns permuted to (y, z, x), the order of m = -1, 0, 1.
// Preconditions: 1 <= order <= kMaxOrder; R orthonormal with det +1 within 1e-6 (max entry of
// |R^T R - I| and |det R - 1|), else std::invalid_argument (reflections, det -1, are rejected:
// the recurrence assumes a proper rotation). R is replaced by its nearest rotation (the polar factor of its SVD) before the
// recurrence, so a matrix that drifted by rounding still gives orthogonal blocks.
// Error: each band block orthogonal within 1e-12 at order 31; rotated reconstructions match
// within 1e-12 at order 31 (tests/core/sh_rotation_test.cpp; measured 5e-15 and 4e-14). Beyond
// band ~35 the recurrence amplifies rounding by roughly 2x every 5 bands: max |D^T D - I| of
// band 63 measured 1e-12 to 2e-11 over random rotations. Cost: O(order^3) to build,
// sum over bands of (2l + 1)^2 multiply-adds per apply().
class Rotation {
 public:
  Rotation(int order, const Eigen::Matrix3d& R);

  int order() const { return order_; }
  // The (2l+1) x (2l+1) block of band l; rows and columns ordered by m = -l..l.
  // Precondition: 0 <= l < order().
  const Eigen::MatrixXd& band(int l) const { return bands_[l]; }

  // out = rotated coefficients; in and out hold order^2 values. They may be the same array
  // (in-place rotation); partially overlapping arrays are not allowed.
  void apply(const double* in, double* out) const;
  // Throws std::invalid_argument unless in.size() == order^2.
  std::vector<double> apply(const std::vector<double>& in) const;
  // Rotates every column (for example the R, G, B coefficient vectors of a lighting
  // environment). Throws std::invalid_argument unless in.rows() == order^2.
  Eigen::MatrixXd apply_columns(const Eigen::MatrixXd& in) const;

 private:
  int order_;
  std::vector<Eigen::MatrixXd> bands_;
};

}  // namespace prt::sh
