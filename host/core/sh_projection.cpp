// Projection, windows and zonal harmonics. Contracts: host/core/sh_projection.h.
#include "host/core/sh_projection.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/error.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"

namespace prt::sh {
namespace {

constexpr double kPi = std::numbers::pi;

void check_order(int order, const char* where) {
  if (order < 1 || order > kMaxOrder) {
    throw std::invalid_argument(std::string(where) + ": order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxOrder) + "]");
  }
}

}  // namespace

std::vector<double> project(int order, const SphereFunction& f, int quadrature_bands) {
  check_order(order, "sh::project");
  if (quadrature_bands < 0) {
    throw std::invalid_argument("sh::project: quadrature_bands must be >= 0, got " +
                                std::to_string(quadrature_bands));
  }
  if (!f) throw std::invalid_argument("sh::project: empty function");
  const int bands = std::max(quadrature_bands, 2 * order - 1);
  // Exact for band < min(2 n_theta, n_phi) (host/core/quadrature.h): n_theta = ceil(bands / 2).
  const SphereRule rule = sphere_rule((bands + 1) / 2, bands);
  const int n = num_coeffs(order);
  std::vector<double> coeffs(static_cast<std::size_t>(n), 0.0);
  std::vector<double> y(static_cast<std::size_t>(n));
  for (std::size_t k = 0; k < rule.directions.size(); ++k) {
    const Eigen::Vector3d& s = rule.directions[k];
    const double wf = rule.weights[k] * f(s);
    evaluate(order, s, y.data());
    for (std::size_t i = 0; i < y.size(); ++i) coeffs[i] += wf * y[i];
  }
  return coeffs;
}

Eigen::Vector3d equirect_direction(double u, double v) {
  if (!std::isfinite(u) || !(v >= 0.0 && v <= 1.0)) {
    throw std::invalid_argument("sh::equirect_direction: need finite u and v in [0, 1], got (" +
                                std::to_string(u) + ", " + std::to_string(v) + ")");
  }
  const double theta = kPi * v, phi = 2.0 * kPi * u;
  const double st = std::sin(theta);
  return {st * std::cos(phi), st * std::sin(phi), std::cos(theta)};
}

Eigen::Vector2d equirect_uv(const Eigen::Vector3d& s) {
  const double norm = s.norm();
  if (!std::isfinite(norm) || norm == 0.0) {
    throw std::invalid_argument("sh::equirect_uv: direction is zero or non-finite");
  }
  // atan2 of the unnormalised components is scale-invariant; acos needs the clamp because
  // s.z() / norm can exceed 1 by an ulp.
  double u = std::atan2(s.y(), s.x()) / (2.0 * kPi);
  if (u < 0.0) u += 1.0;
  if (u >= 1.0) u = 0.0;  // u = -0.0 or -tiny + 1 rounding to 1
  const double v = std::acos(std::clamp(s.z() / norm, -1.0, 1.0)) / kPi;
  return {u, v};
}

Eigen::MatrixX3d project_equirect(int order, const Image& map) {
  check_order(order, "sh::project_equirect");
  if (map.width <= 0 || map.height <= 0) {
    throw std::invalid_argument("sh::project_equirect: empty image (" + std::to_string(map.width) +
                                " x " + std::to_string(map.height) + ")");
  }
  const int W = map.width, H = map.height;
  if (map.rgb.size() != 3 * static_cast<std::size_t>(W) * static_cast<std::size_t>(H)) {
    throw std::invalid_argument("sh::project_equirect: rgb holds " +
                                std::to_string(map.rgb.size()) + " floats, expected 3 * " +
                                std::to_string(W) + " * " + std::to_string(H));
  }
  // The azimuthal and polar parts separate (y = sqrt 2 Pbar_l^m(cos theta) {cos, sin}(m phi)),
  // so each row is first reduced to its Fourier sums over columns for m < order, and only then
  // combined with the Legendre values of the row: O(W H order + H order^2).
  const auto uorder = static_cast<std::size_t>(order);
  std::vector<double> cos_table(uorder * static_cast<std::size_t>(W));
  std::vector<double> sin_table(cos_table.size());
  for (int x = 0; x < W; ++x) {
    const double phi = 2.0 * kPi * (x + 0.5) / W;
    for (int m = 0; m < order; ++m) {
      const std::size_t k = static_cast<std::size_t>(x) * uorder + static_cast<std::size_t>(m);
      cos_table[k] = std::cos(m * phi);
      sin_table[k] = std::sin(m * phi);
    }
  }
  Eigen::MatrixX3d coeffs = Eigen::MatrixX3d::Zero(num_coeffs(order), 3);
  std::vector<double> pbar(static_cast<std::size_t>(num_legendre(order)));
  // Row sums: fc(m, ch) = sum_x pixel * cos(m phi_x), fs likewise with sin.
  Eigen::MatrixX3d fc(order, 3), fs(order, 3);
  const double dphi = 2.0 * kPi / W;
  for (int yr = 0; yr < H; ++yr) {
    const double theta0 = kPi * yr / H, theta1 = kPi * (yr + 1) / H;
    // cos theta0 - cos theta1 written without cancellation near the poles.
    const double band_area =
        2.0 * std::sin(0.5 * (theta0 + theta1)) * std::sin(0.5 * (theta1 - theta0));
    const double solid_angle = dphi * band_area;
    fc.setZero();
    fs.setZero();
    for (int x = 0; x < W; ++x) {
      const float* p = map.pixel(x, yr);
      const std::size_t base = static_cast<std::size_t>(x) * uorder;
      for (int m = 0; m < order; ++m) {
        const double c = cos_table[base + static_cast<std::size_t>(m)];
        const double s = sin_table[base + static_cast<std::size_t>(m)];
        for (int ch = 0; ch < 3; ++ch) {
          fc(m, ch) += c * static_cast<double>(p[ch]);
          fs(m, ch) += s * static_cast<double>(p[ch]);
        }
      }
    }
    legendre(order, std::cos(kPi * (yr + 0.5) / H), pbar.data());
    for (int l = 0; l < order; ++l) {
      coeffs.row(index(l, 0)) +=
          solid_angle * pbar[static_cast<std::size_t>(legendre_index(l, 0))] * fc.row(0);
      for (int m = 1; m <= l; ++m) {
        const double w = solid_angle * std::numbers::sqrt2 *
                         pbar[static_cast<std::size_t>(legendre_index(l, m))];
        coeffs.row(index(l, m)) += w * fc.row(m);
        coeffs.row(index(l, -m)) += w * fs.row(m);
      }
    }
  }
  return coeffs;
}

double window_factor(Window w, int l, int order) {
  if (order < 1 || l < 0) {
    throw std::invalid_argument("sh::window_factor: need order >= 1 and l >= 0, got order " +
                                std::to_string(order) + ", l " + std::to_string(l));
  }
  if (w == Window::None) return 1.0;
  if (l >= order) return 0.0;
  const double t = static_cast<double>(l) / order;
  switch (w) {
    case Window::Hanning: return 0.5 * (1.0 + std::cos(kPi * t));
    case Window::Lanczos: return l == 0 ? 1.0 : std::sin(kPi * t) / (kPi * t);
    case Window::None: break;
  }
  return 1.0;
}

void apply_window(int order, Window w, double* coeffs) {
  check_order(order, "sh::apply_window");
  for (int l = 0; l < order; ++l) {
    const double f = window_factor(w, l, order);
    for (int m = -l; m <= l; ++m) coeffs[index(l, m)] *= f;
  }
}

const char* to_string(Window w) {
  switch (w) {
    case Window::None: return "none";
    case Window::Hanning: return "hanning";
    case Window::Lanczos: return "lanczos";
  }
  return "unknown";
}

Window parse_window(const std::string& name, const std::string& option) {
  for (Window w : {Window::None, Window::Hanning, Window::Lanczos})
    if (name == to_string(w)) return w;
  throw InputError(option, "unknown window '" + name + "' (one of none, hanning, lanczos)");
}

std::vector<double> clamped_cosine_zonal(int order) {
  check_order(order, "sh::clamped_cosine_zonal");
  std::vector<double> z(static_cast<std::size_t>(order), 0.0);
  // Ramamoorthi and Hanrahan, "An Efficient Representation for Irradiance Environment Maps"
  // (SIGGRAPH 2001), eq. 8, gives the Funk-Hecke factor A_l; z_l = sqrt((2l+1)/(4 pi)) A_l.
  // A_0 = pi, A_1 = 2 pi / 3, odd l > 1 vanish.
  z[0] = std::sqrt(kPi) / 2.0;
  if (order > 1) z[1] = std::sqrt(kPi / 3.0);
  double binomial_ratio = 1.0;  // C(l, l/2) / 2^l, from l - 2 to l by the factor (l - 1) / l
  for (int l = 2; l < order; l += 2) {
    const double dl = l;
    binomial_ratio *= (dl - 1.0) / dl;
    const double sign = (l / 2 - 1) % 2 == 0 ? 1.0 : -1.0;
    const double A = 2.0 * kPi * sign / ((dl + 2.0) * (dl - 1.0)) * binomial_ratio;
    z[static_cast<std::size_t>(l)] = std::sqrt((2.0 * dl + 1.0) / (4.0 * kPi)) * A;
  }
  return z;
}

std::vector<double> phong_lobe_zonal(int order, double exponent) {
  check_order(order, "sh::phong_lobe_zonal");
  if (!std::isfinite(exponent) || exponent < 0.0) {
    throw std::invalid_argument("sh::phong_lobe_zonal: exponent must be finite and >= 0, got " +
                                std::to_string(exponent));
  }
  const double n = exponent;
  // I_l = integral_0^1 z^n P_l(z) dz = sqrt(pi) 2^(-n-1) Gamma(n + 1)
  //       / (Gamma(1 + n/2 - l/2) Gamma(n/2 + l/2 + 3/2))
  // (the classical Mellin transform of P_l on [0, 1]); the ratio I_l / I_{l-2} of the Gamma
  // functions is (n - l + 2) / (n + l + 1). Evaluating Gamma directly would overflow for large
  // n; the ratio recurrence never does.
  std::vector<double> I(static_cast<std::size_t>(order));
  I[0] = 1.0 / (n + 1.0);
  if (order > 1) I[1] = 1.0 / (n + 2.0);
  for (int l = 2; l < order; ++l) {
    const double dl = l;
    I[static_cast<std::size_t>(l)] =
        (n - dl + 2.0) / (n + dl + 1.0) * I[static_cast<std::size_t>(l - 2)];
  }
  std::vector<double> z(I.size());
  for (int l = 0; l < order; ++l) {
    const double dl = l;
    // 2 pi * (n + 1) / (2 pi) from the azimuth and the normalisation; K_l^0 from y_l^0.
    z[static_cast<std::size_t>(l)] =
        (n + 1.0) * std::sqrt((2.0 * dl + 1.0) / (4.0 * kPi)) * I[static_cast<std::size_t>(l)];
  }
  return z;
}

void convolve_zonal(int order, const std::vector<double>& zonal, double* coeffs) {
  check_order(order, "sh::convolve_zonal");
  if (zonal.size() < static_cast<std::size_t>(order)) {
    throw std::invalid_argument("sh::convolve_zonal: " + std::to_string(zonal.size()) +
                                " zonal coefficients for order " + std::to_string(order));
  }
  for (int l = 0; l < order; ++l) {
    const double f = std::sqrt(4.0 * kPi / (2.0 * l + 1.0)) * zonal[static_cast<std::size_t>(l)];
    for (int m = -l; m <= l; ++m) coeffs[index(l, m)] *= f;
  }
}

}  // namespace prt::sh
