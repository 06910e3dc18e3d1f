// Lighting environments: loading and checking equirect maps, the built-in analytic sky sampled
// to a map, SH lighting of either, and the scene's up axis. Contracts: host/lighting/environment.h.
// The analytic function itself (default_environment_radiance) is host/lighting/lighting.cpp's,
// beside its projection, from one set of constants.
#include "host/lighting/environment.h"

#include <algorithm>
#include <cstdio>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "host/core/error.h"
#include "host/io/image_io.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"

namespace prt::lighting {
namespace {

void check_order(int order) {
  if (order < 1 || order > sh::kMaxOrder)
    throw InputError("lighting", "order " + std::to_string(order) + " is outside [1, " +
                                     std::to_string(sh::kMaxOrder) + "]");
}

}  // namespace

Environment load_environment(const std::string& path) {
  Image map = load_image(path);  // InputError(path, ...) for every file problem
  if (map.width != 2 * map.height)
    throw InputError(path, "is " + std::to_string(map.width) + " x " + std::to_string(map.height) +
                               ", not an equirectangular map (the width must be twice the "
                               "height)");
  float largest = 0.0f;
  std::size_t at = 0;
  for (std::size_t q = 0; q < map.rgb.size(); ++q)
    if (map.rgb[q] > largest) largest = map.rgb[q], at = q;
  if (largest > kMaxRadiance) {
    const std::size_t pixel = at / 3, w = static_cast<std::size_t>(map.width);
    char value[32];
    std::snprintf(value, sizeof value, "%.3g", static_cast<double>(largest));
    throw InputError(path, std::string("pixel value ") + value + " (x " +
                               std::to_string(pixel % w) + ", y " + std::to_string(pixel / w) +
                               ") is above 1e30: its SH lighting would overflow float");
  }
  // Pixels are finite (load_image refuses NaN and infinities), so the comparisons are exact.
  const float floor = -kNegativeTolerance * largest;
  std::size_t refused = 0, first = 0;
  for (std::size_t q = 0; q < map.rgb.size(); ++q) {
    if (map.rgb[q] >= 0.0f) continue;
    if (map.rgb[q] < floor) {
      if (refused++ == 0) first = q;
    } else {
      map.rgb[q] = 0.0f;  // lossy-compression noise
    }
  }
  if (refused > 0) {
    const std::size_t pixel = first / 3, w = static_cast<std::size_t>(map.width);
    throw InputError(path, std::to_string(refused) + " negative pixel value(s) below -" +
                               std::to_string(kNegativeTolerance) + " times the largest value " +
                               std::to_string(largest) + " (first at x " +
                               std::to_string(pixel % w) + ", y " + std::to_string(pixel / w) +
                               ": " + std::to_string(map.rgb[first]) +
                               "); radiance cannot be negative");
  }
  return Environment{path, std::move(map), false};
}

Image downsample_equirect(const Image& map, int factor) {
  if (factor < 1 || map.width % factor != 0 || map.height % factor != 0)
    throw InputError::value("width", "the map's " + std::to_string(map.width) + " x " +
                                         std::to_string(map.height) +
                                         " texels do not divide by " + std::to_string(factor));
  Image out;
  out.width = map.width / factor;
  out.height = map.height / factor;
  out.rgb.assign(3 * static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height),
                 0.0f);
  const double pi = std::numbers::pi;
  for (int Y = 0; Y < out.height; ++Y)
    for (int X = 0; X < out.width; ++X) {
      double sum[3] = {0, 0, 0}, weights = 0;
      for (int dy = 0; dy < factor; ++dy) {
        const int y = Y * factor + dy;
        const double w = std::cos(pi * y / map.height) - std::cos(pi * (y + 1) / map.height);
        for (int dx = 0; dx < factor; ++dx) {
          const float* p = map.pixel(X * factor + dx, y);
          for (int c = 0; c < 3; ++c) sum[c] += w * p[c];
          weights += w;
        }
      }
      float* q = out.pixel(X, Y);
      for (int c = 0; c < 3; ++c) q[c] = static_cast<float>(sum[c] / weights);
    }
  return out;
}

