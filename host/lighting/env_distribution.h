// Importance sampling of an equirectangular environment map: a piecewise-constant density over
// the map's texel cells, proportional to the radiance the map reconstructs in each cell times
// the cell's solid angle. Pure math (Eigen only): host/bake/reference.h uses it for next-event
// estimation.
//
// CONVENTION: host/core/sh_projection.h's equirect map: texel (x, y) of a W x H map is the cell
// u in [x/W, (x+1)/W), v in [y/H, (y+1)/H), phi = 2 pi u, theta = pi v (row 0 the zenith +z).
// Its solid angle is exact: Omega_y = (2 pi / W) (cos(pi y / H) - cos(pi (y + 1) / H)).
//
// THE DENSITY (after pbrt's image infinite light and its 2D piecewise-constant distribution,
// a marginal over rows and a conditional over columns: Pharr, Jakob and Humphreys, "Physically
// Based Rendering", 4th ed., the image infinite light and the appendix on sampling
// multidimensional functions): texel (x, y) gets the weight
//   w_xy = lum_xy * Omega_y,
// lum_xy the mean luminance (0.2126 R + 0.7152 G + 0.0722 B, every channel clamped at 0 first)
// of the map's reconstruction over the cell in (u, v), read with the filter the environment
// itself uses:
//   kNearest   the texel itself;
//   kBilinear  the exact (u, v) mean of the bilinear reconstruction over the cell: the
//              separable kernel (1/8, 3/4, 1/8) over the texel and its neighbours, wrapping in
//              x and clamping in y (the bilinear read clamps at the top and bottom rows).
// A texel is chosen with probability P_xy = w_xy / sum w (the row from the marginal over rows,
// then the column from that row's conditional over columns, each drawn in O(1) from an alias
// table: Walker 1977, Vose 1991), then a direction uniformly in SOLID ANGLE within the cell
// (phi uniform, cos theta uniform), so the density is constant on each cell:
//   pdf(s) = P_xy / Omega_y  for s in cell (x, y).
// (pbrt weights by sin theta at the texel centre and samples uniformly in (u, v), a density
// that varies as 1 / sin theta within a cell; drawing cos theta uniformly instead makes the
// weight the cell's exact solid angle and keeps the density finite at the poles.)
// Wherever the environment (read with the same filter) is positive, the density is positive:
// for kBilinear every texel whose value reaches into a cell has a positive kernel weight there.
// The density is only approximately proportional to the radiance inside a cell (the bilinear
// reconstruction varies within it, by a bounded factor); an estimator that divides by pdf()
// stays unbiased either way, as long as it uses these exact densities.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "host/core/image.h"

namespace prt {

// How an equirectangular map is read between pixel centres (host/bake/reference.h
// equirect_environment).
enum class EquirectFilter {
  kNearest,   // the pixel covering (u, v) (host/core/sh_projection.h's pixel cells)
  kBilinear,  // between the four nearest pixel centres ((x + 1/2) / W, (y + 1/2) / H), wrapping
              // in u, clamping in v at the top and bottom rows
};

// One slot of an alias table (env_distribution.cpp): the share of the slot its own bin keeps,
// and the bin that gets the rest.
struct AliasSlot {
  double prob;
  std::int32_t alias;
};

// A sampled world direction (unit) and its density with respect to solid angle (> 0).
struct EnvSample {
  Eigen::Vector3d direction;
  double pdf;
};

class EnvDistribution {
 public:
  // Builds the distribution of `map` read with `filter`. Cost O(W H) time and memory (24 bytes
  // per texel). Throws std::invalid_argument for an empty image, one whose rgb size is
  // not 3 W H, or a non-finite pixel. A map whose every weight is 0 (black, or non-positive)
  // gives an empty() distribution.
  EnvDistribution(const Image& map, EquirectFilter filter);

  // True when the map has no positive weight: nothing can be sampled (sample() must not be
  // called; pdf() is 0 everywhere).
  bool empty() const { return total_ == 0.0; }

  // A direction for uniforms u1 (column), u2 (row) in [0, 1) (values outside are clamped into
  // it; the bits each leaves after choosing its texel place the direction within the cell).
  // The returned pdf is the cell's density P_xy / Omega_y (pdf(direction) returns the same
  // value except within rounding of a cell border). Precondition: !empty() (std::logic_error).
  EnvSample sample(double u1, double u2) const;

  // The density at direction s (any non-zero finite vector; std::invalid_argument otherwise,
  // from sh::equirect_uv), with respect to solid angle; 0 in cells of zero weight.
  double pdf(const Eigen::Vector3d& s) const;

  // The probability P_xy of texel (x, y) (0 <= x < W, 0 <= y < H; unchecked), and the exact
  // solid angle of a texel in row y.
  double texel_probability(int x, int y) const;
  double texel_solid_angle(int y) const;
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  int width_, height_;
  double total_;                    // sum of the weights
  std::vector<AliasSlot> rows_;     // alias table of the marginal over rows (H)
  std::vector<AliasSlot> columns_;  // alias tables of each row's conditional (H x W)
  std::vector<double> density_;     // W H values: P_xy / Omega_y
  std::vector<double> cos_edge_;    // H + 1 values: cos(pi y / H)
};

}  // namespace prt
