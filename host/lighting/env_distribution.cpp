#include "host/lighting/env_distribution.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/sh_projection.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

// Rec. 709 luminance of the channels clamped at 0 (positive iff some channel is).
double luminance(const float* p) {
  return 0.2126 * std::max(0.0, double{p[0]}) + 0.7152 * std::max(0.0, double{p[1]}) +
         0.0722 * std::max(0.0, double{p[2]});
}

// An alias table over n bins of weights w (Walker 1977; Vose 1991, "A linear algorithm for
// generating random numbers with a given distribution", IEEE TSE 17(9)): bin i keeps the share
// prob of its slot of width 1 / n and gives the rest to bin alias. Any bin of weight 0 has
// prob 0 and a positive alias, so it is never drawn. Precondition: sum w > 0.
void build_alias(const double* w, int n, AliasSlot* slots) {
  double sum = 0.0;
  for (int i = 0; i < n; ++i) sum += w[i];
  std::vector<double> scaled(n);
  std::vector<int> small, large;
  for (int i = 0; i < n; ++i) {
    scaled[i] = w[i] / sum * n;
    (scaled[i] < 1.0 ? small : large).push_back(i);
  }
  while (!small.empty() && !large.empty()) {
    const int s = small.back(), l = large.back();
    small.pop_back();
    slots[s] = {scaled[s], l};
    scaled[l] -= 1.0 - scaled[s];
    if (scaled[l] < 1.0) {
      large.pop_back();
      small.push_back(l);
    }
  }
  // What is left holds (to rounding) a full slot of its own; a zero-weight bin can only be
  // left by rounding, and then gives its slot to the heaviest bin.
  const int heaviest = static_cast<int>(std::max_element(w, w + n) - w);
  for (int i : large) slots[i] = {1.0, i};
  for (int i : small) slots[i] = w[i] > 0.0 ? AliasSlot{1.0, i} : AliasSlot{0.0, heaviest};
}

// Draws a bin from an alias table with uniform u in [0, 1); *rest is a fresh uniform in [0, 1)
// (what u's bits left after choosing the slot and the side).
int draw_alias(const AliasSlot* slots, int n, double u, double* rest) {
  const double x = u * n;
  const int slot = std::min(static_cast<int>(x), n - 1);
  const double f = std::min(x - slot, std::nextafter(1.0, 0.0));  // uniform in [0, 1)
  const double p = slots[slot].prob;
  const bool keep = f < p;
  const double t = keep ? f / p : (f - p) / (1.0 - p);
  *rest = std::clamp(t, 0.0, std::nextafter(1.0, 0.0));
  return keep ? slot : slots[slot].alias;
}

double clamp_unit(double u) {
  return std::isfinite(u) ? std::clamp(u, 0.0, std::nextafter(1.0, 0.0)) : 0.0;
}

}  // namespace

EnvDistribution::EnvDistribution(const Image& map, EquirectFilter filter)
    : width_(map.width), height_(map.height), total_(0.0) {
  if (map.width <= 0 || map.height <= 0 ||
      map.rgb.size() !=
          3 * static_cast<std::size_t>(map.width) * static_cast<std::size_t>(map.height))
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

  // Weights; the conditional over columns per row and the marginal over rows.
  std::vector<double> weight(n), row_sum(H, 0.0);
  for (int y = 0; y < H; ++y) {
    const double omega = texel_solid_angle(y);
    for (int x = 0; x < W; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * W + x;
      weight[i] = mean[i] * omega;
      row_sum[y] += weight[i];
    }
    total_ += row_sum[y];
  }
  density_.assign(n, 0.0);
  if (total_ == 0.0) return;
  rows_.resize(H);
  build_alias(row_sum.data(), H, rows_.data());
  columns_.assign(n, AliasSlot{0.0, 0});
  for (int y = 0; y < H; ++y)
    if (row_sum[y] > 0.0) {
      const std::size_t r = static_cast<std::size_t>(y) * W;
      build_alias(&weight[r], W, &columns_[r]);
    }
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
  double fx = 0.0, fy = 0.0;
  const int y = draw_alias(rows_.data(), H, u2, &fy);
  const int x = draw_alias(&columns_[static_cast<std::size_t>(y) * W], W, u1, &fx);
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
