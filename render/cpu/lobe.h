// The run-time BRDF of a transferred-incident file (TransferKind::Incident, host/bake/bake.h): the
// lobe that turns the transferred incident radiance of a vertex into its exit radiance towards
// the eye. Pure math (no GL); render/cpu/shading.h evaluates it per vertex on the CPU and
// render/gl/gl_renderer.h in its vertex shader.
//
// What an incident file holds (host/bake/bake.h): per vertex p a matrix T_p (light order N, N^2 x N^2)
// with b = T_p l the SH coefficients, in the vertex's local frame (tangent, bitangent, normal),
// of the incident radiance after transport, projected PLAINLY over the upper hemisphere H:
//   b_j = int_H y_j(s) L_in(s) ds
// (the direct term samples H uniformly with weight 2 pi / S and V_p; bounce terms add the light
// reflected by other vertices). So sum_j b_j y_j is the band-limited SH projection of L_in 1_H,
// which is zero below the horizon. The vertex's own BRDF and albedo are not in T_p.
//
// Exit radiance towards the local view v (|v| = 1), BRDF f with albedo a_c, per channel c:
//   L_c(v) = a_c int_H f(v, s) s_z L_in,c(s) ds                                          (1)
// the integral of f times the cosine that an exit bake folds into its matrices, so that an
// incident file rendered with material m matches the exit bake of m. Evaluated as
//   L_c(v) = a_c u(v) . b_c,   u_j(v) = g_l (a_z y_j(a) + d (w . grad y_j)(a)),  l = band of j,
//   w = e_z - a_z a                                                                       (2)
// with a lobe axis a, Funk-Hecke factors g_l and a dipole weight d:
//  - Lambert, f s_z = s_z / pi, zonal about the normal: a = e_z (so w = 0), d = 0,
//      g_l = sqrt(4 pi / (2l + 1)) z_l / pi, z_l = sh::clamped_cosine_zonal (irradiance / pi).
//  - Phong n (host/core/brdf.h: f = c max(r . s, 0)^n, c = (n + 2) / (2 pi), r = (-v_x, -v_y, v_z)):
//      a = r. Split the cosine as s_z = a_z (a . s) + w . s (w is orthogonal to a). The first
//      part, a_z c max(a . s, 0)^(n+1), is zonal about a: its Funk-Hecke factors are
//      g_l = sqrt(4 pi / (2l + 1)) z_l with z_l = sh::phong_lobe_zonal(N, n + 1), whose
//      normalisation (m + 1) / (2 pi) at m = n + 1 is exactly c. The second part,
//      c max(a . s, 0)^n (w . s), is the derivative along w of the zonal convolution with
//      c max(a . s, 0)^(n+1) / (n + 1), so d = 1 / (n + 1) with the same g_l.
//      The cosine is therefore not approximated: dropping the dipole term (the cosine taken at
//      the lobe's centre, a_z) costs 8-33% relative error over the view hemisphere
//      (IncidentLobe.DipoleTermIsNeeded, tests/render/cpu/lobe_test.cpp).
// (2) equals sum_j b_j int_S K(v, s) y_j(s) ds with the whole-sphere kernel K = f s_z extended
// by the same formula below the horizon, i.e. (1) with L_in 1_H replaced by its band-limited
// projection: the error is the overlap of the bands >= N of the lobe and of L_in 1_H (the
// horizon cut), at most |K - P_N K| |L_in 1_H - P_N (L_in 1_H)| per view (Cauchy-Schwarz).
// Measured against the exact integral (host/core/brdf.h brdf_light_row) under a smooth light,
// relative L2 over the view hemisphere: Lambert 4e-4 at N = 5, below 2e-5 at N = 8 and 10;
// phong:4 1.4e-2, 4.4e-5, 8.6e-6 at N = 5, 8, 10; phong:16 5.7e-2, 7.1e-3, 1.8e-3
// (IncidentLobe.MatchesTheBrdfRowUnderSmoothLightWithinTheTruncationBound, docs/render.md).
// Ward is not zonal and is refused (InputError naming --material).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "host/core/brdf.h"

namespace prt::render {

// Highest light order an incident file may have for rendering: the bake's matrix limit
// (host/bake/bake.h validate_bake_options).
inline constexpr int kMaxIncidentOrder = 10;

struct IncidentLobe {
  int order = 0;                 // N: the file's light order
  bool mirror = false;           // axis a: the local view's mirror direction (Phong), else e_z
  std::vector<double> g;         // g_l, l = 0 .. order - 1
  double dipole = 0;             // d
  double albedo[3] = {1, 1, 1};  // a_c, from Material::albedo
};

// The lobe of `material` at light order `order`. InputError::value("material", ...) for Ward (not a
// zonal lobe: the message lists lambert and phong:E); std::invalid_argument for an order outside
// [1, kMaxIncidentOrder].
IncidentLobe incident_lobe(const Material& material, int order);

// u(v) of (2), lobe.order^2 values, for a local view v (unit length within 1e-6, as
// sh::evaluate). Not renormalised. Views below the horizon (v_z <= 0) get the same formula.
void lobe_weights(const IncidentLobe& lobe, const Eigen::Vector3d& v, double* u);

// The real SH of host/core/sh.h at s and their directional derivatives along w:
//   y[j] = y_j(s),  dy[j] = (w . grad Y_j)(s),
// Y_j the polynomial extension of y_j to R^3 that the recurrence of host/core/sh.h defines
// (Q_l^m(z) {Re, Im} (x + i y)^m). For w orthogonal to s this is the derivative on the sphere
// along w, whichever extension (the one lobe_weights needs). Same recurrence and
// preconditions as sh::evaluate (1 <= order <= sh::kMaxOrder, |s| = 1 within 1e-6; else
// std::invalid_argument); w any finite vector.
void sh_evaluate_with_derivative(int order, const Eigen::Vector3d& s, const Eigen::Vector3d& w,
                                 double* y, double* dy);

}  // namespace prt::render
