// SH rotation by the Ivanic-Ruedenberg recurrences. Contract: host/core/sh_rotation.h.
//
// References: J. Ivanic and K. Ruedenberg, "Rotation Matrices for Real Spherical Harmonics.
// Direct Determination by Recursion", J. Phys. Chem. 100 (1996) 6342-6347, and the
// "Additions and Corrections" in J. Phys. Chem. A 102 (1998) 9099-9100 (the u, v, w
// coefficients and the U, V, W, P terms below, with the erratum's corrections).
// Their real harmonics are ours up to normalisation per band: band 1 is (y, z, x) with no
// Condon-Shortley sign, so their recurrence applies unchanged with R^1 = the permuted R.
// tests/core/sh_rotation_test.cpp checks the result against evaluation at rotated directions.
#include "host/core/sh_rotation.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>
#include <string>

#include "host/core/sh.h"

namespace prt::sh {
namespace {

// Band l from band 1 (r, indices -1..1) and band l - 1 (prev, indices -(l-1)..l-1).
class BandBuilder {
 public:
  BandBuilder(int l, const Eigen::MatrixXd& r, const Eigen::MatrixXd& prev)
      : l_(l), r_(r), prev_(prev) {}

  Eigen::MatrixXd build() const {
    const int size = 2 * l_ + 1;
    Eigen::MatrixXd out(size, size);
    for (int m = -l_; m <= l_; ++m) {
      for (int n = -l_; n <= l_; ++n) {
        out(m + l_, n + l_) = entry(m, n);
      }
    }
    return out;
  }

 private:
  double r(int i, int j) const { return r_(i + 1, j + 1); }
  double prev(int a, int b) const { return prev_(a + l_ - 1, b + l_ - 1); }

  // The P function of the paper: band-1 row i combined with band l-1 row a, column b.
  double P(int i, int a, int b) const {
    if (b == l_) return r(i, 1) * prev(a, l_ - 1) - r(i, -1) * prev(a, -l_ + 1);
    if (b == -l_) return r(i, 1) * prev(a, -l_ + 1) + r(i, -1) * prev(a, l_ - 1);
    return r(i, 0) * prev(a, b);
  }

  double entry(int m, int n) const {
    const double dl = l_;
    const int am = std::abs(m);
    const double dam = am;
    const bool m0 = m == 0;
    // The paper's u, v, w coefficients; the denominator depends on whether |n| < l.
    const double denom =
        std::abs(n) < l_ ? static_cast<double>((l_ + n) * (l_ - n)) : 2.0 * dl * (2.0 * dl - 1.0);
    const double u = std::sqrt(static_cast<double>((l_ + m) * (l_ - m)) / denom);
    const double v = 0.5 * std::sqrt((m0 ? 2.0 : 1.0) * (dl + dam - 1.0) * (dl + dam) / denom) *
                     (m0 ? -1.0 : 1.0);
    const double w = m0 ? 0.0 : -0.5 * std::sqrt((dl - dam - 1.0) * (dl - dam) / denom);
    double sum = 0.0;
    // u vanishes for |m| = l and w for |m| >= l - 1; skipping them also keeps the P
    // arguments inside band l - 1.
    if (u != 0.0) sum += u * P(0, m, n);
    if (v != 0.0) sum += v * V(m, n);
    if (w != 0.0) sum += w * W(m, n);
    return sum;
  }

  double V(int m, int n) const {
    if (m == 0) return P(1, 1, n) + P(-1, -1, n);
    if (m > 0) {
      const bool m1 = m == 1;
      return P(1, m - 1, n) * (m1 ? std::sqrt(2.0) : 1.0) - (m1 ? 0.0 : P(-1, -m + 1, n));
    }
    const bool mm1 = m == -1;
    return (mm1 ? 0.0 : P(1, m + 1, n)) + P(-1, -m - 1, n) * (mm1 ? std::sqrt(2.0) : 1.0);
  }

