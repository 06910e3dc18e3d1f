#include "host/core/dipole.h"

#include <cmath>
#include <numbers>

#include "host/core/error.h"

namespace prt {
namespace {

// e^(-s d) / d at d = sqrt(R^2 + z^2), the one shape every closed form above is built from.
double decay(double s, double z, double R) {
  const double d = std::sqrt(R * R + z * z);
  return std::exp(-s * d) / d;
}

std::string number(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

}  // namespace

const std::vector<MediumPreset>& medium_presets() {
  // Jensen, Marschner, Levoy, Hanrahan 2001, Figure 5: sigma_s' and sigma_a in mm^-1 for
  // red, green, blue. "skin" is their skin1.
  static const std::vector<MediumPreset> presets = {
      {"apple", {2.29, 2.39, 1.97}, {0.0030, 0.0034, 0.046}},
      {"chicken1", {0.15, 0.21, 0.38}, {0.015, 0.077, 0.19}},
      {"chicken2", {0.19, 0.25, 0.32}, {0.018, 0.088, 0.20}},
      {"cream", {7.38, 5.47, 3.15}, {0.0002, 0.0028, 0.0163}},
      {"ketchup", {0.18, 0.07, 0.03}, {0.061, 0.97, 1.45}},
      {"marble", {2.19, 2.62, 3.00}, {0.0021, 0.0041, 0.0071}},
      {"potato", {0.68, 0.70, 0.55}, {0.0024, 0.0090, 0.12}},
      {"skimmilk", {0.70, 1.22, 1.90}, {0.0014, 0.0025, 0.0142}},
      {"skin1", {0.74, 0.88, 1.01}, {0.032, 0.17, 0.48}},
      {"skin2", {1.09, 1.59, 1.79}, {0.013, 0.070, 0.145}},
      {"wholemilk", {2.55, 3.21, 3.77}, {0.0011, 0.0024, 0.014}},
      {"skin", {0.74, 0.88, 1.01}, {0.032, 0.17, 0.48}},
  };
  return presets;
}

Medium preset_medium(const std::string& name, double units_per_mm) {
  if (!std::isfinite(units_per_mm) || units_per_mm <= 0)
    throw InputError::value("scale", "scene units per millimetre must be finite and > 0, got " +
                                         number(units_per_mm));
  for (const MediumPreset& p : medium_presets()) {
    if (name != p.name) continue;
    Medium m;
    for (int c = 0; c < 3; ++c) {
      m.sigma_s[c] = p.sigma_s[c] / units_per_mm;
      m.sigma_a[c] = p.sigma_a[c] / units_per_mm;
    }
    m.eta = 1.3;
    validate_medium(m);  // a scale so extreme that a coefficient overflows or vanishes
    return m;
  }
  std::string names;
  for (const MediumPreset& p : medium_presets()) names += (names.empty() ? "" : ", ") + std::string(p.name);
  throw InputError::value("material", "unknown subsurface preset '" + name + "' (presets: " +
                                          names + ")");
}

void validate_medium(const Medium& m) {
  static const char* channel[3] = {"red", "green", "blue"};
  for (int c = 0; c < 3; ++c) {
    if (!std::isfinite(m.sigma_s[c]) || m.sigma_s[c] <= 0)
      throw InputError::value("material", std::string("subsurface sigma_s' (") + channel[c] +
                                              ") must be finite and > 0, got " +
                                              number(m.sigma_s[c]));
    if (!std::isfinite(m.sigma_a[c]) || m.sigma_a[c] <= 0)
      throw InputError::value("material", std::string("subsurface sigma_a (") + channel[c] +
                                              ") must be finite and > 0, got " +
                                              number(m.sigma_a[c]));
    if (!std::isfinite(m.sigma_s[c] + m.sigma_a[c]) ||
        !std::isfinite(3 * m.sigma_a[c] * (m.sigma_s[c] + m.sigma_a[c])))
      throw InputError::value("material", std::string("subsurface coefficients (") + channel[c] +
                                              ") overflow: sigma_s' " + number(m.sigma_s[c]) +
                                              ", sigma_a " + number(m.sigma_a[c]));
  }
  if (!(m.eta > 1 && m.eta <= kMaxSubsurfaceEta))
    throw InputError::value("material", "subsurface eta must be in (1, " +
                                            number(kMaxSubsurfaceEta) + "], got " + number(m.eta));
}

double diffuse_fresnel_reflectance(double eta) {
  return -1.440 / (eta * eta) + 0.710 / eta + 0.668 + 0.0636 * eta;
}

double normal_fresnel_reflectance(double eta) {
  const double r = (eta - 1) / (eta + 1);
  return r * r;
}

double Dipole::profile(double r) const {
  auto pole = [&](double z) {
    const double d = std::sqrt(r * r + z * z);
    return z * (sigma_tr * d + 1) * std::exp(-sigma_tr * d) / (d * d * d);
  };
  return alpha / (4 * std::numbers::pi) * (pole(z_r) + pole(z_v));
}

double Dipole::disk(double R) const {
  return alpha / 2 *
         ((std::exp(-sigma_tr * z_r) - z_r * decay(sigma_tr, z_r, R)) +
          (std::exp(-sigma_tr * z_v) - z_v * decay(sigma_tr, z_v, R)));
}

double Dipole::tail(double R) const {
  return alpha / 2 * (z_r * decay(sigma_tr, z_r, R) + z_v * decay(sigma_tr, z_v, R));
}

double Dipole::total() const {
  return alpha / 2 * (std::exp(-sigma_tr * z_r) + std::exp(-sigma_tr * z_v));
}

double Dipole::radius_holding(double fraction) const {
  const double all = total();
  if (!(all > 0)) return 0;
  const double rest = (1 - fraction) * all;
  double lo = 0, hi = z_v;
  while (tail(hi) > rest) hi *= 2;
  while (hi - lo > 1e-12 * hi) {
    const double mid = 0.5 * (lo + hi);
    (tail(mid) > rest ? lo : hi) = mid;
  }
  return hi;
}

Dipole make_dipole(const Medium& m, int c) {
  Dipole d;
  const double sigma_t = m.sigma_s[c] + m.sigma_a[c];
  d.alpha = m.sigma_s[c] / sigma_t;
  d.sigma_tr = std::sqrt(3 * m.sigma_a[c] * sigma_t);
  const double fdr = diffuse_fresnel_reflectance(m.eta);
  const double A = (1 + fdr) / (1 - fdr);
  d.z_r = 1 / sigma_t;
  d.z_v = d.z_r * (1 + 4 * A / 3);
  return d;
}

Eigen::Vector3d total_diffuse_reflectance(const Medium& m) {
  Eigen::Vector3d r;
  for (int c = 0; c < 3; ++c) r[c] = make_dipole(m, c).total();
  return r;
}

}  // namespace prt
