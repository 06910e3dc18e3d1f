// Real spherical harmonics: the general recurrence and the hard-coded low-order polynomials.
// Convention and method: host/core/sh.h.
#include "host/core/sh.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace prt::sh {
namespace {

void check_order(int order, int max_order, const char* where) {
  if (order < 1 || order > max_order) {
    throw std::invalid_argument(std::string(where) + ": order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(max_order) + "]");
  }
}

// | |s|^2 - 1 | <= 2e-6 is |s| = 1 within 1e-6 (first order); written so that NaN fails.
template <typename V>
void check_unit(const V& s, const char* where) {
  const double n2 = static_cast<double>(s.squaredNorm());
  if (!(std::abs(n2 - 1.0) <= 2e-6)) {
    throw std::invalid_argument(
        std::string(where) + ": direction is not unit length (|s|^2 = " + std::to_string(n2) + ")");
  }
}

// Coefficients of the normalised associated-Legendre recurrences, for l, m < kMaxOrder:
//   Q_m^m     = diag[m] * Q_{m-1}^{m-1},  diag[m] = sqrt((2m + 1) / (2m)),  Q_0^0 = 1/sqrt(4 pi)
//   Q_{m+1}^m = sub[m] * z * Q_m^m,       sub[m]  = sqrt(2m + 3)
//   Q_l^m     = a(l,m) (z Q_{l-1}^m - b(l,m) Q_{l-2}^m),
//     a = sqrt((4 l^2 - 1) / (l^2 - m^2)),  b = sqrt(((l - 1)^2 - m^2) / (4 (l - 1)^2 - 1)).
// These follow from the standard recurrence (l - m) P_l^m = (2l - 1) z P_{l-1}^m
// - (l + m - 1) P_{l-2}^m multiplied by the normalisation K_l^m; the factorials cancel into
// the square roots above, so nothing overflows at any order.
struct Recurrence {
  double diag[kMaxOrder];
  double sub[kMaxOrder];
  double a[kMaxOrder][kMaxOrder];
  double b[kMaxOrder][kMaxOrder];
  Recurrence() {
    for (int m = 0; m < kMaxOrder; ++m) {
      const double dm = m;
      diag[m] = m == 0 ? 0.0 : std::sqrt((2.0 * dm + 1.0) / (2.0 * dm));
      sub[m] = std::sqrt(2.0 * dm + 3.0);
      for (int l = 0; l < kMaxOrder; ++l) {
        const double dl = l;
        if (l >= m + 2) {
          a[l][m] = std::sqrt((4.0 * dl * dl - 1.0) / (dl * dl - dm * dm));
          b[l][m] = std::sqrt(((dl - 1.0) * (dl - 1.0) - dm * dm) /
                              (4.0 * (dl - 1.0) * (dl - 1.0) - 1.0));
        } else {
          a[l][m] = 0.0;
          b[l][m] = 0.0;
        }
      }
    }
  }
};

const Recurrence& recurrence() {
  static const Recurrence table;  // thread-safe one-time initialisation (C++11 statics)
  return table;
}

// 1 / sqrt(4 pi): y_0^0, and Q_0^0.
constexpr double kY00 = 0.28209479177387814;

// Calls emit(l, m, Q_l^m(z)) for 0 <= m <= l < order, m-major. The caller multiplies by the
// azimuthal / sin^m factor it needs.
template <typename Emit>
void for_each_q(int order, double z, Emit&& emit) {
  const Recurrence& r = recurrence();
  double qmm = kY00;
  for (int m = 0; m < order; ++m) {
    if (m > 0) qmm *= r.diag[m];
    emit(m, m, qmm);
    if (m + 1 >= order) break;
    double q2 = qmm;                 // Q_{l-2}^m
    double q1 = r.sub[m] * z * qmm;  // Q_{l-1}^m
    emit(m + 1, m, q1);
    for (int l = m + 2; l < order; ++l) {
      const double q = r.a[l][m] * (z * q1 - r.b[l][m] * q2);
      emit(l, m, q);
      q2 = q1;
      q1 = q;
    }
  }
}

// The hard-coded polynomials, bands 0..5, generated symbolically from
// y_l^m = sqrt(2) K_l^|m| (d^|m| P_l / dz^|m|)(z) {Re, Im}(x + i y)^|m| (no Condon-Shortley
// phase, as in host/core/sh.h). c_m = Re (x + i y)^m, s_m = Im (x + i y)^m, expanded by the binomial
// theorem. Each comment gives the exact constant and the integer polynomial; the numeric
// constants are that constant times each polynomial coefficient, rounded to double.
template <typename T>
void evaluate_fast_impl(int order, T x, T y, T z, T* out) {
  // Band 0.
  // y_0^0 = sqrt(1/(4 pi)) (1)
  out[0] = T(0.28209479177387814);
  if (order == 1) return;
  // Band 1.
  const T c1 = x, s1 = y;
  // y_1^0 = sqrt(3/(4 pi)) (z)
  out[2] = T(0.48860251190291992) * z;
  // y_1^{+-1} = sqrt(3/(4 pi)) (1) {c1, s1}
  out[3] = T(0.48860251190291992) * c1;
  out[1] = T(0.48860251190291992) * s1;
  if (order == 2) return;
  // Band 2.
  const T x2 = x * x, y2 = y * y, z2 = z * z;
  const T c2 = x2 - y2, s2 = T(2) * x * y;
  // y_2^0 = sqrt(5/(16 pi)) (3*z^2 - 1)
  out[6] = T(0.94617469575755997) * z2 - T(0.31539156525251999);
  // y_2^{+-1} = sqrt(15/(4 pi)) (z) {c1, s1}
  {
    const T q = T(1.0925484305920792) * z;
    out[7] = q * c1;
    out[5] = q * s1;
  }
  // y_2^{+-2} = sqrt(15/(16 pi)) (1) {c2, s2}
  out[8] = T(0.54627421529603959) * c2;
  out[4] = T(0.54627421529603959) * s2;
  if (order == 3) return;
  // Band 3.
  const T c3 = x * (x2 - T(3) * y2), s3 = y * (T(3) * x2 - y2);
  // y_3^0 = sqrt(7/(16 pi)) (5*z^3 - 3*z)
  out[12] = (T(1.865881662950577) * z2 - T(1.1195289977703462)) * z;
  // y_3^{+-1} = sqrt(21/(32 pi)) (5*z^2 - 1) {c1, s1}
  {
    const T q = T(2.2852289973223288) * z2 - T(0.45704579946446572);
    out[13] = q * c1;
    out[11] = q * s1;
  }
  // y_3^{+-2} = sqrt(105/(16 pi)) (z) {c2, s2}
  {
    const T q = T(1.4453057213202771) * z;
    out[14] = q * c2;
    out[10] = q * s2;
  }
  // y_3^{+-3} = sqrt(35/(32 pi)) (1) {c3, s3}
  out[15] = T(0.59004358992664352) * c3;
  out[9] = T(0.59004358992664352) * s3;
  if (order == 4) return;
  // Band 4.
  const T c4 = x2 * x2 - T(6) * x2 * y2 + y2 * y2, s4 = T(4) * x * y * (x2 - y2);
  // y_4^0 = sqrt(9/(256 pi)) (35*z^4 - 30*z^2 + 3)
  out[20] = (T(3.7024941420321507) * z2 - T(3.1735664074561289)) * z2 + T(0.31735664074561293);
  // y_4^{+-1} = sqrt(45/(32 pi)) (7*z^3 - 3*z) {c1, s1}
  {
    const T q = (T(4.683325804901024) * z2 - T(2.0071396306718676)) * z;
    out[21] = q * c1;
    out[19] = q * s1;
  }
  // y_4^{+-2} = sqrt(45/(64 pi)) (7*z^2 - 1) {c2, s2}
  {
    const T q = T(3.3116114351514603) * z2 - T(0.47308734787877998);
    out[22] = q * c2;
    out[18] = q * s2;
  }
  // y_4^{+-3} = sqrt(315/(32 pi)) (z) {c3, s3}
  {
    const T q = T(1.7701307697799304) * z;
    out[23] = q * c3;
    out[17] = q * s3;
  }
  // y_4^{+-4} = sqrt(315/(256 pi)) (1) {c4, s4}
  out[24] = T(0.62583573544917614) * c4;
  out[16] = T(0.62583573544917614) * s4;
  if (order == 5) return;
  // Band 5.
  const T c5 = x * (x2 * x2 - T(10) * x2 * y2 + T(5) * y2 * y2);
  const T s5 = y * (T(5) * x2 * x2 - T(10) * x2 * y2 + y2 * y2);
  // y_5^0 = sqrt(11/(256 pi)) (63*z^5 - 70*z^3 + 15*z)
  out[30] = ((T(7.3678703145656863) * z2 - T(8.1865225717396513)) * z2 + T(1.754254836801354)) * z;
  // y_5^{+-1} = sqrt(165/(256 pi)) (21*z^4 - 14*z^2 + 1) {c1, s1}
  {
    const T q = (T(9.5118796751096362) * z2 - T(6.3412531167397566)) * z2 + T(0.45294665119569694);
    out[31] = q * c1;
    out[29] = q * s1;
  }
  // y_5^{+-2} = sqrt(1155/(64 pi)) (3*z^3 - z) {c2, s2}
  {
    const T q = (T(7.1903051774599858) * z2 - T(2.3967683924866621)) * z;
    out[32] = q * c2;
    out[28] = q * s2;
  }
  // y_5^{+-3} = sqrt(385/(512 pi)) (9*z^2 - 1) {c3, s3}
  {
    const T q = T(4.4031446949172537) * z2 - T(0.48923829943525038);
    out[33] = q * c3;
    out[27] = q * s3;
  }
  // y_5^{+-4} = sqrt(3465/(256 pi)) (z) {c4, s4}
  {
    const T q = T(2.0756623148810411) * z;
    out[34] = q * c4;
    out[26] = q * s4;
  }
  // y_5^{+-5} = sqrt(693/(512 pi)) (1) {c5, s5}
  out[35] = T(0.65638205684017015) * c5;
  out[25] = T(0.65638205684017015) * s5;
}

}  // namespace

