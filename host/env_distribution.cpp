#include "host/env_distribution.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "host/sh_projection.h"

namespace prt {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Rec. 709 luminance of the channels clamped at 0 (positive iff some channel is).
double luminance(const float* p) {
  return 0.2126 * std::max(0.0, double{p[0]}) + 0.7152 * std::max(0.0, double{p[1]}) +
         0.0722 * std::max(0.0, double{p[2]});
}

// Index of the bin of `u` in a CDF of n + 1 values (cdf[0] = 0, cdf[n] = 1): the first i with
// cdf[i] <= u < cdf[i + 1], so a bin of zero width is never returned for u in [0, 1).
int find_bin(const double* cdf, int n, double u) {
  const double* it = std::upper_bound(cdf + 1, cdf + n + 1, u);
  return std::clamp(static_cast<int>(it - (cdf + 1)), 0, n - 1);
}

// The position of u within bin i, in [0, 1).
double within(const double* cdf, int i, double u) {
  const double width = cdf[i + 1] - cdf[i];
  const double t = width > 0.0 ? (u - cdf[i]) / width : 0.5;
  return std::clamp(t, 0.0, std::nextafter(1.0, 0.0));
}

double clamp_unit(double u) {
  return std::isfinite(u) ? std::clamp(u, 0.0, std::nextafter(1.0, 0.0)) : 0.0;
}

}  // namespace

EnvDistribution::EnvDistribution(const Image& map, EquirectFilter filter)
    : width_(map.width), height_(map.height), total_(0.0) {
  if (map.width <= 0 || map.height <= 0 ||
      map.rgb.size() != 3 * static_cast<std::size_t>(map.width) *
                            static_cast<std::size_t>(map.height))
    throw std::invalid_argument("EnvDistribution: empty image or rgb size not 3 W H (" +
                                std::to_string(map.width) + " x " + std::to_string(map.height) +
                                ", " + std::to_string(map.rgb.size()) + " floats)");
  for (float f : map.rgb)
    if (!std::isfinite(f)) throw std::invalid_argument("EnvDistribution: non-finite pixel");
  const int W = width_, H = height_;
  const std::size_t n = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);

  std::vector<double> lum(n);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      lum[static_cast<std::size_t>(y) * W + x] = luminance(map.pixel(x, y));
  // The cell means of the reconstruction (file comment): separable (1/8, 3/4, 1/8), wrapping
  // in x, clamping in y.
  std::vector<double> mean = lum;
  if (filter == EquirectFilter::kBilinear) {
    constexpr double kSide = 0.125, kCentre = 0.75;
    std::vector<double> rows(n);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double* r = &lum[static_cast<std::size_t>(y) * W];
        rows[static_cast<std::size_t>(y) * W + x] =
            kCentre * r[x] + kSide * (r[(x + W - 1) % W] + r[(x + 1) % W]);
      }
    for (int y = 0; y < H; ++y) {
      const int up = std::max(0, y - 1), down = std::min(H - 1, y + 1);
      for (int x = 0; x < W; ++x)
        mean[static_cast<std::size_t>(y) * W + x] =
            kCentre * rows[static_cast<std::size_t>(y) * W + x] +
            kSide * (rows[static_cast<std::size_t>(up) * W + x] +
                     rows[static_cast<std::size_t>(down) * W + x]);
    }
  }

  cos_edge_.resize(static_cast<std::size_t>(H) + 1);
  for (int y = 0; y <= H; ++y) cos_edge_[y] = std::cos(kPi * y / H);
  cos_edge_[0] = 1.0;
  cos_edge_[H] = -1.0;

  // Weights, then the per-row conditional CDFs and the marginal over rows.
  column_cdf_.assign(static_cast<std::size_t>(H) * (W + 1), 0.0);
  row_cdf_.assign(static_cast<std::size_t>(H) + 1, 0.0);
  std::vector<double> row_sum(H, 0.0);
  for (int y = 0; y < H; ++y) {
    const double omega = texel_solid_angle(y);
    double* cdf = &column_cdf_[static_cast<std::size_t>(y) * (W + 1)];
    double acc = 0.0;
    for (int x = 0; x < W; ++x) {
      acc += mean[static_cast<std::size_t>(y) * W + x] * omega;
      cdf[x + 1] = acc;
    }
    row_sum[y] = acc;
    if (acc > 0.0) {
      for (int x = 1; x <= W; ++x) cdf[x] /= acc;
    } else {
      for (int x = 1; x <= W; ++x) cdf[x] = static_cast<double>(x) / W;  // never chosen
    }
    cdf[W] = 1.0;
    total_ += acc;
  }
  density_.assign(n, 0.0);
  if (total_ == 0.0) return;
  double acc = 0.0;
  for (int y = 0; y < H; ++y) {
    acc += row_sum[y];
    row_cdf_[y + 1] = acc / total_;
  }
  row_cdf_[H] = 1.0;
  // P_xy / Omega_y = mean_xy Omega_y / total / Omega_y.
  for (std::size_t i = 0; i < n; ++i) density_[i] = mean[i] / total_;
}

double EnvDistribution::texel_solid_angle(int y) const {
  return 2.0 * kPi / width_ * (cos_edge_[y] - cos_edge_[y + 1]);
}

double EnvDistribution::texel_probability(int x, int y) const {
  return density_[static_cast<std::size_t>(y) * width_ + x] * texel_solid_angle(y);
}

EnvSample EnvDistribution::sample(double u1, double u2) const {
  if (empty()) throw std::logic_error("EnvDistribution::sample: empty distribution");
  u1 = clamp_unit(u1);
  u2 = clamp_unit(u2);
  const int W = width_, H = height_;
  const int y = find_bin(row_cdf_.data(), H, u2);
  const double fy = within(row_cdf_.data(), y, u2);
  const double* cdf = &column_cdf_[static_cast<std::size_t>(y) * (W + 1)];
  const int x = find_bin(cdf, W, u1);
  const double fx = within(cdf, x, u1);
  const double phi = 2.0 * kPi * (x + fx) / W;
  const double c = std::clamp(cos_edge_[y] + fy * (cos_edge_[y + 1] - cos_edge_[y]), -1.0, 1.0);
  const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
  return {Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), c),
          density_[static_cast<std::size_t>(y) * W + x]};
}

double EnvDistribution::pdf(const Eigen::Vector3d& s) const {
  if (empty()) return 0.0;
  const Eigen::Vector2d uv = sh::equirect_uv(s);
  const int x = std::min(width_ - 1, static_cast<int>(uv.x() * width_));
  const int y = std::min(height_ - 1, static_cast<int>(uv.y() * height_));
  return density_[static_cast<std::size_t>(y) * width_ + x];
}

}  // namespace prt
