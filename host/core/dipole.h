// The dipole diffusion approximation of subsurface scattering (Jensen, Marschner, Levoy and
// Hanrahan 2001, "A Practical Model for Subsurface Light Transport"), per colour channel, and
// the measured media of that paper's table (docs/subsurface.md). Pure math, double precision.
//
// Conventions, per channel: sigma_s' the reduced scattering and sigma_a the absorption
// coefficient (inverse length), eta the relative index of refraction of the medium.
//   sigma_t' = sigma_s' + sigma_a,  alpha' = sigma_s' / sigma_t',  sigma_tr = sqrt(3 sigma_a sigma_t')
//   F_dr = -1.440 / eta^2 + 0.710 / eta + 0.668 + 0.0636 eta   (diffuse Fresnel reflectance)
//   A = (1 + F_dr) / (1 - F_dr),  z_r = 1 / sigma_t',  z_v = z_r (1 + 4 A / 3)
//   R_d(r) = alpha' / (4 pi) [ z_r (sigma_tr d_r + 1) e^(-sigma_tr d_r) / d_r^3
//                              + z_v (sigma_tr d_v + 1) e^(-sigma_tr d_v) / d_v^3 ],
//   d_r = sqrt(r^2 + z_r^2), d_v = sqrt(r^2 + z_v^2): the diffuse reflectance (exitance per unit
//   flux entering) at distance r from where the light entered.
// Its integrals over a disk are closed forms (d/dr of e^(-s d) / d is -(s d + 1) e^(-s d) r / d^3):
//   disk(R) = alpha' / 2 [ e^(-sigma_tr z_r) - z_r e^(-sigma_tr d_r(R)) / d_r(R) + (same, v) ],
//   total   = disk(inf) = alpha' / 2 (1 + e^(-4/3 A sqrt(3 (1 - alpha')))) e^(-sqrt(3 (1 - alpha'))).
// The Fresnel transmittances at entry and exit are taken as 1 (the light that enters is the
// irradiance, the light that leaves is diffuse): a flat half-space under uniform irradiance E
// then leaves exactly total x E, the Lambert surface of albedo `total`.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace prt {

// A homogeneous scattering medium, RGB. Valid: every coefficient finite and > 0, eta in
// (1, kMaxSubsurfaceEta].
struct Medium {
  Eigen::Vector3d sigma_s{1, 1, 1};  // reduced scattering sigma_s', inverse scene units
  Eigen::Vector3d sigma_a{1, 1, 1};  // absorption, inverse scene units
  double eta = 1.3;
};

// Media with eta above this are not skin, milk or stone (diamond is 2.42): a typo, refused.
inline constexpr double kMaxSubsurfaceEta = 3.0;

// One measured medium of Jensen et al. 2001 (their Figure 5 table): coefficients in mm^-1,
// eta 1.3 for all.
struct MediumPreset {
  const char* name;
  double sigma_s[3], sigma_a[3];
};
const std::vector<MediumPreset>& medium_presets();  // apple, chicken1, ... wholemilk, skin
// The preset named `name` in scene units: with `units_per_mm` scene units in one millimetre,
// sigma_scene = sigma_mm / units_per_mm, eta 1.3. Throws
// InputError::value("material", ...) listing the names for an unknown one,
// InputError::value("scale", ...) for units_per_mm not finite and > 0.
Medium preset_medium(const std::string& name, double units_per_mm);

// Throws InputError::value("material", ...) naming the coefficient and its value unless
// `medium` is valid (above).
void validate_medium(const Medium& medium);

// F_dr(eta) of the formula above (a fit, Egan and Hilgeman 1979, used by Jensen et al.).
double diffuse_fresnel_reflectance(double eta);
// Fresnel reflectance at normal incidence, ((eta - 1) / (eta + 1))^2.
double normal_fresnel_reflectance(double eta);

// The dipole of one channel. Every length is in the medium's units.
struct Dipole {
  double alpha = 0;     // alpha'
  double sigma_tr = 0;  // effective transport coefficient
  double z_r = 0, z_v = 0;
  double profile(double r) const;  // R_d(r), r >= 0
  double disk(double R) const;     // integral of R_d over the disk of radius R around 0
  double tail(double R) const;     // total() - disk(R), computed without cancellation
  double total() const;            // the closed form above
  // Smallest R with disk(R) >= fraction x total() (bisection to 1e-12 relative), fraction in
  // (0, 1); 0 when total() is 0.
  double radius_holding(double fraction) const;
};

// Channel c of `medium` (validated by the caller).
Dipole make_dipole(const Medium& medium, int channel);
// The three totals: the Lambert albedo the medium looks like from far away.
Eigen::Vector3d total_diffuse_reflectance(const Medium& medium);

}  // namespace prt
