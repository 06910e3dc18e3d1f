#include "host/lighting/lighting.h"

#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/core/sh_rotation.h"

namespace prt::lighting {

Lighting rotate(const Lighting& lighting, const Eigen::Matrix3d& rotation) {
  if (lighting.order < 1 || lighting.order > sh::kMaxOrder)
    throw InputError("lighting", "order " + std::to_string(lighting.order) + " is outside [1, " +
                                     std::to_string(sh::kMaxOrder) + "]");
  const std::size_t n =
      static_cast<std::size_t>(lighting.order) * static_cast<std::size_t>(lighting.order);
  if (lighting.rgb.size() != 3 * n)
    throw InputError("lighting", "has " + std::to_string(lighting.rgb.size()) +
                                     " coefficients, order " + std::to_string(lighting.order) +
                                     " RGB needs " + std::to_string(3 * n));
  const sh::Rotation rot(lighting.order, rotation);
  Lighting out;
  out.order = lighting.order;
  out.rgb.resize(3 * n);
  std::vector<double> in(n), res(n);
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t j = 0; j < n; ++j) in[j] = lighting.rgb[c * n + j];
    rot.apply(in.data(), res.data());
    for (std::size_t j = 0; j < n; ++j) out.rgb[c * n + j] = static_cast<float>(res[j]);
  }
  return out;
}

// The default environment, per channel c (s a unit direction, z up):
//   L_c(s) = sky_c (0.7 + 0.3 z) + sun_c ((1 + s . d) / 2)^4,
//   sky = (0.55, 0.65, 0.85) (bluish, brighter towards +z, dimmer but lit below the horizon),
//   sun = (0.8, 0.65, 0.45) (warm), d = normalize(0.4, 0.3, 0.85).
// Both terms are polynomials of degree <= 4 in s, so L has band <= 4 (kEnvironmentBand). The
// projection uses a rule exact for band < order + 4 (the band of L y_i is at most order + 3),
// so every order is projected exactly, to rounding; bands >= 5 are zero and for order >= 5 the
// SH sum is L itself, which is non-negative (each term is). For orders 1..4 the truncation
// keeps the sum non-negative too: the sky term outweighs the sun lobe's ringing (checked at
// every order in tests/render/cpu/shading_test.cpp). default_environment_radiance evaluates the
// same function from the same constants.
namespace {

constexpr double kSkyRgb[3] = {0.55, 0.65, 0.85};
constexpr double kSunRgb[3] = {0.8, 0.65, 0.45};
constexpr int kEnvironmentBand = 4;

const Eigen::Vector3d& sun_direction() {
  static const Eigen::Vector3d d = Eigen::Vector3d(0.4, 0.3, 0.85).normalized();
  return d;
}
double sky_term(const Eigen::Vector3d& s) { return 0.7 + 0.3 * s.z(); }
double sun_term(const Eigen::Vector3d& s) {
  const double h = 0.5 * (1.0 + s.dot(sun_direction()));
  return (h * h) * (h * h);
}

}  // namespace

Eigen::Vector3d default_environment_radiance(const Eigen::Vector3d& s) {
  const double sky = sky_term(s), sun = sun_term(s);
  return {kSkyRgb[0] * sky + kSunRgb[0] * sun, kSkyRgb[1] * sky + kSunRgb[1] * sun,
          kSkyRgb[2] * sky + kSunRgb[2] * sun};
}

Lighting default_environment(int order) {
  if (order < 1 || order > sh::kMaxOrder)
    throw InputError("lighting", "order " + std::to_string(order) + " is outside [1, " +
                                     std::to_string(sh::kMaxOrder) + "]");
  const int bands = order + kEnvironmentBand;
  const std::vector<double> sky = sh::project(order, sky_term, bands);
  const std::vector<double> sun = sh::project(order, sun_term, bands);
  const std::size_t n = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  Lighting out;
  out.order = order;
  out.rgb.resize(3 * n);
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t j = 0; j < n; ++j)
      out.rgb[c * n + j] = static_cast<float>(kSkyRgb[c] * sky[j] + kSunRgb[c] * sun[j]);
  return out;
}

}  // namespace prt::lighting
