#include "host/core/dipole.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

#include "host/core/brdf.h"
#include "host/core/error.h"

namespace prt {
namespace {

// Relative accuracy of the numerical integrals below (composite Simpson on a log-spaced radius
// grid of 20000 panels from 1e-6 z_r to 200 / sigma_tr): far below the 1e-6 asserted.
constexpr double kIntegralTol = 1e-6;

// A medium of single-scattering albedo alpha' with sigma_t' = 1, eta 1.3.
Medium medium_with_albedo(double alpha) {
  Medium m;
  m.sigma_s.setConstant(alpha);
  m.sigma_a.setConstant(1 - alpha);
  m.eta = 1.3;
  return m;
}

// Integral of 2 pi r R_d(r) over [0, R], numerically (Simpson in u = log r, plus the tiny disk
// below the grid's first radius at the profile's value there).
double integrate_profile(const Dipole& d, double R) {
  const double r0 = 1e-6 * d.z_r;
  const int n = 20000;
  const double u0 = std::log(r0), u1 = std::log(R), h = (u1 - u0) / n;
  double sum = 0;
  for (int i = 0; i <= n; ++i) {
    const double r = std::exp(u0 + i * h);
    const double f = 2 * std::numbers::pi * r * r * d.profile(r);  // dr = r du
    sum += (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2)) * f;
  }
  return sum * h / 3 + std::numbers::pi * r0 * r0 * d.profile(0);
}

TEST(Dipole, TotalDiffuseReflectanceMatchesClosedFormAndProfileIntegral) {
  for (double alpha : {0.1, 0.3, 0.6, 0.9, 0.99, 0.999, 0.99999}) {
    const Dipole d = make_dipole(medium_with_albedo(alpha), 0);
    // Jensen et al. 2001, eq. (the total diffuse reflectance), written out independently.
    const double fdr = -1.440 / (1.3 * 1.3) + 0.710 / 1.3 + 0.668 + 0.0636 * 1.3;
    const double A = (1 + fdr) / (1 - fdr);
    const double s = std::sqrt(3 * (1 - alpha));
    const double closed = alpha / 2 * (1 + std::exp(-4.0 / 3.0 * A * s)) * std::exp(-s);
    EXPECT_NEAR(d.total(), closed, 1e-14) << "alpha' " << alpha;
    const double R = 200 / d.sigma_tr;
    EXPECT_NEAR(integrate_profile(d, R), d.total(), kIntegralTol * d.total()) << "alpha' " << alpha;
    EXPECT_LE(d.total(), 1.0);
  }
}

TEST(Dipole, DiskAndTailAreTheProfileIntegral) {
  const Dipole d = make_dipole(medium_with_albedo(0.95), 0);
  for (double R : {0.01, 0.1, 1.0, 3.0, 10.0}) {
    EXPECT_NEAR(d.disk(R), integrate_profile(d, R), kIntegralTol * d.total()) << "R " << R;
    EXPECT_NEAR(d.disk(R) + d.tail(R), d.total(), 1e-15) << "R " << R;
  }
  EXPECT_EQ(d.disk(0), 0.0);
  EXPECT_NEAR(d.tail(0), d.total(), 1e-15);
}

TEST(Dipole, RadiusHoldingBracketsTheFraction) {
  const Dipole d = make_dipole(medium_with_albedo(0.9), 0);
  for (double f : {0.5, 0.9, 0.99, 0.9999}) {
    const double R = d.radius_holding(f);
    EXPECT_NEAR(d.disk(R) / d.total(), f, 1e-9) << f;
  }
  EXPECT_LT(d.radius_holding(0.5), d.radius_holding(0.99));
}

TEST(Dipole, NoScatteringGivesNoLight) {
  Medium m;
  m.sigma_s.setConstant(1e-12);
  m.sigma_a.setConstant(1.0);
  for (int c = 0; c < 3; ++c) EXPECT_LT(make_dipole(m, c).total(), 1e-12);
}

TEST(Dipole, PresetsAreScaledToSceneUnits) {
  // Scene in centimetres: 0.1 scene units per mm, so the coefficients per unit are 10x the mm^-1.
  const Medium cm = preset_medium("marble", 0.1);
  EXPECT_DOUBLE_EQ(cm.sigma_s[0], 21.9);
  EXPECT_DOUBLE_EQ(cm.sigma_a[2], 0.071);
  EXPECT_EQ(cm.eta, 1.3);
  // The total reflectance is scale free; the profile's radius scales with the units.
  const Medium mm = preset_medium("marble", 1.0);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(make_dipole(cm, c).total(), make_dipole(mm, c).total(), 1e-12);
    EXPECT_NEAR(make_dipole(cm, c).radius_holding(0.5) * 10, make_dipole(mm, c).radius_holding(0.5),
                1e-9);
  }
  for (const char* name : {"skin", "marble", "skimmilk", "wholemilk", "ketchup", "apple"}) {
    const Eigen::Vector3d rd = total_diffuse_reflectance(preset_medium(name, 1.0));
    for (int c = 0; c < 3; ++c) {
      EXPECT_GT(rd[c], 0.0) << name;
      EXPECT_LT(rd[c], 1.0) << name;
    }
  }
  // Ketchup is red: far more red than blue leaves it.
  const Eigen::Vector3d k = total_diffuse_reflectance(preset_medium("ketchup", 1.0));
  EXPECT_GT(k[0], 5 * k[2]);
}

