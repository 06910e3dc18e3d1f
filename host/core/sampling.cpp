#include "host/core/sampling.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/random.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

// Salts keep the hash streams of different uses apart: the same user seed drives the scramble
// of each dimension and the vertex azimuths without the three being correlated. Arbitrary odd
// constants (the 64-bit golden ratio and its multiples).
constexpr std::uint64_t kGolden = kSplitMixGamma;
constexpr std::uint64_t kAzimuthSalt = 0x243f6a8885a308d3ULL;  // digits of pi

// Sobol direction numbers of dimension 1 (primitive polynomial x + 1, degree s = 1, m_1 = 1),
// as 32-bit fractions: v_1 = 1/2, v_j = v_{j-1} xor (v_{j-1} / 2) (Bratley and Fox 1988,
// recurrence for s = 1). Gives m = 1, 3, 5, 15, 17, 51, ...
constexpr std::array<std::uint32_t, 32> sobol_dim1_directions() {
  std::array<std::uint32_t, 32> v{};
  v[0] = 1u << 31;
  for (int j = 1; j < 32; ++j) v[j] = v[j - 1] ^ (v[j - 1] >> 1);
  return v;
}
constexpr std::array<std::uint32_t, 32> kSobolDim1 = sobol_dim1_directions();
static_assert(kSobolDim1[1] >> 30 == 3 && kSobolDim1[2] >> 29 == 5 && kSobolDim1[3] >> 28 == 15,
              "Sobol dimension-1 direction numbers m = 1, 3, 5, 15");

// Dimension 0 of the Sobol sequence: the van der Corput radical inverse, i.e. i's bits reversed.
std::uint32_t sobol_dim0(std::uint32_t i) {
  i = (i << 16) | (i >> 16);
  i = ((i & 0x00ff00ffu) << 8) | ((i & 0xff00ff00u) >> 8);
  i = ((i & 0x0f0f0f0fu) << 4) | ((i & 0xf0f0f0f0u) >> 4);
  i = ((i & 0x33333333u) << 2) | ((i & 0xccccccccu) >> 2);
  i = ((i & 0x55555555u) << 1) | ((i & 0xaaaaaaaau) >> 1);
  return i;
}

std::uint32_t sobol_dim1(std::uint32_t i) {
  std::uint32_t x = 0;
  for (int j = 0; i != 0; ++j, i >>= 1)
    if (i & 1u) x ^= kSobolDim1[j];
  return x;
}

// Owen's nested uniform scramble of a 32-digit binary fraction x. Digit d (d = 0 is the most
// significant) is flipped by a random bit that depends only on the node of the digit tree that
// x passes through at depth d: the d original digits above it. That makes the scramble a random
// permutation of [0, 1) that maps every dyadic interval onto a dyadic interval of the same
// length, which is what preserves the net property while making each point uniform.
// 32 hashes per coordinate: negligible next to the rays each direction is used for.
std::uint32_t owen_scramble(std::uint32_t x, std::uint64_t key) {
  std::uint32_t out = 0;
  for (int d = 0; d < 32; ++d) {
    const std::uint64_t above = d == 0 ? 0 : (x >> (32 - d));
    const std::uint64_t node = (std::uint64_t{1} << d) | above;  // unique per (depth, prefix)
    const std::uint32_t flip = static_cast<std::uint32_t>(mix64(key ^ mix64(node)) & 1u);
    const std::uint32_t digit = (x >> (31 - d)) & 1u;
    out |= (digit ^ flip) << (31 - d);
  }
  return out;
}

std::uint64_t dimension_key(std::uint64_t seed, std::uint64_t dim) {
  return mix64(seed ^ (kGolden * (dim + 1)));
}

