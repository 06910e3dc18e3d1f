// Real spherical harmonics: evaluation at any order.
//
// CONVENTION (stated once, used everywhere in this project: host, kernels, shaders):
//  - Directions are unit vectors s = (x, y, z); +z is up. theta is the polar angle from +z,
//    phi = atan2(y, x) is the azimuth from +x towards +y.
//  - Index i = l(l+1) + m for band l >= 0 and -l <= m <= l. "Order n" means bands 0..n-1,
//    that is n^2 coefficients (order 5 gives 25).
//  - Real, orthonormal over the unit sphere, WITHOUT the Condon-Shortley phase (-1)^m:
//      y_l^m  = sqrt(2) K_l^m  P_l^m(cos theta)   cos(m phi)    m > 0
//      y_l^0  =         K_l^0  P_l^0(cos theta)                 m = 0
//      y_l^m  = sqrt(2) K_l^|m| P_l^|m|(cos theta) sin(|m| phi)  m < 0
//    with K_l^m = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!) and P_l^m the associated Legendre
//    functions without the (-1)^m factor. Band 1 is therefore
//      y_1^-1 = sqrt(3/(4 pi)) y,   y_1^0 = sqrt(3/(4 pi)) z,   y_1^1 = sqrt(3/(4 pi)) x.
//    This matches google/spherical-harmonics and Sloan's "Stupid SH Tricks" up to the sign of
//    odd m (those include the Condon-Shortley phase).
//  - Evaluation uses the normalised associated-Legendre recurrences (no factorials, no
//    overflow): K_l^m P_l^m (divided by sin^m theta, see evaluate()) is carried as one
//    product, so band 63 stays accurate to ~3e-14 absolute (tests/core/sh_test.cpp).
//  - Every function here is thread-safe (the recurrence table is a const function-local
//    static, initialised once).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace prt::sh {

// Largest order (number of bands) the general evaluation accepts. 31 bands is the project's
// required accuracy target; the recurrence itself stays stable well beyond this bound.
inline constexpr int kMaxOrder = 64;

// Orders up to this use hard-coded polynomials in x, y, z (tested against the recurrence).
inline constexpr int kFastMaxOrder = 6;

constexpr int index(int l, int m) { return l * (l + 1) + m; }
constexpr int num_coeffs(int order) { return order * order; }
// Band of coefficient i: the l with l^2 <= i < (l+1)^2.
int band_of(int i);

// Writes y_0(s) .. y_{order^2-1}(s) to out[0 .. order^2-1].
// Preconditions: 1 <= order <= kMaxOrder; s has unit length (| |s|^2 - 1 | <= 2e-6, i.e. |s|
// within 1e-6 of 1; it is not renormalised). Error: absolute error below 1e-13 per coefficient
// up to kMaxOrder (measured in tests/core/sh_test.cpp against a long-double evaluation of the same
// recurrence and by exact-quadrature orthonormality).
// Throws std::invalid_argument for an order out of range or a non-unit (or non-finite) s.
//
// Method: for each m, Q_l^m = Pbar_l^m / sin^m(theta) is a polynomial in z = cos theta that
// obeys the same three-term recurrence in l as Pbar_l^m, and sin^m(theta) (cos m phi, sin m phi)
// = (Re, Im) (x + i y)^m. Carrying Q and (x + i y)^m separately avoids atan2, the pole
// singularity of phi, and any factorial.
void evaluate(int order, const Eigen::Vector3d& s, double* out);
std::vector<double> evaluate(int order, const Eigen::Vector3d& s);

// Hard-coded polynomial evaluation for 1 <= order <= kFastMaxOrder; same output as
// evaluate() within rounding (1e-14 double, 1e-6 float, measured in tests/core/sh_test.cpp). Same
// unit-length precondition as evaluate(). Throws std::invalid_argument when order is outside
// [1, kFastMaxOrder] or s is not unit length.
void evaluate_fast(int order, const Eigen::Vector3d& s, double* out);
void evaluate_fast(int order, const Eigen::Vector3f& s, float* out);

// Dot product of a coefficient vector with the basis at s: the reconstructed function value.
// coeffs holds order^2 values. Same preconditions and exceptions as evaluate().
double reconstruct(int order, const double* coeffs, const Eigen::Vector3d& s);

// Normalised associated Legendre functions Pbar_l^m(z) = K_l^m P_l^m(z) (no Condon-Shortley
// phase, so Pbar_l^m(1 - eps) > 0 near the pole), for 0 <= m <= l < order, written to
// out[legendre_index(l, m)]; num_legendre(order) values. Then for m > 0
//   y_l^m(s) = sqrt(2) Pbar_l^m(cos theta) cos(m phi), y_l^-m(s) = sqrt(2) Pbar_l^m sin(m phi),
// and y_l^0 = Pbar_l^0. Used where the polar and azimuthal parts separate (equirect rows, the
// hemisphere Gram matrix). Preconditions: 1 <= order <= kMaxOrder, -1 <= z <= 1, else
// std::invalid_argument. Same recurrence and error as evaluate().
constexpr int legendre_index(int l, int m) { return l * (l + 1) / 2 + m; }
constexpr int num_legendre(int order) { return order * (order + 1) / 2; }
void legendre(int order, double z, double* out);

}  // namespace prt::sh