void expect_value_error(const std::function<void()>& f, const std::string& name,
                        const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error, expected one naming " << name;
  } catch (const InputError& e) {
    EXPECT_TRUE(e.is_value());
    EXPECT_EQ(e.subject(), name) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Dipole, BadMediaAreRefusedWithTheValue) {
  const Eigen::Vector3f one(1, 1, 1);
  expect_value_error([&] { parse_material("subsurface:-1,0.1,1.3", one); }, "material", "-1");
  expect_value_error([&] { parse_material("subsurface:1,0,1.3", one); }, "material", "sigma_a");
  expect_value_error([&] { parse_material("subsurface:1,nan,1.3", one); }, "material", "nan");
  expect_value_error([&] { parse_material("subsurface:1,inf,1.3", one); }, "material", "inf");
  expect_value_error([&] { parse_material("subsurface:1,0.1,1", one); }, "material", "eta");
  expect_value_error([&] { parse_material("subsurface:1,0.1,3.5", one); }, "material", "3.5");
  expect_value_error([&] { parse_material("subsurface:1,0.1", one); }, "material", "2 numbers");
  expect_value_error([&] { parse_material("subsurface:jade", one); }, "material", "jade");
  expect_value_error([&] { parse_material("subsurface:marble", one, 0.0); }, "scale", "0");
  expect_value_error([&] { parse_material("subsurface:marble", one, -2.0); }, "scale", "-2");
  expect_value_error([&] { parse_material("subsurface:1,0.1,1.3", one, 2.0); }, "scale",
                     "preset");
  expect_value_error([&] { parse_material("subsurface:marble", Eigen::Vector3f(0.5f, 0.5f, 0.5f)); },
                     "albedo", "subsurface");
  expect_value_error([&] { parse_material("subsurface:marble+lambert", one); }, "material",
                     "layer");
  expect_value_error([&] { parse_material("subsurface:1e300,1e300,1.3", one); }, "material",
                     "overflow");
}

TEST(Dipole, MaterialSpecsRoundTrip) {
  const Eigen::Vector3f one(1, 1, 1);
  for (const char* spec : {"subsurface:skin", "subsurface:marble+phong:32",
                           "subsurface:2,0.01,1.4", "subsurface:1,2,3,0.1,0.2,0.3,1.5+ward:0.2",
                           "subsurface:ketchup+ward:0.1,0.3"}) {
    const bool preset = std::isalpha(static_cast<unsigned char>(spec[11])) != 0;
    const Material m = parse_material(spec, one, preset ? 0.5 : 1.0);
    ASSERT_TRUE(m.medium.has_value()) << spec;
    const Material back = parse_material(to_string(m), m.albedo);
    ASSERT_TRUE(back.medium.has_value());
    EXPECT_EQ(back.medium->sigma_s, m.medium->sigma_s) << spec;
    EXPECT_EQ(back.medium->sigma_a, m.medium->sigma_a) << spec;
    EXPECT_EQ(back.medium->eta, m.medium->eta) << spec;
    EXPECT_EQ(back.kind, m.kind) << spec;
    EXPECT_EQ(back.exponent, m.exponent) << spec;
    EXPECT_EQ(back.alpha_x, m.alpha_x) << spec;
    EXPECT_EQ(back.alpha_y, m.alpha_y) << spec;
    EXPECT_EQ(to_string(back), to_string(m));
    EXPECT_EQ(m.albedo, total_diffuse_reflectance(*m.medium).cast<float>());
  }
  // Explicit coefficients (here with scale 1, the only one they accept) are read as they are.
  const Material g = parse_material("subsurface:2,0.01,1.4", one);
  EXPECT_EQ(g.medium->sigma_s, Eigen::Vector3d(2, 2, 2));
  EXPECT_EQ(g.kind, Material::Kind::Lambert);
  EXPECT_EQ(parse_material("subsurface:skin+phong:32", one).kind, Material::Kind::Phong);
}

TEST(Dipole, FresnelFits) {
  EXPECT_NEAR(normal_fresnel_reflectance(1.5), 0.04, 1e-15);
  // F_dr at eta 1.3 is about 0.445 (the fit of Jensen et al.).
  EXPECT_NEAR(diffuse_fresnel_reflectance(1.3), 0.4448, 1e-3);
}

}  // namespace
}  // namespace prt