Environment builtin_environment() {
  return Environment{"built-in sky", default_environment_map(kDefaultMapWidth, kDefaultMapHeight),
                     true};
}

Image default_environment_map(int width, int height) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("default_environment_map: size " + std::to_string(width) + " x " +
                                std::to_string(height) + " is not positive");
  Image map;
  map.width = width;
  map.height = height;
  map.rgb.resize(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const Eigen::Vector3d s =
          sh::equirect_direction((x + 0.5) / width, (y + 0.5) / height).normalized();
      const Eigen::Vector3d c = default_environment_radiance(s);
      float* px = map.pixel(x, y);
      for (int k = 0; k < 3; ++k) px[k] = static_cast<float>(c[k]);
    }
  return map;
}

Lighting environment_lighting(const Environment& env, int order, sh::Window window) {
  check_order(order);
  const std::size_t n = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  Lighting out;
  if (env.builtin) {
    out = default_environment(order);
  } else {
    const Eigen::MatrixX3d coeffs = sh::project_equirect(order, env.map);  // order^2 x 3
    out.order = order;
    out.rgb.resize(3 * n);
    for (std::size_t c = 0; c < 3; ++c)
      for (std::size_t j = 0; j < n; ++j)
        out.rgb[c * n + j] =
            static_cast<float>(coeffs(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(c)));
  }
  if (window != sh::Window::None)
    for (std::size_t j = 0; j < n; ++j) {
      const double f = sh::window_factor(window, sh::band_of(static_cast<int>(j)), order);
      for (std::size_t c = 0; c < 3; ++c)
        out.rgb[c * n + j] = static_cast<float>(out.rgb[c * n + j] * f);
    }
  return out;
}

Lighting scene_lighting(const Environment& env, int order, char up, sh::Window window) {
  const Eigen::Matrix3d q = up_rotation(up);
  return rotate(environment_lighting(env, order, window), q);
}

Eigen::Matrix3d up_rotation(char axis) {
  Eigen::Matrix3d r;
  switch (axis) {
    case 'z': return Eigen::Matrix3d::Identity();
    case 'y':        // -90 degrees about +x: z -> y, y -> -z
      r << 1, 0, 0,  //
          0, 0, 1,   //
          0, -1, 0;
      return r;
    case 'x':        // +90 degrees about +y: z -> x, x -> -z
      r << 0, 0, 1,  //
          0, 1, 0,   //
          -1, 0, 0;
      return r;
    default:
      throw InputError::value(
          "up", (std::isgraph(static_cast<unsigned char>(axis))
                     ? "'" + std::string(1, axis) + "'"
                     : "character code " + std::to_string(static_cast<unsigned char>(axis))) +
                    " is not an axis (use x, y or z)");
  }
}

Eigen::Vector3d evaluate_lighting(const Lighting& lighting, const Eigen::Vector3d& s) {
  check_order(lighting.order);
  const std::size_t n =
      static_cast<std::size_t>(lighting.order) * static_cast<std::size_t>(lighting.order);
  if (lighting.rgb.size() != 3 * n)
    throw InputError("lighting", "has " + std::to_string(lighting.rgb.size()) +
                                     " coefficients, order " + std::to_string(lighting.order) +
                                     " RGB needs " + std::to_string(3 * n));
  const double len = s.norm();
  if (!(len > 0) || !std::isfinite(len))
    throw std::invalid_argument("evaluate_lighting: direction is zero or not finite");
  std::vector<double> y(n);
  sh::evaluate(lighting.order, s / len, y.data());
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t j = 0; j < n; ++j)
      out[static_cast<Eigen::Index>(c)] += y[j] * lighting.rgb[c * n + j];
  return out;
}

}  // namespace prt::lighting
