// Projection onto SH (functions and equirectangular maps), ringing windows and zonal-harmonic
// convolution. Convention: host/core/sh.h.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "host/core/image.h"

namespace prt::sh {

using SphereFunction = std::function<double(const Eigen::Vector3d&)>;

// Coefficients c_i = integral over the sphere of f(s) y_i(s) ds, computed with the product
// Gauss-Legendre x uniform-azimuth rule of host/core/quadrature.h. The rule integrates exactly every
// spherical polynomial of band < B, B = max(quadrature_bands, 2 * order - 1): with the default
// quadrature_bands = 0 the projection is exact (to rounding) for any f of band < order, since
// f y_i then has band <= 2 order - 2. A larger value integrates non-smooth f more accurately
// (the rule has ceil(B / 2) x B points). Returns order^2 values.
// Throws std::invalid_argument for order outside [1, kMaxOrder], quadrature_bands < 0, or an
// empty f.
std::vector<double> project(int order, const SphereFunction& f, int quadrature_bands = 0);

// Equirectangular (latitude-longitude) map convention: pixel (x, y) of a W x H map covers
// u in [x/W, (x+1)/W), v in [y/H, (y+1)/H); the direction of (u, v) is
//   theta = pi v (row 0 is the zenith +z),  phi = 2 pi u (column 0 starts at +x, then +y).
// Preconditions: u finite, 0 <= v <= 1; else std::invalid_argument.
Eigen::Vector3d equirect_direction(double u, double v);
// The inverse: (u, v) with u in [0, 1), v in [0, 1] for a unit (or any non-zero) s; at the
// poles u = 0. Throws std::invalid_argument for a zero or non-finite s.
Eigen::Vector2d equirect_uv(const Eigen::Vector3d& s);

// Projects every channel of an equirectangular map: returns order^2 x 3 coefficients, each
// pixel treated as a point sample at its centre ((x + 1/2) / W, (y + 1/2) / H) weighted by its
// exact solid angle (2 pi / W) (cos theta0 - cos theta1), so a constant map c projects to
// c * 2 sqrt(pi) in coefficient 0 to rounding, and the weights sum to 4 pi. Error for a smooth
// band-limited map: the midpoint rule in theta, O(l^2 / H^2) relative per coefficient of band l;
// columns are exact for |m| < W (uniform azimuths). Cost O(W H order + H order^2).
// Throws std::invalid_argument for an empty image or one whose rgb size is not 3 W H.
Eigen::MatrixX3d project_equirect(int order, const Image& map);

// Ringing windows: multiply band l by a sigma factor that falls from 1 at l = 0 towards 0 at
// l = order (Hanning: (1 + cos(pi l / order)) / 2; Lanczos: sinc(l / order) =
// sin(pi l / order) / (pi l / order)); both are 0 for l >= order, None is always 1.
// Preconditions: order >= 1, l >= 0, else std::invalid_argument.
enum class Window { None, Hanning, Lanczos };
double window_factor(Window w, int l, int order);
void apply_window(int order, Window w, double* coeffs);  // order^2 values, in place
// The windows' names on the command line: "none", "hanning", "lanczos". parse_window throws
// InputError(option, "unknown window 'NAME' (one of none, hanning, lanczos)") for another name.
const char* to_string(Window w);
Window parse_window(const std::string& name, const std::string& option = "--window");

// Zonal harmonics of rotationally symmetric kernels around +z: returns z_l = coefficient of
// y_l^0, for l = 0..order-1.
//  clamped cosine max(cos theta, 0): z_0 = sqrt(pi)/2, z_1 = sqrt(pi/3), z_2 = sqrt(5 pi)/8,
//    z_l = 0 for odd l > 1 (Ramamoorthi and Hanrahan 2001; closed form used, not quadrature):
//    for even l >= 2, z_l = sqrt((2l + 1) / (4 pi)) 2 pi (-1)^(l/2 - 1) / ((l + 2)(l - 1))
//    * C(l, l/2) / 2^l, with the binomial ratio by its product recurrence (no factorials).
//  normalised Phong lobe (n+1)/(2 pi) max(cos theta, 0)^n (integrates to 1 over the
//    hemisphere), for real exponent n >= 0: z_l = (n + 1) sqrt((2l + 1) / (4 pi)) I_l with
//    I_l = integral_0^1 z^n P_l(z) dz, I_0 = 1/(n+1), I_1 = 1/(n+2),
//    I_l = (n - l + 2) / (n + l + 1) I_{l-2}. Every factor has magnitude <= 1, so nothing
//    cancels or overflows at large n (n = 1e4 gives z_l -> sqrt((2l+1)/(4 pi)), the delta).
//    z_0 = 1 / sqrt(4 pi) for every n. Throws std::invalid_argument for n < 0 or non-finite.
// Both throw std::invalid_argument for order outside [1, kMaxOrder].
std::vector<double> clamped_cosine_zonal(int order);
std::vector<double> phong_lobe_zonal(int order, double exponent);

// Funk-Hecke convolution of f (order^2 coefficients, in place) with a zonal kernel:
// c_lm <- sqrt(4 pi / (2l + 1)) z_l c_lm. Convolving light with the clamped cosine gives
// irradiance. Throws std::invalid_argument if zonal has fewer than order values.
void convolve_zonal(int order, const std::vector<double>& zonal, double* coeffs);

}  // namespace prt::sh