  double W(int m, int n) const {
    // Only called with 0 < |m| < l - 1 (w = 0 otherwise).
    if (m > 0) return P(1, m + 1, n) + P(-1, -m - 1, n);
    return P(1, m - 1, n) - P(-1, -m + 1, n);
  }

  int l_;
  const Eigen::MatrixXd& r_;
  const Eigen::MatrixXd& prev_;
};

// Tolerance of the orthonormality check of the input; matches the unit-length tolerance of
// sh::evaluate (host/core/sh.h), the same "float-precision input is fine" budget.
constexpr double kRotationTolerance = 1e-6;

Eigen::Matrix3d checked_rotation(const Eigen::Matrix3d& R) {
  if (!R.allFinite()) throw std::invalid_argument("sh::Rotation: matrix has non-finite entries");
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(orth <= kRotationTolerance)) {
    throw std::invalid_argument(
        "sh::Rotation: matrix is not orthonormal (max |R^T R - I| = " + std::to_string(orth) + ")");
  }
  const double det = R.determinant();
  if (!(std::abs(det - 1.0) <= kRotationTolerance)) {
    throw std::invalid_argument("sh::Rotation: matrix is not a proper rotation (det = " +
                                std::to_string(det) + "; reflections are not rotations)");
  }
  // Nearest rotation: the polar factor U V^T (det is +1 here since det R is near +1).
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

}  // namespace

Rotation::Rotation(int order, const Eigen::Matrix3d& R) : order_(order) {
  if (order < 1 || order > kMaxOrder) {
    throw std::invalid_argument("sh::Rotation: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxOrder) + "]");
  }
  const Eigen::Matrix3d Q = checked_rotation(R);
  bands_.reserve(static_cast<std::size_t>(order));
  bands_.push_back(Eigen::MatrixXd::Ones(1, 1));
  if (order == 1) return;
  // Band 1 acts on (y, z, x): g = f(R^T s) has linear part (R a) . s when f's is a . s.
  constexpr int perm[3] = {1, 2, 0};  // m = -1, 0, 1  ->  y, z, x
  Eigen::MatrixXd r1(3, 3);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r1(i, j) = Q(perm[i], perm[j]);
  }
  bands_.push_back(r1);
  for (int l = 2; l < order; ++l) {
    bands_.push_back(BandBuilder(l, bands_[1], bands_[static_cast<std::size_t>(l - 1)]).build());
  }
}

void Rotation::apply(const double* in, double* out) const {
  // A copy of each band's input lets in == out; bands never exceed 2 kMaxOrder - 1 values.
  using BandVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxOrder - 1, 1>;
  for (int l = 0; l < order_; ++l) {
    const int size = 2 * l + 1;
    const BandVector x = Eigen::Map<const Eigen::VectorXd>(in + l * l, size);
    Eigen::Map<Eigen::VectorXd>(out + l * l, size).noalias() =
        bands_[static_cast<std::size_t>(l)] * x;
  }
}

std::vector<double> Rotation::apply(const std::vector<double>& in) const {
  if (in.size() != static_cast<std::size_t>(num_coeffs(order_))) {
    throw std::invalid_argument("sh::Rotation::apply: expected " +
                                std::to_string(num_coeffs(order_)) + " coefficients, got " +
                                std::to_string(in.size()));
  }
  std::vector<double> out(in.size());
  apply(in.data(), out.data());
  return out;
}

Eigen::MatrixXd Rotation::apply_columns(const Eigen::MatrixXd& in) const {
  if (in.rows() != num_coeffs(order_)) {
    throw std::invalid_argument("sh::Rotation::apply_columns: expected " +
                                std::to_string(num_coeffs(order_)) + " rows, got " +
                                std::to_string(in.rows()));
  }
  Eigen::MatrixXd out(in.rows(), in.cols());
  for (int l = 0; l < order_; ++l) {
    out.middleRows(l * l, 2 * l + 1).noalias() =
        bands_[static_cast<std::size_t>(l)] * in.middleRows(l * l, 2 * l + 1);
  }
  return out;
}

}  // namespace prt::sh