int band_of(int i) {
  if (i < 0) throw std::invalid_argument("band_of: negative index " + std::to_string(i));
  int l = static_cast<int>(std::sqrt(static_cast<double>(i)));
  // sqrt of an int is exact or nearly so; fix the rare off-by-one at perfect squares.
  while (l * l > i) --l;
  while ((l + 1) * (l + 1) <= i) ++l;
  return l;
}

void evaluate(int order, const Eigen::Vector3d& s, double* out) {
  check_order(order, kMaxOrder, "sh::evaluate");
  check_unit(s, "sh::evaluate");
  const double x = s.x(), y = s.y(), z = s.z();
  // (cm, sm) = (Re, Im) (x + i y)^m, advanced once per m; for_each_q visits m in order.
  double cm = 1.0, sm = 0.0;
  int current_m = 0;
  for_each_q(order, z, [&](int l, int m, double q) {
    if (m != current_m) {
      const double c = cm * x - sm * y;
      sm = cm * y + sm * x;
      cm = c;
      current_m = m;
    }
    if (m == 0) {
      out[index(l, 0)] = q;
    } else {
      const double qs = std::numbers::sqrt2 * q;
      out[index(l, m)] = qs * cm;
      out[index(l, -m)] = qs * sm;
    }
  });
}

std::vector<double> evaluate(int order, const Eigen::Vector3d& s) {
  check_order(order, kMaxOrder, "sh::evaluate");
  std::vector<double> out(static_cast<std::size_t>(num_coeffs(order)));
  evaluate(order, s, out.data());
  return out;
}

