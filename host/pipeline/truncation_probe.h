// What the SH orders alone lose under the actual environment, measured on pilot vertices
// (prt bake --auto's lighting and exit orders): for light order n, and exit order e for
// matrices, the relative RMS difference between the radiance that exact transfer of those
// orders gives (no ray sampling noise, no compression) and the radiance under the full map,
//   err(n, e) = sqrt( sum_p |R_p(n, e) - R_p(full)|^2 / sum_p |R_p(full)|^2 ),
// over the (vertex, view) pairs and with the error measure of `prt reference`
// (host/pipeline/measure.h pick_samples, relative_rms): this is its "lighting" part, and for
// matrices the exit order's truncation with it.
//
// Model of R_p (direct light only, the bake's local model, host/bake/bake.h): vertex p with frame F
// (tangent, bitangent, normal), local view v, albedo a, BRDF f, visibility V:
//   R_p(g) = a integral over H of f(v, s) s_z V(s) g(F s) ds,   g the lighting,
//   R_p(n, e) = a y_e(v) . P_e [ integral over H of y_e(v') R_{v'}(L_n) dv' ]   (matrices),
//   R_p(n, 1) = R_p(L_n)                                                        (vectors),
// L_n the order-n SH projection of the map, P_e the bake's exit projection (host/core/brdf.h
// projection_operator): exactly what a PRT result of orders (n, e) computes with converged
// transfer (t . l_n = integral of T L_n for vectors; M l_n the projection over views of the exit
// radiance under L_n for matrices).
//
// Estimator: per vertex, `samples` directions from an equal mixture of strategies: the map's
// importance (host/lighting/env_distribution.h), the ringing of the truncated light (sum over the
// probed orders of |L_n|, where a small bright light's truncated lobes are, tabulated), for a
// glossy BRDF its lobe at the vertex's view (host/core/brdf_sampling.h), and the cosine (which
// covers every direction, so the estimate is unbiased whatever the map);
// one shadow ray each (host/rays/ray_caster.h spawn_origin, as the bake casts them), shared by
// every lighting and every view, so the differences R(n, e) - R(full) are estimated with
// correlated samples. The view integral is the tabulated exit kernel for Lambert and Phong
// (host/core/exit_kernel.h), a fixed hemisphere rule (kProbeViewsZ x kProbeViewsPhi) for Ward.
// |D|^2 is estimated without bias as D^2 minus D's sample variance, so the
// probe's own noise does not inflate the error (error_upper adds kProbeConfidence standard
// deviations of that sum, the larger of a normal model's and the vertices' own spread,
// error_expected kProbeExpectedSigmas); `relative_noise` is the standard error of R(full)
// relative to it, sqrt(sum var / sum R^2).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "host/core/brdf.h"
#include "host/lighting/env_distribution.h"
#include "host/mesh/mesh.h"
#include "host/bake/reference.h"
#include "host/core/sh_projection.h"

namespace prt::pipeline {

inline constexpr int kProbeViewsZ = 12, kProbeViewsPhi = 32;
inline constexpr int kRingingMapWidth = 128;  // the ringing strategy's grid (see the estimator)
// Standard deviations above the estimate of the summed squared error for error_upper: where
// the truncation is below the probe's own resolution the point estimate is near 0, and only
// the bound says how small an error the probe can certify. Two, because the estimate is
// heavy-tailed under a map with small bright lights and the probe's orders share their
// samples, so a low draw lowers every high order at once (docs/tradeoff.md).
inline constexpr double kProbeConfidence = 2.0;
// Standard deviations above the estimate for error_expected, the central prediction: the
// point estimate's median sits above the converged value at a few thousand directions (the
// sample variance it subtracts misses rare large terms) yet falls to 0 where the truncation is
// below the probe's resolution; one deviation keeps the prediction off 0 without the bound's
// margin (docs/tradeoff.md, the --auto benchmark).
inline constexpr double kProbeExpectedSigmas = 1.0;

struct TruncationProbeOptions {
  Material material;  // with albedo
  Projection projection = Projection::LeastSquares;
  bool shadows = true;
  int max_light_order = 10;  // n in [1, max_light_order], at most sh::kMaxOrder
  int max_exit_order = 1;    // e in [1, max_exit_order]; 1 for vectors (Lambert)
  int samples = 1024;        // directions per vertex
  std::uint64_t seed = 1;
  // The ringing window the result is rendered with: L_n = sum over l < n of
  // window_factor(window, l, n) times band l of the map (host/core/sh_projection.h).
  sh::Window window = sh::Window::None;
  // The scene's frame from the environment's: world direction = env_to_world * env direction
  // (host/lighting/environment.h up_rotation).
  Eigen::Matrix3d env_to_world = Eigen::Matrix3d::Identity();
  // The equirectangular map (environment frame) that `env` reads by texel, or null. With it,
  // for vectors, the unshadowed part of each vertex's R(full) and R(n) is computed exactly
  // (the texel sum of max(s_z, 0) L, with each texel at its centre and its solid angle as
  // sh::project_equirect weighs it, and Funk-Hecke of the clamped cosine on L_n), and only the
  // blocked directions are sampled: an unblocked vertex's err(n) then carries no noise.
  const Image* exact_map = nullptr;
};

struct TruncationProbe {
  int max_light_order = 0, max_exit_order = 0;
  std::vector<double> error;           // err(n, e) at [(n - 1) max_exit_order + (e - 1)]
  std::vector<double> error_upper;     // err(n, e) plus kProbeConfidence of its noise, likewise
  std::vector<double> error_expected;  // plus kProbeExpectedSigmas of it, likewise
  double relative_noise = 0;           // of the full-map radiance estimate
  std::uint64_t rays = 0;
  double seconds = 0;
  double at(int n, int e) const { return error[index(n, e)]; }
  double upper(int n, int e) const { return error_upper[index(n, e)]; }
  double expected(int n, int e) const { return error_expected[index(n, e)]; }
  std::size_t index(int n, int e) const {
    return static_cast<std::size_t>((n - 1) * max_exit_order + (e - 1));
  }
};

// The probe at mesh vertices `vertices` towards world views `views` (one per vertex; for
// vectors the views are not used), under `env` with SH coefficients `env_sh` (order
// max_light_order, max_light_order^2 x 3), both in the environment's frame; env's distribution
// (host/bake/reference.h Environment) is the importance half of the mixture (none, or an empty one:
// cosine sampling only).
// The mesh needs frames. std::invalid_argument for sizes or orders out of range.
TruncationProbe probe_truncation(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                 const std::vector<Eigen::Vector3d>& views, const Environment& env,
                                 const Eigen::MatrixX3d& env_sh,
                                 const TruncationProbeOptions& options);

}  // namespace prt::pipeline
