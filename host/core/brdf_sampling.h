// Directions drawn in proportion to a BRDF, and their densities, side by side (local frame, +z
// the normal, v the view towards the eye with v_z > 0). Every sampler here has its pdf next to
// it, and the pdf is exactly the density of that sampler's directions (solid-angle measure):
//   cosine:  p(s) = max(s_z, 0) / pi,
//   Phong:   p(s) = (n + 1) / (2 pi) (r . s)^n on the cap r . s > 0, r = (-v_x, -v_y, v_z),
//   Ward:    the half vector h with density exp(-tan^2(d) g(phi)) / (pi a_x a_y cos^3(d)),
//            g = cos^2 phi / a_x^2 + sin^2 phi / a_y^2, mapped to s = reflect(v, h) with
//            the Jacobian 1 / (4 v . h) (Walter 2005, "Notes on the Ward BRDF", Cornell
//            PCG-05-06),
//   mixture: p_brdf(s) = c p_cos(s) + (1 - c) p_lobe(s | v), c = 1 for Lambert and
//            kCosineMixture for Phong and Ward: the lobe concentrates the samples and the
//            cosine part covers every direction above the horizon, so an estimator weighted
//            by 1 / p_brdf is unbiased for any integrand supported on the hemisphere.
// The lobes may put directions below the horizon (s_z <= 0): the caller drops those.
#pragma once

#include <Eigen/Core>

#include "host/core/brdf.h"

namespace prt {

// Share of cosine-weighted directions in the mixture pdf of Phong and Ward. Chosen, not tuned:
// 0.2 keeps the worst-case lobe weight within 1.25x of pure lobe sampling (1 / (1 - c)) while
// giving broad lobes' tails and low exponents a cosine floor.
inline constexpr double kCosineMixture = 0.2;

// Any unit vector orthogonal to the unit vector n.
Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& n);

double cosine_pdf(const Eigen::Vector3d& s);
Eigen::Vector3d sample_cosine(double u1, double u2);  // u1, u2 uniform in [0, 1)

double phong_pdf(double exponent, const Eigen::Vector3d& v, const Eigen::Vector3d& s);
Eigen::Vector3d sample_phong(double exponent, const Eigen::Vector3d& v, double u1, double u2);

double ward_pdf(double ax, double ay, const Eigen::Vector3d& v, const Eigen::Vector3d& s);
Eigen::Vector3d sample_ward(double ax, double ay, const Eigen::Vector3d& v, double u1, double u2);

// The material's lobe alone (p_lobe above; the cosine density for Lambert), 0 at or below
// the horizon.
double lobe_pdf(const Material& m, const Eigen::Vector3d& v, const Eigen::Vector3d& s);
Eigen::Vector3d sample_lobe(const Material& m, const Eigen::Vector3d& v, double u1, double u2);

// The mixture p_brdf, 0 at or below the horizon.
double brdf_pdf(const Material& m, const Eigen::Vector3d& v, const Eigen::Vector3d& s);

// One direction of the mixture for three uniforms in [0, 1) (u0 picks the strategy), its
// weight f(v, s) s_z / p_brdf(s) with unit albedo and its density; weight 0 where s is at or
// below the horizon or outside the lobe.
struct BrdfSample {
  Eigen::Vector3d s;
  double weight;
  double pdf;
};
BrdfSample sample_brdf(const Material& m, const Eigen::Vector3d& v, double u0, double u1,
                       double u2);

}  // namespace prt