// Shirley and Chiu's concentric map from [0, 1)^2 to the unit disk: squares around the centre
// go to rings, so the map is area-preserving (up to the constant pi / 4) and continuous.
Eigen::Vector2d concentric_disk(double u0, double u1) {
  const double a = 2.0 * u0 - 1.0, b = 2.0 * u1 - 1.0;
  if (a == 0.0 && b == 0.0) return {0.0, 0.0};
  double r, phi;
  if (std::abs(a) > std::abs(b)) {
    r = a;
    phi = (kPi / 4.0) * (b / a);
  } else {
    r = b;
    phi = kPi / 2.0 - (kPi / 4.0) * (a / b);
  }
  return {r * std::cos(phi), r * std::sin(phi)};
}

// The point of sample i of the seed's scrambled sequence, as a point of the unit disk.
// The Sobol index is 32-bit: callers pass count <= INT_MAX, so i < 2^31.
Eigen::Vector2d disk_point(std::uint32_t i, std::uint64_t key0, std::uint64_t key1) {
  constexpr double kInv2Pow32 = 1.0 / 4294967296.0;  // 32-bit digits to [0, 1), exact in double
  const double u0 = owen_scramble(sobol_dim0(i), key0) * kInv2Pow32;
  const double u1 = owen_scramble(sobol_dim1(i), key1) * kInv2Pow32;
  return concentric_disk(u0, u1);
}

void check_count(const char* function, int count) {
  if (count < 1)
    throw std::invalid_argument(std::string(function) + ": count must be >= 1, got " +
                                std::to_string(count));
}

template <class Lift>
std::vector<Eigen::Vector3f> hemisphere_samples(int count, std::uint64_t seed, Lift lift) {
  const std::uint64_t key0 = dimension_key(seed, 0), key1 = dimension_key(seed, 1);
  std::vector<Eigen::Vector3f> out(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i)
    out[static_cast<std::size_t>(i)] =
        lift(disk_point(static_cast<std::uint32_t>(i), key0, key1)).template cast<float>();
  return out;
}

}  // namespace

std::vector<Eigen::Vector3f> cosine_hemisphere_samples(int count, std::uint64_t seed) {
  check_count("cosine_hemisphere_samples", count);
  // Malley's method: a uniform point of the disk lifted vertically onto the hemisphere has
  // density cos(theta) / pi. max() absorbs the rounding of x^2 + y^2 slightly above 1.
  return hemisphere_samples(count, seed, [](const Eigen::Vector2d& d) {
    return Eigen::Vector3d(d.x(), d.y(), std::sqrt(std::max(0.0, 1.0 - d.squaredNorm())));
  });
}

std::vector<Eigen::Vector3f> uniform_hemisphere_samples(int count, std::uint64_t seed) {
  check_count("uniform_hemisphere_samples", count);
  // Equal-area lift: r^2 is uniform on the disk, so z = 1 - r^2 is uniform on [0, 1], which
  // (Archimedes' hat-box theorem) makes the point uniform on the hemisphere; the radial scale
  // sqrt(2 - r^2) puts it on the unit sphere: r^2 (2 - r^2) + (1 - r^2)^2 = 1.
  return hemisphere_samples(count, seed, [](const Eigen::Vector2d& d) {
    const double r2 = std::min(1.0, d.squaredNorm());
    const double scale = std::sqrt(2.0 - r2);
    return Eigen::Vector3d(d.x() * scale, d.y() * scale, 1.0 - r2);
  });
}

float vertex_azimuth(std::uint64_t seed, std::uint32_t vertex) {
  constexpr float kTwoPi = static_cast<float>(2.0 * kPi);
  const std::uint64_t h = mix64(mix64(seed ^ kAzimuthSalt) + vertex);
  // 24 bits: a float's mantissa; more would only be rounded away.
  const double turn = static_cast<double>(h >> 40) * (1.0 / 16777216.0);  // [0, 1)
  const float a = static_cast<float>(turn * 2.0 * kPi);
  // float(2 pi) is above the real 2 pi, and turns just below 1 can round up to it.
  return a < kTwoPi ? a : std::nextafter(kTwoPi, 0.0f);
}

}  // namespace prt
