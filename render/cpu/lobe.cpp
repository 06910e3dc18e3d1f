// The run-time lobe of transferred-incident files. Formulas: render/cpu/lobe.h.
#include "render/cpu/lobe.h"

#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"

namespace prt::render {

IncidentLobe incident_lobe(const Material& material, int order) {
  if (order < 1 || order > kMaxIncidentOrder)
    throw std::invalid_argument("incident_lobe: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxIncidentOrder) + "]");
  IncidentLobe lobe;
  lobe.order = order;
  for (int c = 0; c < 3; ++c) lobe.albedo[c] = material.albedo[c];
  std::vector<double> z;
  switch (material.kind) {
    case Material::Kind::Lambert:
      z = sh::clamped_cosine_zonal(order);
      for (double& x : z) x /= std::numbers::pi;
      lobe.mirror = false;
      lobe.dipole = 0;
      break;
    case Material::Kind::Phong:
      z = sh::phong_lobe_zonal(order, material.exponent + 1.0);
      lobe.mirror = true;
      lobe.dipole = 1.0 / (material.exponent + 1.0);
      break;
    case Material::Kind::Ward:
      throw InputError::value(
          "material",
          "ward is not a zonal lobe: a transferred-incident file is rendered with "
          "lambert or phong:EXPONENT");
  }
  lobe.g.resize(static_cast<std::size_t>(order));
  for (int l = 0; l < order; ++l)
    lobe.g[static_cast<std::size_t>(l)] =
        std::sqrt(4.0 * std::numbers::pi / (2.0 * l + 1.0)) * z[static_cast<std::size_t>(l)];
  return lobe;
}

void sh_evaluate_with_derivative(int order, const Eigen::Vector3d& s, const Eigen::Vector3d& w,
                                 double* y, double* dy) {
  if (order < 1 || order > sh::kMaxOrder)
    throw std::invalid_argument("sh_evaluate_with_derivative: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(sh::kMaxOrder) + "]");
  if (!(std::abs(s.squaredNorm() - 1.0) <= 2e-6))
    throw std::invalid_argument("sh_evaluate_with_derivative: direction is not unit length");
  if (!w.allFinite()) throw std::invalid_argument("sh_evaluate_with_derivative: w is not finite");
  // y_l^m = sqrt(2) Q_l^m(z) Re/Im p_m, p_m = (x + i y)^m (host/core/sh.h), so
  //   w . grad = sqrt(2) (w_z Q'(z) Re/Im p_m + Q Re/Im dp_m),  dp_m = w . grad p_m,
  //   p_m = p_{m-1} (x + i y),  dp_m = dp_{m-1} (x + i y) + p_{m-1} (w_x + i w_y),
  // and Q' follows by differentiating the Legendre recurrence of host/core/sh.cpp:
  //   Q_{m+1}^m = sqrt(2m + 3) z Q_m^m            -> Q'_{m+1} = sqrt(2m + 3) Q_m^m,
  //   Q_l^m = a (z Q_{l-1} - b Q_{l-2})            -> Q'_l = a (Q_{l-1} + z Q'_{l-1} - b Q'_{l-2}),
  //   a = sqrt((4 l^2 - 1) / (l^2 - m^2)), b = sqrt(((l - 1)^2 - m^2) / (4 (l - 1)^2 - 1)).
  const double z = s.z();
  const std::complex<double> xy(s.x(), s.y()), wxy(w.x(), w.y());
  std::complex<double> p(1.0, 0.0), dp(0.0, 0.0);
  double qmm = 0.28209479177387814;  // Q_0^0 = 1 / sqrt(4 pi)
  for (int m = 0; m < order; ++m) {
    if (m > 0) {
      dp = dp * xy + p * wxy;
      p = p * xy;
      qmm *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
    }
    const double scale = m == 0 ? 1.0 : std::sqrt(2.0);
    auto emit = [&](int l, double q, double dq) {
      if (m == 0) {
        y[sh::index(l, 0)] = q;
        dy[sh::index(l, 0)] = w.z() * dq;
        return;
      }
      y[sh::index(l, m)] = scale * q * p.real();
      y[sh::index(l, -m)] = scale * q * p.imag();
      dy[sh::index(l, m)] = scale * (w.z() * dq * p.real() + q * dp.real());
      dy[sh::index(l, -m)] = scale * (w.z() * dq * p.imag() + q * dp.imag());
    };
    emit(m, qmm, 0.0);
    if (m + 1 >= order) break;
    const double sub = std::sqrt(2.0 * m + 3.0);
    double q2 = qmm, d2 = 0.0;
    double q1 = sub * z * qmm, d1 = sub * qmm;
    emit(m + 1, q1, d1);
    for (int l = m + 2; l < order; ++l) {
      const double dl = l, dm = m;
      const double a = std::sqrt((4.0 * dl * dl - 1.0) / (dl * dl - dm * dm));
      const double b =
          std::sqrt(((dl - 1.0) * (dl - 1.0) - dm * dm) / (4.0 * (dl - 1.0) * (dl - 1.0) - 1.0));
      const double q = a * (z * q1 - b * q2);
      const double d = a * (q1 + z * d1 - b * d2);
      emit(l, q, d);
      q2 = q1;
      q1 = q;
      d2 = d1;
      d1 = d;
    }
  }
}

void lobe_weights(const IncidentLobe& lobe, const Eigen::Vector3d& v, double* u) {
  const int n = lobe.order;
  if (n < 1 || lobe.g.size() != static_cast<std::size_t>(n))
    throw InternalError("lobe_weights: a lobe of order " + std::to_string(n) + " with " +
                        std::to_string(lobe.g.size()) + " factors");
  const Eigen::Vector3d a =
      lobe.mirror ? Eigen::Vector3d(-v.x(), -v.y(), v.z()) : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d w = Eigen::Vector3d::UnitZ() - a.z() * a;
  const std::size_t count = static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  thread_local std::vector<double> y, dy;
  y.resize(count);
  dy.resize(count);
  sh_evaluate_with_derivative(n, a, w, y.data(), dy.data());
  for (int l = 0; l < n; ++l)
    for (int j = l * l; j < (l + 1) * (l + 1); ++j) {
      const auto i = static_cast<std::size_t>(j);
      u[i] = lobe.g[static_cast<std::size_t>(l)] * (a.z() * y[i] + lobe.dipole * dy[i]);
    }
}

}  // namespace prt::render