void legendre(int order, double z, double* out) {
  check_order(order, kMaxOrder, "sh::legendre");
  if (!(z >= -1.0 && z <= 1.0)) {
    throw std::invalid_argument("sh::legendre: z = " + std::to_string(z) + " is outside [-1, 1]");
  }
  // (1 - z)(1 + z) keeps relative accuracy of sin theta near the poles, where 1 - z^2 cancels.
  const double sin_theta = std::sqrt((1.0 - z) * (1.0 + z));
  double sin_m = 1.0;
  int current_m = 0;
  for_each_q(order, z, [&](int l, int m, double q) {
    if (m != current_m) {
      sin_m *= sin_theta;
      current_m = m;
    }
    out[legendre_index(l, m)] = q * sin_m;
  });
}

void evaluate_fast(int order, const Eigen::Vector3d& s, double* out) {
  check_order(order, kFastMaxOrder, "sh::evaluate_fast");
  check_unit(s, "sh::evaluate_fast");
  evaluate_fast_impl<double>(order, s.x(), s.y(), s.z(), out);
}

void evaluate_fast(int order, const Eigen::Vector3f& s, float* out) {
  check_order(order, kFastMaxOrder, "sh::evaluate_fast");
  check_unit(s, "sh::evaluate_fast");
  evaluate_fast_impl<float>(order, s.x(), s.y(), s.z(), out);
}

double reconstruct(int order, const double* coeffs, const Eigen::Vector3d& s) {
  check_order(order, kMaxOrder, "sh::reconstruct");
  // A stack buffer (32 KiB at kMaxOrder) keeps this allocation-free for use in inner loops.
  double y[kMaxOrder * kMaxOrder];
  if (order <= kFastMaxOrder) {
    evaluate_fast(order, s, y);
  } else {
    evaluate(order, s, y);
  }
  double sum = 0.0;
  for (int i = 0; i < num_coeffs(order); ++i) sum += coeffs[i] * y[i];
  return sum;
}

}  // namespace prt::sh
