// Tests of host/core/brdf.h: material parsing, the BRDFs (reciprocity, energy, orientation), the
// four hemispherical projections (identities, the least-squares floor), the BRDF operator B
// against independent brute-force integration and closed forms, the full local operator on
// the unshadowed key property b = A l, extreme lobes, convergence and cost. The tables that
// docs/brdf.md quotes are printed here.
#include "host/core/brdf.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

Material mat(const std::string& spec) { return parse_material(spec, Eigen::Vector3f(1, 1, 1)); }

Eigen::Vector3d direction(double theta, double phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

double cpu_ms(std::clock_t since) {
  return 1000.0 * static_cast<double>(std::clock() - since) / CLOCKS_PER_SEC;
}

// A plain product rule over the upper hemisphere, independent of the operator's lobe-adapted
// rules: Gauss-Legendre in z on `panels` equal panels of [0, 1] (`per_panel` nodes each) times
// `n_phi` uniform azimuths offset by a fraction of a step (off the symmetry planes).
struct HemiRule {
  std::vector<Eigen::Vector3d> d;
  std::vector<double> w;
};
HemiRule hemi_rule(int panels, int per_panel, int n_phi, double z_lo = 0.0) {
  HemiRule r;
  for (int p = 0; p < panels; ++p) {
    const double a = z_lo + (1.0 - z_lo) * p / panels, b = z_lo + (1.0 - z_lo) * (p + 1) / panels;
    const Rule1D g = gauss_legendre(per_panel, a, b);
    for (std::size_t i = 0; i < g.nodes.size(); ++i) {
      const double z = g.nodes[i], rxy = std::sqrt((1.0 - z) * (1.0 + z));
      for (int k = 0; k < n_phi; ++k) {
        const double phi = 2.0 * kPi * (k + 0.37) / n_phi;
        Eigen::Vector3d d(rxy * std::cos(phi), rxy * std::sin(phi), z);
        r.d.push_back(d.normalized());
        r.w.push_back(g.weights[i] * 2.0 * kPi / n_phi);
      }
    }
  }
  return r;
}

// A smooth light of `order` with decaying bands and a positive mean, from a seed.
Eigen::VectorXd smooth_light(int order, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd l(sh::num_coeffs(order));
  for (int i = 0; i < l.size(); ++i) {
    const int band = sh::band_of(i);
    l(i) = normal(rng) / (1.0 + band * band);
  }
  l(0) = std::abs(l(0)) + 2.0;
  return l;
}

Eigen::VectorXd sh_at(int order, const Eigen::Vector3d& d) {
  Eigen::VectorXd y(sh::num_coeffs(order));
  sh::evaluate(order, d, y.data());
  return y;
}

// ---- Parsing --------------------------------------------------------------------------------

TEST(MaterialParse, AcceptsTheFourFormsAndRoundTrips) {
  const Eigen::Vector3f albedo(0.2f, 0.5f, 0.9f);
  Material m = parse_material("lambert", albedo);
  EXPECT_EQ(m.kind, Material::Kind::Lambert);
  EXPECT_EQ(m.albedo, albedo);
  m = parse_material("phong:16", albedo);
  EXPECT_EQ(m.kind, Material::Kind::Phong);
  EXPECT_EQ(m.exponent, 16.0);
  m = parse_material("ward:0.3", albedo);
  EXPECT_EQ(m.kind, Material::Kind::Ward);
  EXPECT_EQ(m.alpha_x, 0.3);
  EXPECT_EQ(m.alpha_y, 0.3);
  m = parse_material("ward:0.2,0.5", albedo);
  EXPECT_EQ(m.alpha_x, 0.2);  // the first value is along the tangent +x
  EXPECT_EQ(m.alpha_y, 0.5);
  for (const char* spec : {"lambert", "phong:16", "phong:0.5", "phong:1e+06", "ward:0.3",
                           "ward:0.2,0.5", "ward:0.001", "ward:1"}) {
    EXPECT_EQ(to_string(mat(spec)), spec);
  }
  // Exact round trip of doubles that have no short decimal form.
  Material w;
  w.kind = Material::Kind::Ward;
  w.alpha_x = 0.1 + 0.2;
  w.alpha_y = 1.0 / 3.0;
  const Material back = mat(to_string(w));
  EXPECT_EQ(back.alpha_x, w.alpha_x);
  EXPECT_EQ(back.alpha_y, w.alpha_y);
  Material p;
  p.kind = Material::Kind::Phong;
  p.exponent = std::nextafter(100.0, 200.0);
  EXPECT_EQ(mat(to_string(p)).exponent, p.exponent);
}

TEST(MaterialParse, RejectsBadSpecsNamingTheValueAndTheForms) {
  struct Case {
    const char* spec;
    const char* says;  // a fragment of the problem text
  };
  const Case cases[] = {
      {"", "empty"},
      {"foo", "unknown material 'foo'"},
      {"Lambert", "unknown material"},
      {" phong:4", "unknown material"},
      {"lambert:1", "takes no parameter"},
      {"phong", "missing phong EXPONENT"},
      {"phong:", "missing phong EXPONENT"},
      {"phong:abc", "not a finite number"},
      {"phong:4x", "not a finite number"},
      {"phong:inf", "not a finite number"},
      {"phong:nan", "not a finite number"},
      {"phong:1e999", "not a finite number"},
      {"phong:-1", "must be > 0"},
      {"phong:0", "must be > 0"},
      {"phong:1e7", "must be in [0, 1e+06]"},
      {"phong:1,2", "one parameter"},
      {"ward", "missing ward ALPHA"},
      {"ward:", "missing ward ALPHA"},
      {"ward:0", "must be > 0"},
      {"ward:-0.1", "must be > 0"},
      {"ward:2", "must be in [0.001, 1]"},
      {"ward:0.0001", "must be in [0.001, 1]"},
      {"ward:0.1,", "missing ward ALPHA_Y"},
      {"ward:,0.1", "missing ward ALPHA_X"},
      {"ward:0.1,x", "ALPHA_Y 'x' is not a finite number"},
      {"ward:0.1,0.2,0.3", "one or two parameters"},
  };
  for (const Case& c : cases) {
    try {
      (void)mat(c.spec);
      ADD_FAILURE() << "'" << c.spec << "' was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "material") << c.spec;
      const std::string problem = e.problem();
      EXPECT_NE(problem.find(c.says), std::string::npos) << c.spec << ": " << problem;
      EXPECT_NE(problem.find("'" + std::string(c.spec) + "'"), std::string::npos) << problem;
      EXPECT_NE(problem.find("phong:EXPONENT"), std::string::npos) << problem;
      EXPECT_NE(problem.find("ward:ALPHA_X,ALPHA_Y"), std::string::npos) << problem;
    }
  }
}

TEST(MaterialParse, RejectsAlbedoOutsideTheUnitInterval) {
  for (const Eigen::Vector3f& a :
       {Eigen::Vector3f(1.5f, 0.5f, 0.5f), Eigen::Vector3f(0.5f, -0.1f, 0.5f),
        Eigen::Vector3f(0.5f, 0.5f, std::nanf(""))}) {
    try {
      (void)parse_material("lambert", a);
      ADD_FAILURE() << "albedo accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "albedo");
    }
  }
  EXPECT_NO_THROW((void)parse_material("lambert", Eigen::Vector3f(0, 1, 0.5f)));
}

TEST(ProjectionParse, NamesRoundTripAndUnknownNamesAreRejected) {
  for (Projection p :
       {Projection::LeastSquares, Projection::Plain, Projection::Odd, Projection::Even}) {
    EXPECT_EQ(parse_projection(to_string(p)), p);
  }
  EXPECT_STREQ(to_string(Projection::LeastSquares), "ls");
  for (const char* bad : {"", "LS", "least-squares", "oddd"}) {
    try {
      (void)parse_projection(bad);
      ADD_FAILURE() << bad;
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "projection");
      EXPECT_NE(e.problem().find("ls, plain, odd, even"), std::string::npos);
    }
  }
}

// ---- The BRDFs ------------------------------------------------------------------------------

// Closed-form values straight from the definitions in the header.
TEST(Brdf, ValuesFromTheDefinitions) {
  const Eigen::Vector3d z(0, 0, 1);
  EXPECT_DOUBLE_EQ(brdf(mat("lambert"), direction(0.3, 1.0), direction(1.2, -2.0)), 1.0 / kPi);
  // Phong at the mirror direction: (n + 2) / (2 pi); at r . s = cos(0.5): times cos(0.5)^n.
  const Eigen::Vector3d v = direction(0.6, 0.4);
  const Eigen::Vector3d r(-v.x(), -v.y(), v.z());
  EXPECT_NEAR(brdf(mat("phong:16"), v, r), 18.0 / (2.0 * kPi), 1e-13);
  EXPECT_NEAR(brdf(mat("phong:16"), z, direction(0.5, 2.0)),
              18.0 / (2.0 * kPi) * std::pow(std::cos(0.5), 16.0), 1e-13);
  EXPECT_EQ(brdf(mat("phong:16"), direction(0.2, 0.0), direction(1.5, 0.0)), 0.0);  // r.s < 0
  // Ward at v = s = +z: h = (0, 0, 2), f = 4 / (pi a_x a_y 16), which is also Ward 1992's
  // 1 / (4 pi a_x a_y sqrt(v_z s_z)) there.
  EXPECT_NEAR(brdf(mat("ward:0.2,0.5"), z, z), 1.0 / (4.0 * kPi * 0.2 * 0.5), 1e-13);
  // Below the horizon, either side: 0.
  for (const char* spec : {"lambert", "phong:4", "ward:0.3"}) {
    EXPECT_EQ(brdf(mat(spec), direction(1.8, 0.0), z), 0.0);
    EXPECT_EQ(brdf(mat(spec), z, direction(1.8, 0.0)), 0.0);
    EXPECT_EQ(brdf(mat(spec), Eigen::Vector3d(1, 0, 0), z), 0.0);  // on the horizon
  }
  EXPECT_THROW((void)brdf(mat("lambert"), Eigen::Vector3d(0, 0, 2), z), std::invalid_argument);
  Material bad;
  bad.kind = Material::Kind::Ward;  // alpha 0
  EXPECT_THROW((void)brdf(bad, z, z), std::invalid_argument);
  bad.kind = Material::Kind::Phong;
  bad.exponent = -1;
  EXPECT_THROW((void)brdf(bad, z, z), std::invalid_argument);
}

TEST(Brdf, IsReciprocal) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (const char* spec : {"lambert", "phong:1", "phong:16", "phong:1000", "ward:0.3",
                           "ward:0.2,0.5", "ward:0.5,0.05"}) {
    const Material m = mat(spec);
    double worst = 0.0;
    for (int k = 0; k < 2000; ++k) {
      const Eigen::Vector3d v = direction(std::acos(u(rng)), 2.0 * kPi * u(rng));
      const Eigen::Vector3d s = direction(std::acos(u(rng)), 2.0 * kPi * u(rng));
      const double a = brdf(m, v, s), b = brdf(m, s, v);
      worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(a)));
    }
    // Both evaluate the same symmetric expression in a different operand order: rounding only.
    EXPECT_LE(worst, 1e-13) << spec;
  }
}

// alpha_x is along +x: at normal view, a light tilted by t towards +x has the half vector
// tilted by t/2, slope tan(t/2), so f(x-tilt) / f(y-tilt) = exp(tan^2(t/2) (1/a_y^2 - 1/a_x^2)).
TEST(Brdf, WardAlphaXStretchesTheHighlightAlongTheTangent) {
  const Material m = mat("ward:0.4,0.1");
  const Eigen::Vector3d z(0, 0, 1);
  const double t = 0.3, p = std::tan(t / 2);
  const double fx = brdf(m, z, direction(t, 0.0)), fy = brdf(m, z, direction(t, 0.5 * kPi));
  EXPECT_GT(fx, fy);
  EXPECT_NEAR(fx / fy, std::exp(p * p * (1.0 / 0.01 - 1.0 / 0.16)), 1e-9 * fx / fy);
}

// Energy: the albedo integral over H of f(v, s) s_z ds = sqrt(4 pi) g_0(v) is at most 1 for
// every view, and exactly 1 for Phong at normal incidence. The row is cross-checked against a
// plain product rule at a few views so the bound is not a property of one quadrature.
TEST(Brdf, AlbedoIsAtMostOneAndPhongIsNormalisedAtNormalIncidence) {
  // The row's quadrature error on g_0 is below 1e-7 (BrdfOperator.* convergence). The plain
  // product rule below resolves lobes of alpha >= 0.1 (n <= 100) to 2e-7 (measured against
  // 4x its azimuths); sharper ones need far more azimuths near grazing (1e-3 off at 720).
  constexpr double kRowTolerance = 1e-7;
  constexpr double kBruteTolerance = 1e-6;
  const double thetas[] = {0, 20, 40, 60, 70, 80, 85, 88, 89.5, 89.95};
  std::printf("  albedo at theta_v (deg):");
  for (double t : thetas) std::printf(" %7g", t);
  std::printf("\n");
  const HemiRule rule = hemi_rule(24, 12, 2048);
  for (const char* spec :
       {"phong:1", "phong:4", "phong:16", "phong:100", "phong:1000", "ward:0.05", "ward:0.1",
        "ward:0.3", "ward:0.5", "ward:1", "ward:0.2,0.5", "ward:0.5,0.1", "ward:0.05,0.3"}) {
    const Material m = mat(spec);
    std::printf("  %-14s", spec);
    double worst = 0.0;
    for (double t : thetas) {
      double shown = 0.0;
      for (double phi : {0.0, 0.7, 1.6}) {
        const Eigen::Vector3d v = direction(t * kPi / 180.0, phi);
        const double albedo = std::sqrt(4.0 * kPi) * brdf_light_row(m, v, 1)(0);
        worst = std::max(worst, albedo);
        if (phi == 0.7) shown = albedo;
      }
      std::printf(" %7.5f", shown);
    }
    std::printf("\n");
    EXPECT_LE(worst, 1.0 + kRowTolerance) << spec;
    if (m.kind == Material::Kind::Phong) {
      EXPECT_NEAR(std::sqrt(4.0 * kPi) * brdf_light_row(m, {0, 0, 1}, 1)(0), 1.0, kRowTolerance)
          << spec;
    }
    for (double t : {0.0, 60.0, 85.0}) {
      const bool sharp =
          m.kind == Material::Kind::Phong ? m.exponent > 100 : std::min(m.alpha_x, m.alpha_y) < 0.1;
      if (sharp) continue;  // beyond the plain rule's resolution
      const Eigen::Vector3d v = direction(t * kPi / 180.0, 0.7);
      double brute = 0.0;
      for (std::size_t k = 0; k < rule.d.size(); ++k) {
        brute += rule.w[k] * brdf(m, v, rule.d[k]) * rule.d[k].z();
      }
      EXPECT_NEAR(std::sqrt(4.0 * kPi) * brdf_light_row(m, v, 1)(0), brute, kBruteTolerance)
          << spec << " theta " << t;
    }
  }
}

// Why not Ward 1992's own prefactor 1 / (4 pi a_x a_y sqrt(v_z s_z)): its albedo is about
// cos theta_v for a sharp lobe, then passes 1 very near grazing (it diverges like v_z^(-1/2)),
// which the bounded-albedo form avoids (its albedo stays near 1, like a mirror's).
TEST(Brdf, Ward1992PrefactorWouldExceedUnitAlbedoAtGrazingViews) {
  const double a = 0.5;
  const auto ward1992 = [a](const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
    const Eigen::Vector3d h = v + s;
    const double e = (h.x() * h.x() + h.y() * h.y()) / (a * a * h.z() * h.z());
    return std::exp(-e) / (4.0 * kPi * a * a * std::sqrt(v.z() * s.z()));
  };
  const HemiRule rule = hemi_rule(64, 12, 1024);
  const Material bounded = mat("ward:0.5");
  for (double theta : {60.0, 89.9}) {
    const Eigen::Vector3d v = direction(theta * kPi / 180.0, 0.0);
    double albedo_1992 = 0.0, albedo_bounded = 0.0;
    for (std::size_t k = 0; k < rule.d.size(); ++k) {
      albedo_1992 += rule.w[k] * ward1992(v, rule.d[k]) * rule.d[k].z();
      albedo_bounded += rule.w[k] * brdf(bounded, v, rule.d[k]) * rule.d[k].z();
    }
    std::printf("  albedo at %g deg, alpha 0.5: Ward 1992 %.4f, bounded-albedo %.4f\n", theta,
                albedo_1992, albedo_bounded);
    // 1.48 and 0.99 at 89.9 degrees (0.35 and 0.71 at 60): far from the bound either way.
    if (theta > 89.0) {
      EXPECT_GT(albedo_1992, 1.2);
    }
    EXPECT_LT(albedo_bounded, 1.0);
  }
}

// ---- Projections ----------------------------------------------------------------------------

TEST(ProjectionOperator, PlainIsIdentityAndOddEvenAreComplementaryDiagonals) {
  for (int order : {1, 3, 6}) {
    const int n = sh::num_coeffs(order);
    EXPECT_EQ(projection_operator(Projection::Plain, order), Eigen::MatrixXd::Identity(n, n));
    const Eigen::MatrixXd odd = projection_operator(Projection::Odd, order);
    const Eigen::MatrixXd even = projection_operator(Projection::Even, order);
    EXPECT_EQ(odd + even, 2.0 * Eigen::MatrixXd::Identity(n, n));
    EXPECT_EQ(odd.diagonal().asDiagonal().toDenseMatrix(), odd);  // diagonal
  }
  const Eigen::MatrixXd odd = projection_operator(Projection::Odd, 3);
  EXPECT_EQ(odd(sh::index(0, 0), sh::index(0, 0)), 0.0);    // l + |m| = 0
  EXPECT_EQ(odd(sh::index(1, 0), sh::index(1, 0)), 2.0);    // 1
  EXPECT_EQ(odd(sh::index(1, -1), sh::index(1, -1)), 0.0);  // 2
  EXPECT_EQ(odd(sh::index(2, 1), sh::index(2, 1)), 2.0);    // 3
  EXPECT_THROW((void)projection_operator(Projection::Plain, 0), std::invalid_argument);
  EXPECT_THROW((void)projection_operator(Projection::LeastSquares, sh::kMaxOrder + 1),
               std::invalid_argument);
  EXPECT_THROW((void)projection_operator(Projection::LeastSquares, 3, -1e-3),
               std::invalid_argument);
}

// The identity behind Odd / Even, checked numerically: the full-sphere SH coefficients of the
// odd (even) extension of a hemisphere function, integrated over both halves independently,
// equal 2 b_j on l + |m| odd (even) and 0 elsewhere, b the plain hemisphere projection.
TEST(ProjectionOperator, OddAndEvenAreTheSphereCoefficientsOfTheReflectedFunction) {
  constexpr int kOrder = 6;
  const int n = sh::num_coeffs(kOrder);
  const auto f = [](const Eigen::Vector3d& s) {
    return std::exp(0.7 * s.x() - 0.4 * s.y() + 0.9 * s.z()) + s.z() * s.z();
  };
  const HemiRule upper = hemi_rule(4, 16, 64);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n), c_odd = b, c_even = b;
  for (std::size_t k = 0; k < upper.d.size(); ++k) {
    const Eigen::Vector3d s = upper.d[k];
    const Eigen::Vector3d s_low(s.x(), s.y(), -s.z());
    const Eigen::VectorXd y = sh_at(kOrder, s), y_low = sh_at(kOrder, s_low);
    b += upper.w[k] * f(s) * y;
    c_odd += upper.w[k] * f(s) * (y - y_low);   // the lower half carries -f(x, y, |z|)
    c_even += upper.w[k] * f(s) * (y + y_low);  // and +f(x, y, |z|)
  }
  // Sums of ~2e4 terms of size <= e^2: rounding only.
  constexpr double kTolerance = 1e-12;
  const double e_odd =
      (projection_operator(Projection::Odd, kOrder) * b - c_odd).cwiseAbs().maxCoeff();
  const double e_even =
      (projection_operator(Projection::Even, kOrder) * b - c_even).cwiseAbs().maxCoeff();
  std::printf("  reflection identity, order 6: odd %.1e, even %.1e\n", e_odd, e_even);
  EXPECT_LE(e_odd, kTolerance);
  EXPECT_LE(e_even, kTolerance);
}

// On the functions the reflections represent exactly (y_j restricted to H, with l + |m| of the
// right parity), odd / even recover y_j from its plain projection A e_j.
TEST(ProjectionOperator, OddAndEvenReproduceTheirParityClass) {
  constexpr int kOrder = 7;
  const Eigen::MatrixXd A = sh::hemisphere_gram(kOrder);
  const Eigen::MatrixXd odd = projection_operator(Projection::Odd, kOrder);
  const Eigen::MatrixXd even = projection_operator(Projection::Even, kOrder);
  for (int l = 0; l < kOrder; ++l) {
    for (int m = -l; m <= l; ++m) {
      const int j = sh::index(l, m);
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(A.rows(), j);
      const Eigen::MatrixXd& P = (l + std::abs(m)) % 2 == 1 ? odd : even;
      EXPECT_LE((P * A * e - e).cwiseAbs().maxCoeff(), 1e-14) << "l " << l << " m " << m;
    }
  }
}

// P_ls A = I where the floor does not act (order <= 5, smallest eigenvalue 6.6e-6 > 1e-6).
TEST(ProjectionOperator, LeastSquaresInvertsTheGramMatrixUpToOrderFive) {
  for (int order = 1; order <= 5; ++order) {
    const Eigen::MatrixXd A = sh::hemisphere_gram(order);
    const Eigen::MatrixXd P = projection_operator(Projection::LeastSquares, order);
    // Rounding times the condition number (<= 1.5e5) times ~eps: measured 4.0e-11 at order 5.
    EXPECT_LE((P * A - Eigen::MatrixXd::Identity(A.rows(), A.cols())).cwiseAbs().maxCoeff(), 1e-9)
        << "order " << order;
    EXPECT_LE((P - P.transpose()).cwiseAbs().maxCoeff(), 1e-9);
  }
}

// Above order 5 the floor acts exactly as documented: P A = V diag(min(1, lambda / floor)) V^T,
// |P| <= 1 / floor; the plain inverse at order 10 has norm ~3e12 (why the floor exists).
TEST(ProjectionOperator, LeastSquaresFloorDampsOnlyTheEigenvaluesBelowIt) {
  for (int order = 6; order <= 10; ++order) {
    const Eigen::MatrixXd A = sh::hemisphere_gram(order);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(A);
    const Eigen::MatrixXd P = projection_operator(Projection::LeastSquares, order);
    int floored = 0;
    for (int k = 0; k < A.rows(); ++k) {
      const Eigen::VectorXd u = eig.eigenvectors().col(k);
      const double lambda = eig.eigenvalues()(k);
      const double expected = std::min(1.0, lambda / kGramEigenFloor);
      floored += lambda < kGramEigenFloor;
      // |P| <= 1e6 times the rounding of A and of the products (~1e-16 each, summed over
      // order^2 terms): measured up to 7.6e-10 (order 10).
      EXPECT_LE((P * A * u - expected * u).norm(), 5e-9) << "order " << order << " k " << k;
    }
    const double norm = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(P, Eigen::EigenvaluesOnly)
                            .eigenvalues()
                            .maxCoeff();
    EXPECT_LE(norm, (1.0 + 1e-9) / kGramEigenFloor);
    EXPECT_GT(floored, 0) << "order " << order;
  }
  const Eigen::MatrixXd raw = projection_operator(Projection::LeastSquares, 10, 0.0);
  EXPECT_GT(raw.cwiseAbs().maxCoeff(), 1e11);
}

// ---- The BRDF operator ----------------------------------------------------------------------

TEST(BrdfOperator, RejectsBadArguments) {
  const Material m = mat("phong:8");
  EXPECT_THROW((void)brdf_operator(m, 0, 3), std::invalid_argument);
  EXPECT_THROW((void)brdf_operator(m, 3, kMaxOperatorOrder + 1), std::invalid_argument);
  EXPECT_THROW((void)brdf_operator(m, 3, 3, 0), std::invalid_argument);
  EXPECT_THROW((void)brdf_operator(m, 3, 3, kMaxRefinement + 1), std::invalid_argument);
  Material bad = m;
  bad.exponent = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW((void)brdf_operator(bad, 3, 3), std::invalid_argument);
  bad = mat("ward:0.3");
  bad.alpha_y = 0.0;
  EXPECT_THROW((void)local_operator(bad, 3, 3, Projection::LeastSquares), std::invalid_argument);
  EXPECT_THROW((void)brdf_light_row(m, {0, 0, 1.1}, 3), std::invalid_argument);
  // Views at or below the horizon reflect nothing.
  EXPECT_EQ(brdf_light_row(m, {1, 0, 0}, 3), Eigen::VectorXd::Zero(9));
  EXPECT_EQ(brdf_light_row(m, direction(2.0, 0.3), 3), Eigen::VectorXd::Zero(9));
}

// At normal incidence the Phong row is a zonal integral in closed form:
// g_l0 = (n + 2) / (2 pi) integral over H of y_l0 z^(n+1) = phong_lobe_zonal(n + 1)_l.
TEST(BrdfOperator, PhongRowAtNormalIncidenceMatchesTheZonalClosedForm) {
  for (double n : {1.0, 4.0, 16.0, 250.5, 1e4}) {
    Material m;
    m.kind = Material::Kind::Phong;
    m.exponent = n;
    const Eigen::VectorXd g = brdf_light_row(m, {0, 0, 1}, 8);
    const std::vector<double> zonal = sh::phong_lobe_zonal(8, n + 1.0);
    for (int l = 0; l < 8; ++l) {
      for (int mm = -l; mm <= l; ++mm) {
        const double expected = mm == 0 ? zonal[static_cast<std::size_t>(l)] : 0.0;
        EXPECT_NEAR(g(sh::index(l, mm)), expected, 1e-10) << "n " << n << " l " << l;
      }
    }
  }
}

// g_j(v) = integral over H of y_j(s) f(v, s) s_z ds by a plain product rule over the half
// vector h (polar angle delta from +z, azimuth phi), brdf() as the integrand: s = 2 (h.v) h - v,
// d(omega_s) = 4 (h.v) sin(delta) d(delta) d(phi), and s_z > 0 is the arc
// cos(phi - phi_v) > -cot(theta_v) cot(2 delta) (expand 2 (h.v) h_z > v_z): whole rings for
// delta <= pi/4 - theta_v / 2, none beyond pi/4 + theta_v / 2. Uniform Gauss-Legendre panels on
// both delta ranges, uniform azimuths on whole rings, Gauss-Legendre on arcs. It shares no code
// with the operator (which works in elliptical slope coordinates with clustered panels) and,
// unlike a product rule in s, resolves Ward's lobe for grazing views, whose apex sits on the
// horizon at the scale of v_z.
Eigen::VectorXd brute_row_half_vector(const Material& m, const Eigen::Vector3d& v, int order) {
  constexpr int kPanels = 8, kPerPanel = 8, kRing = 48;
  static const Rule1D unit_delta = gauss_legendre(kPerPanel, 0.0, 1.0);
  static const Rule1D unit_arc = gauss_legendre(kRing, 0.0, 1.0);
  const int n = sh::num_coeffs(order);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n), y(n);
  const double theta = std::acos(std::min(1.0, v.z())), phi_v = std::atan2(v.y(), v.x());
  const double d_full = 0.25 * kPi - 0.5 * theta, d_max = 0.25 * kPi + 0.5 * theta;
  const auto ring = [&](double delta, double w_delta) {
    const double x = theta > 0.0 ? -1.0 / (std::tan(theta) * std::tan(2.0 * delta)) : -2.0;
    const bool full = x <= -1.0;
    const double beta = full ? kPi : std::acos(std::min(1.0, x));
    for (int k = 0; k < kRing; ++k) {
      const double phi =
          full ? 2.0 * kPi * k / kRing
               : phi_v - beta + 2.0 * beta * unit_arc.nodes[static_cast<std::size_t>(k)];
      const double w_phi =
          full ? 2.0 * kPi / kRing : 2.0 * beta * unit_arc.weights[static_cast<std::size_t>(k)];
      const Eigen::Vector3d h = direction(delta, phi);
      const double hv = h.dot(v);
      const Eigen::Vector3d s = (2.0 * hv * h - v).normalized();
      if (!(s.z() > 0.0)) continue;
      sh::evaluate(order, s, y.data());
      g += (w_delta * w_phi * brdf(m, v, s) * s.z() * 4.0 * hv * std::sin(delta)) * y;
    }
  };
  for (const auto& [lo, hi] : {std::pair{0.0, d_full}, std::pair{d_full, d_max}}) {
    for (int p = 0; p < kPanels && hi > lo; ++p) {
      const double a = lo + (hi - lo) * p / kPanels, w = (hi - lo) / kPanels;
      for (std::size_t i = 0; i < unit_delta.nodes.size(); ++i) {
        ring(a + w * unit_delta.nodes[i], w * unit_delta.weights[i]);
      }
    }
  }
  return g;
}

// Test 2 of the brief: B against an independent brute-force double integral at low order: the
// plain product rule in v, and in s (Lambert, Phong) or over the half vector (Ward, see above),
// with brdf() itself as the integrand.
TEST(BrdfOperator, MatchesBruteForceDoubleIntegral) {
  constexpr int kOrder = 3;
  const int n = sh::num_coeffs(kOrder);
  const HemiRule vr = hemi_rule(8, 8, 32), sr = hemi_rule(16, 8, 96);
  std::vector<Eigen::VectorXd> ys;
  for (const auto& d : sr.d) ys.push_back(sh_at(kOrder, d));
  // The brute-force rules' own errors (from refining them 2x) are below 2e-6 (Ward: the
  // square-root ends of its arcs limit plain Gauss-Legendre) and 1e-8 (Phong); the operator's
  // are below 1e-6. A convention error (a sign, an axis, a factor) is 1e-2 or more.
  constexpr double kTolerance = 5e-6;
  for (const char* spec :
       {"lambert", "phong:4", "phong:16", "ward:0.3", "ward:0.2,0.5", "ward:0.5,0.15"}) {
    const Material m = mat(spec);
    Eigen::MatrixXd brute = Eigen::MatrixXd::Zero(n, n);
    for (std::size_t a = 0; a < vr.d.size(); ++a) {
      Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
      if (m.kind == Material::Kind::Ward) {
        g = brute_row_half_vector(m, vr.d[a], kOrder);
      } else {
        for (std::size_t b = 0; b < sr.d.size(); ++b) {
          g += (sr.w[b] * brdf(m, vr.d[a], sr.d[b]) * sr.d[b].z()) * ys[b];
        }
      }
      brute += vr.w[a] * sh_at(kOrder, vr.d[a]) * g.transpose();
    }
    const Eigen::MatrixXd B = brdf_operator(m, kOrder, kOrder);
    const double err = (B - brute).cwiseAbs().maxCoeff();
    std::printf("  B vs brute force (order 3) %-14s max |B| %.4f  max error %.2e\n", spec,
                B.cwiseAbs().maxCoeff(), err);
    EXPECT_LE(err, kTolerance) << spec;
  }
}

// Isotropic materials couple only equal m, with the (l, -m) block equal to the (l, m) one;
// anisotropic Ward couples i and j of equal parity under both mirrors, and its separate code
// path agrees with the isotropic one as the anisotropy vanishes.
TEST(BrdfOperator, SymmetryStructureAndAnisotropicPathMatchesIsotropicLimit) {
  constexpr int kOrder = 5;
  const Eigen::MatrixXd Bp = brdf_operator(mat("phong:8"), kOrder, kOrder);
  const Eigen::MatrixXd Bw = brdf_operator(mat("ward:0.3"), kOrder, kOrder);
  Material near_iso = mat("ward:0.3");
  near_iso.alpha_y = 0.3 * (1.0 + 1e-9);  // takes the anisotropic path
  const Eigen::MatrixXd Ba = brdf_operator(near_iso, kOrder, kOrder);
  for (int l1 = 0; l1 < kOrder; ++l1) {
    for (int m1 = -l1; m1 <= l1; ++m1) {
      for (int l2 = 0; l2 < kOrder; ++l2) {
        for (int m2 = -l2; m2 <= l2; ++m2) {
          const int i = sh::index(l1, m1), j = sh::index(l2, m2);
          if (m1 != m2) {
            EXPECT_EQ(Bp(i, j), 0.0);
            EXPECT_EQ(Bw(i, j), 0.0);
          } else if (m1 > 0) {
            EXPECT_EQ(Bp(i, j), Bp(sh::index(l1, -m1), sh::index(l2, -m2)));
          }
        }
      }
    }
  }
  // The anisotropic rule is accurate to 3e-6 on its own (convergence test), the isotropic to
  // 2e-7, and the 1e-9 anisotropy moves B by ~1e-9.
  EXPECT_LE((Ba - Bw).cwiseAbs().maxCoeff(), 3e-6);
  // Anisotropic: the (0, 0)-(2, 2) coupling (cos 2 phi) is what anisotropy adds; (1, 1)-(1, -1)
  // differ in mirror parity and stay exactly 0.
  const Eigen::MatrixXd Bx = brdf_operator(mat("ward:0.2,0.5"), 3, 3);
  EXPECT_GT(std::abs(Bx(sh::index(0, 0), sh::index(2, 2))), 1e-3);
  EXPECT_EQ(Bx(sh::index(1, 1), sh::index(1, -1)), 0.0);
  EXPECT_EQ(Bx(sh::index(0, 0), sh::index(2, -2)), 0.0);
}

// Doubling every node count changes B by less than the accuracy the header states.
TEST(BrdfOperator, ConvergesUnderRefinement) {
  struct Case {
    const char* spec;
    int order;
    double tolerance;  // the header's statement for this material, with margin for ref 2
  };
  for (const Case& c :
       {Case{"phong:1", 5, 5e-8}, Case{"phong:16", 5, 1e-10}, Case{"phong:1000", 5, 1e-10},
        Case{"ward:0.05", 5, 1e-6}, Case{"ward:0.3", 5, 1e-6}, Case{"ward:1", 5, 1e-6},
        Case{"ward:0.3", 10, 1e-6}, Case{"ward:0.2,0.5", 5, 3e-6}}) {
    const Material m = mat(c.spec);
    const Eigen::MatrixXd B1 = brdf_operator(m, c.order, c.order, 1);
    const Eigen::MatrixXd B2 = brdf_operator(m, c.order, c.order, 2);
    const double diff = (B1 - B2).cwiseAbs().maxCoeff();
    std::printf("  refinement 1 vs 2: %-13s order %2d  %.2e\n", c.spec, c.order, diff);
    EXPECT_LE(diff, c.tolerance) << c.spec;
  }
}

// Test 3 of the brief, the key property: for an unshadowed vertex b = A l, so the exit
// radiance towards v is y(v) . (C A l). Against a brute-force integral of L(s) f(v, s) s_z
// (brdf() on a plain product rule), both for the row g(v) . l (no exit truncation) and for
// the least-squares pipeline at exit order 10 (truncation: a Phong lobe is smooth, Ward's exit
// radiance has a layer at the horizon, so views up to 70 degrees).
TEST(LocalOperator, GlossyExitRadianceMatchesBruteForce) {
  constexpr int kLight = 5, kExit = 10;
  const HemiRule sr = hemi_rule(32, 12, 512);
  std::vector<Eigen::VectorXd> lights = {smooth_light(kLight, 1), smooth_light(kLight, 2),
                                         smooth_light(kLight, 3)};
  std::vector<std::vector<double>> L(lights.size());
  for (std::size_t t = 0; t < lights.size(); ++t) {
    for (const auto& d : sr.d) L[t].push_back(sh_at(kLight, d).dot(lights[t]));
  }
  const Eigen::MatrixXd A = sh::hemisphere_gram(kLight);
  struct Case {
    const char* spec;
    double row_tol, pipeline_tol;  // relative to the largest exit radiance
  };
  // Row: the operator's rule (1e-7) against the brute-force rule (measured below 2e-7 here).
  // Pipeline: the exit-order-10 truncation, measured 2.4e-6 (Phong 4), 1.9e-5 (Phong 16),
  // 5.0e-3 and 4.7e-3 (Ward; its exit radiance is not smooth near the horizon) and given 2x.
  for (const Case& c : {Case{"phong:4", 1e-6, 5e-6}, Case{"phong:16", 1e-6, 4e-5},
                        Case{"ward:0.3", 1e-6, 1e-2}, Case{"ward:0.2,0.5", 1e-6, 1e-2}}) {
    const Material m = mat(c.spec);
    const Eigen::MatrixXd C = local_operator(m, kExit, kLight, Projection::LeastSquares);
    double worst_row = 0.0, worst_pipe = 0.0, scale = 0.0;
    for (double theta : {0.0, 25.0, 45.0, 60.0, 70.0}) {
      for (double phi : {0.4, 2.1, 4.0}) {
        const Eigen::Vector3d v = direction(theta * kPi / 180.0, phi);
        const Eigen::VectorXd g = brdf_light_row(m, v, kLight);
        const Eigen::VectorXd yv = sh_at(kExit, v);
        for (std::size_t t = 0; t < lights.size(); ++t) {
          double brute = 0.0;
          for (std::size_t k = 0; k < sr.d.size(); ++k) {
            brute += sr.w[k] * L[t][k] * brdf(m, v, sr.d[k]) * sr.d[k].z();
          }
          scale = std::max(scale, std::abs(brute));
          worst_row = std::max(worst_row, std::abs(g.dot(lights[t]) - brute));
          worst_pipe = std::max(worst_pipe, std::abs(yv.dot(C * (A * lights[t])) - brute));
        }
      }
    }
    std::printf("  glossy check %-13s max radiance %.3f  row error %.2e  LS exit-10 error %.2e\n",
                c.spec, scale, worst_row / scale, worst_pipe / scale);
    EXPECT_LE(worst_row, c.row_tol * scale) << c.spec;
    EXPECT_LE(worst_pipe, c.pipeline_tol * scale) << c.spec;
  }
}

// Test 4 of the brief: at exit order 5 least squares has the lowest L2 error over H of the four
// projections, for the exit-radiance fit (c = P_r B l, the light known exactly) and for the
// whole local operator (c = C A l).
TEST(LocalOperator, LeastSquaresHasTheLowestHemisphereError) {
  constexpr int kOrder = 5;
  const HemiRule vr = hemi_rule(8, 6, 64);
  const Eigen::VectorXd light = smooth_light(kOrder, 9);
  const Eigen::MatrixXd A = sh::hemisphere_gram(kOrder);
  std::vector<Eigen::VectorXd> yv;
  for (const auto& d : vr.d) yv.push_back(sh_at(kOrder, d));
  const Projection ps[] = {Projection::LeastSquares, Projection::Plain, Projection::Odd,
                           Projection::Even};
  std::printf("  relative L2 error over H, order 5:     ls        plain     odd       even\n");
  for (const char* spec : {"phong:8", "phong:32", "ward:0.3", "ward:0.2,0.5"}) {
    const Material m = mat(spec);
    std::vector<double> exact;
    double norm2 = 0.0;
    for (std::size_t k = 0; k < vr.d.size(); ++k) {
      exact.push_back(brdf_light_row(m, vr.d[k], kOrder).dot(light));
      norm2 += vr.w[k] * exact.back() * exact.back();
    }
    const auto error = [&](const Eigen::VectorXd& c) {
      double e2 = 0.0;
      for (std::size_t k = 0; k < vr.d.size(); ++k) {
        const double r = exact[k] - yv[k].dot(c);
        e2 += vr.w[k] * r * r;
      }
      return std::sqrt(e2 / norm2);
    };
    const Eigen::MatrixXd B = brdf_operator(m, kOrder, kOrder);
    double fit[4], full[4];
    for (int p = 0; p < 4; ++p) {
      fit[p] = error(projection_operator(ps[p], kOrder) * (B * light));
      full[p] = error(local_operator(m, kOrder, kOrder, ps[p]) * (A * light));
    }
    std::printf("  %-13s exit fit        %.2e  %.2e  %.2e  %.2e\n", spec, fit[0], fit[1], fit[2],
                fit[3]);
    std::printf("  %-13s local operator  %.2e  %.2e  %.2e  %.2e\n", spec, full[0], full[1], full[2],
                full[3]);
    for (int p = 1; p < 4; ++p) {
      EXPECT_LT(fit[0], fit[p]) << spec << " " << to_string(ps[p]);
      EXPECT_LT(full[0], full[p]) << spec << " " << to_string(ps[p]);
    }
  }
}

// The measurement behind kGramEigenFloor: the whole local operator on the key property,
// exit radiance y(v) . (C b) with b = A l plus relative noise eta (a stand-in for the bake's
// Monte Carlo error), against the exact g(v) . l, as a relative L2 error over H. Printed for
// floors 0 (plain inverse), 1e-8, 1e-6 (the policy), 1e-4, with plain / odd / even for
// comparison. Asserted: the floor rescues order 10 from rounding alone; with it, LS beats the
// other three noise-free at every order and stays bounded under noise 1e-3; under noise 1e-2
// the floor 1e-4 does better from order 8.
TEST(LocalOperator, LeastSquaresFloorStudy) {
  constexpr int kMaxOrder = 10;
  const HemiRule vr = hemi_rule(8, 5, 48);
  const double floors[] = {0.0, 1e-8, kGramEigenFloor, 1e-4};
  std::printf(
      "  relative L2 error over H of y(v).(C (A l + noise)), light order = exit order\n"
      "  %-9s order eta    | floor 0   1e-8      1e-6      1e-4     | plain     odd       even\n",
      "material");
  for (const char* spec : {"phong:8", "ward:0.3"}) {
    const Material m = mat(spec);
    std::vector<Eigen::VectorXd> rows, ys;
    for (const auto& d : vr.d) {
      rows.push_back(brdf_light_row(m, d, kMaxOrder));
      ys.push_back(sh_at(kMaxOrder, d));
    }
    for (int order : {5, 8, 10}) {
      const int n = sh::num_coeffs(order);
      const Eigen::MatrixXd A = sh::hemisphere_gram(order);
      const Eigen::MatrixXd B = brdf_operator(m, order, order);
      std::mt19937 rng(17);
      std::normal_distribution<double> normal(0.0, 1.0);
      std::vector<Eigen::VectorXd> lights, noises;
      for (unsigned t = 0; t < 4; ++t) {
        lights.push_back(smooth_light(order, 100 + t));
        Eigen::VectorXd e(n);
        for (int i = 0; i < n; ++i) e(i) = normal(rng);
        noises.push_back(e / std::sqrt(static_cast<double>(n)));
      }
      const auto mean_error = [&](const Eigen::MatrixXd& C, double eta) {
        double sum = 0.0;
        for (std::size_t t = 0; t < lights.size(); ++t) {
          const Eigen::VectorXd b = A * lights[t];
          const Eigen::VectorXd c = C * (b + eta * b.norm() * noises[t]);
          double e2 = 0.0, n2 = 0.0;
          for (std::size_t k = 0; k < vr.d.size(); ++k) {
            const double exact = rows[k].head(n).dot(lights[t]);
            const double r = exact - ys[k].head(n).dot(c);
            e2 += vr.w[k] * r * r;
            n2 += vr.w[k] * exact * exact;
          }
          sum += std::sqrt(e2 / n2);
        }
        return sum / static_cast<double>(lights.size());
      };
      std::vector<Eigen::MatrixXd> ls, others;
      for (double f : floors) {
        const Eigen::MatrixXd P = projection_operator(Projection::LeastSquares, order, f);
        ls.push_back(P * B * P);
      }
      for (Projection p : {Projection::Plain, Projection::Odd, Projection::Even}) {
        const Eigen::MatrixXd P = projection_operator(p, order);
        others.push_back(P * B * P);
      }
      for (double eta : {0.0, 1e-3, 1e-2}) {
        std::vector<double> e_ls, e_other;
        for (const auto& C : ls) e_ls.push_back(mean_error(C, eta));
        for (const auto& C : others) e_other.push_back(mean_error(C, eta));
        std::printf("  %-9s %2d    %-6.0e | %.2e  %.2e  %.2e  %.2e | %.2e  %.2e  %.2e\n", spec,
                    order, eta, e_ls[0], e_ls[1], e_ls[2], e_ls[3], e_other[0], e_other[1],
                    e_other[2]);
        const double policy = e_ls[2];
        if (eta == 0.0) {
          for (double e : e_other) EXPECT_LT(policy, e) << spec << " order " << order;
          if (order == 10) {
            EXPECT_LT(3.0 * policy, e_ls[0]) << spec;  // rounding alone
          }
        } else if (eta == 1e-3) {
          EXPECT_LT(policy, 3e-2) << spec << " order " << order;
          if (order == 10) {
            EXPECT_GT(e_ls[0], 1.0) << spec;  // the plain inverse amplifies the noise
          }
        } else if (order >= 8) {
          // Heavy noise: a larger floor pays at order 8 (by 2x and more) and does no worse at
          // 10 (the advice in local_operator's contract).
          EXPECT_LT(e_ls[3], (order == 8 ? 0.6 : 1.05) * policy) << spec << " order " << order;
        }
      }
    }
  }
}

// Test 6 of the brief: Lambert with light order 3 and exit order 1 is the diffuse transfer:
// C A l = irradiance / pi, irradiance = sum_l z_l l_l0 with the clamped-cosine zonal
// coefficients. With least squares both sides are exact (P_l A = I at order 3; a constant exit
// radiance is fitted exactly at order 1). On the exit side alone (P_r B l), even is exact too
// (a constant is even) and plain halves it (it takes the lower half as zero).
TEST(LocalOperator, LambertExitOrderOneIsIrradianceOverPi) {
  const Material m = mat("lambert");
  const std::vector<double> z = sh::clamped_cosine_zonal(3);
  const Eigen::MatrixXd A = sh::hemisphere_gram(3);
  const Eigen::MatrixXd B = brdf_operator(m, 1, 3);
  const double y00 = 1.0 / std::sqrt(4.0 * kPi);
  for (unsigned seed : {1u, 2u, 3u}) {
    const Eigen::VectorXd l = smooth_light(3, seed);
    double irradiance = 0.0;
    for (int b = 0; b < 3; ++b) irradiance += z[static_cast<std::size_t>(b)] * l(sh::index(b, 0));
    const Eigen::VectorXd c = local_operator(m, 1, 3, Projection::LeastSquares) * (A * l);
    ASSERT_EQ(c.size(), 1);
    EXPECT_NEAR(c(0) * y00, irradiance / kPi, 1e-12);
    EXPECT_NEAR((projection_operator(Projection::Even, 1) * B * l)(0) * y00, irradiance / kPi,
                1e-12);
    EXPECT_NEAR((projection_operator(Projection::Plain, 1) * B * l)(0) * y00,
                0.5 * irradiance / kPi, 1e-12);
  }
  // constant light 2 sqrt(pi) gives radiance exactly 1.
  Eigen::VectorXd constant = Eigen::VectorXd::Zero(9);
  constant(0) = 2.0 * std::sqrt(kPi);
  EXPECT_NEAR((local_operator(m, 1, 3, Projection::LeastSquares) * (A * constant))(0) * y00, 1.0,
              1e-12);
}

// Test 7 of the brief: extreme lobes stay finite and bounded, and approach their mirror limits:
// Phong (energy normalised with the cosine) tends to g_j(v) = v_z y_j(r(v)), Ward (albedo -> 1)
// to g_j(v) = y_j(r(v)). The limits are polynomial integrands, integrated exactly.
TEST(BrdfOperator, ExtremeLobesAreFiniteAndApproachTheMirror) {
  constexpr int kOrder = 5;
  const int n = sh::num_coeffs(kOrder);
  const HemiRule vr = hemi_rule(1, kOrder + 2, 2 * kOrder + 2);
  Eigen::MatrixXd mirror = Eigen::MatrixXd::Zero(n, n), mirror_cos = mirror;
  for (std::size_t k = 0; k < vr.d.size(); ++k) {
    const Eigen::Vector3d& v = vr.d[k];
    const Eigen::MatrixXd yy =
        sh_at(kOrder, v) * sh_at(kOrder, {-v.x(), -v.y(), v.z()}).transpose();
    mirror += vr.w[k] * yy;
    mirror_cos += vr.w[k] * v.z() * yy;
  }
  struct Case {
    const char* spec;
    const Eigen::MatrixXd* limit;
    double tolerance;  // distance to the limit, O(1/n) resp. O(alpha): measured 3.0e-4,
                       // 3.0e-6, 7.1e-3, 7.0e-4 (the expected 100x and 10x steps), doubled
  };
  for (const Case& c : {Case{"phong:10000", &mirror_cos, 6e-4},
                        Case{"phong:1e+06", &mirror_cos, 6e-6}, Case{"ward:0.01", &mirror, 1.5e-2},
                        Case{"ward:0.001", &mirror, 1.5e-3}, Case{"ward:0.01,1", nullptr, 0.0}}) {
    const Eigen::MatrixXd B = brdf_operator(mat(c.spec), kOrder, kOrder);
    ASSERT_TRUE(B.allFinite()) << c.spec;
    // |B_ij| <= max|y_j| integral over H of |y_i| <= sqrt((2 l_j + 1) / (2 pi)) sqrt(pi)
    // (Cauchy-Schwarz over H, max |y_lm| <= sqrt((2l + 1) / (2 pi)), albedo <= 1).
    for (int j = 0; j < n; ++j) {
      const double bound = std::sqrt((2.0 * sh::band_of(j) + 1.0) / 2.0);
      EXPECT_LE(B.col(j).cwiseAbs().maxCoeff(), bound) << c.spec;
    }
    if (c.limit) {
      const double d = (B - *c.limit).cwiseAbs().maxCoeff();
      std::printf("  %-12s max |B - mirror limit| %.2e\n", c.spec, d);
      EXPECT_LE(d, c.tolerance) << c.spec;
    }
  }
}

// Cost (a timing, labelled so in tests/CMakeLists.txt): the operator runs once per bake.
TEST(BrdfOperator, CostAtOrderFiveAndTen) {
  for (const char* spec : {"lambert", "phong:16", "phong:1000", "ward:0.3", "ward:0.2,0.5"}) {
    const Material m = mat(spec);
    std::clock_t t0 = std::clock();
    (void)brdf_operator(m, 5, 5);
    const double ms5 = cpu_ms(t0);
    t0 = std::clock();
    (void)brdf_operator(m, 10, 10);
    const double ms10 = cpu_ms(t0);
    std::printf("  brdf_operator CPU time %-13s 5x5 %7.1f ms   10x10 %7.1f ms\n", spec, ms5, ms10);
  }
}

// ---- Stability at the extremes (docs/stability.md) ------------------------------------------

// The brief's extremes: Phong 1 to 10,000, Ward down to kMinWardAlpha, albedo 0 and 1. B and the
// full least-squares local operator stay finite at orders 5 and 10 (at 10 the floor bounds P by
// 1e6, so |C| <= |B| 1e12 at worst: finite, and measured far below), and albedo changes
// nothing here (every function uses unit albedo; the bake scales): the operators for albedo
// 0 and 1 are bitwise equal.
TEST(MaterialExtremes, OperatorsStayFiniteFromPhongOneToWardMinimum) {
  const std::string specs[] = {"lambert",    "phong:1",     "phong:10",       "phong:100",
                               "phong:1000", "phong:10000", "ward:1",         "ward:0.1",
                               "ward:0.01",  "ward:0.001",  "ward:0.001,0.01"};
  for (const std::string& spec : specs) {
    const Material m1 = parse_material(spec, Eigen::Vector3f(1, 1, 1));
    const Material m0 = parse_material(spec, Eigen::Vector3f(0, 0, 0));
    const Eigen::MatrixXd B = brdf_operator(m1, 5, 5);
    const Eigen::MatrixXd C5 = local_operator(m1, 5, 5, Projection::LeastSquares);
    const Eigen::MatrixXd C10 = local_operator(m1, 10, 10, Projection::LeastSquares);
    std::printf("  %-16s max|B| (5x5) %.3e  max|C| 5x5 %.3e  10x10 %.3e  finite %d\n", spec.c_str(),
                B.cwiseAbs().maxCoeff(), C5.cwiseAbs().maxCoeff(), C10.cwiseAbs().maxCoeff(),
                B.allFinite() && C5.allFinite() && C10.allFinite());
    EXPECT_TRUE(B.allFinite()) << spec;
    EXPECT_TRUE(C5.allFinite()) << spec;
    EXPECT_TRUE(C10.allFinite()) << spec;
    EXPECT_TRUE((brdf_operator(m0, 5, 5).array() == B.array()).all()) << spec;
    EXPECT_TRUE((local_operator(m0, 5, 5, Projection::LeastSquares).array() == C5.array()).all())
        << spec;
  }
}

// lobe_resolution_warning: the brief's cases, the threshold's meaning in the Gaussian model
// (at kLobeWarnEnergyFraction the truncated lobe keeps about half the peak) and monotonicity.
TEST(MaterialExtremes, NarrowLobesWarnAndResolvableOnesDoNot) {
  const auto warning = [](const std::string& spec, int exit_order, int light_order) {
    return lobe_resolution_warning(mat(spec), exit_order, light_order);
  };
  EXPECT_EQ(warning("phong:1", 5, 5), "");
  EXPECT_EQ(warning("lambert", 1, 1), "");
  for (int order : {1, 2, 5, 10, sh::kMaxOrder}) EXPECT_EQ(warning("lambert", order, order), "");
  EXPECT_EQ(lobe_energy_above(mat("lambert"), 1), 0.0);
  const std::string p = warning("phong:10000", 5, 5);
  const std::string w = warning("ward:0.001", 5, 5);
  std::printf("  phong:10000 at 5: %s\n  ward:0.001 at 5: %s\n", p.c_str(), w.c_str());
  EXPECT_NE(p, "");
  EXPECT_NE(w, "");
  EXPECT_NE(p.find("phong:10000"), std::string::npos);
  EXPECT_NE(p.find("0.01 rad"), std::string::npos);  // 1 / sqrt(1e4)
  EXPECT_EQ(p.find('\n'), std::string::npos);
  // The smaller of the two orders decides.
  EXPECT_EQ(warning("phong:30", 10, 10), "");
  EXPECT_NE(warning("phong:30", 10, 3).find("order 3 (exit 10, light 3)"), std::string::npos);
  EXPECT_NE(warning("phong:30", 3, 10).find("order 3 (exit 3, light 10)"), std::string::npos);

  std::printf(
      "  order  threshold exponent  lobe width  energy above for phong 1 10 100 1e4, "
      "ward 0.3 0.001\n");
  for (int order : {2, 3, 5, 8, 10}) {
    // The exponent at the threshold, by bisection on the public function (independent of the
    // implementation's own search).
    double lo = 0.0, hi = kMaxPhongExponent;
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      Material m = mat("phong:1");
      m.exponent = mid;
      (lobe_energy_above(m, order) > kLobeWarnEnergyFraction ? hi : lo) = mid;
    }
    std::printf(
        "  %5d  %18.4g  %10.3g  %.3g %.3g %.3g %.3g  %.3g %.3g\n", order, lo, 1.0 / std::sqrt(lo),
        lobe_energy_above(mat("phong:1"), order), lobe_energy_above(mat("phong:10"), order),
        lobe_energy_above(mat("phong:100"), order), lobe_energy_above(mat("phong:10000"), order),
        lobe_energy_above(mat("ward:0.3"), order), lobe_energy_above(mat("ward:0.001"), order));
    // Just below the threshold exponent no warning, just above one.
    Material below = mat("phong:1"), above = below;
    below.exponent = 0.99 * lo;
    above.exponent = 1.01 * lo;
    EXPECT_EQ(lobe_resolution_warning(below, order, order), "") << order;
    EXPECT_NE(lobe_resolution_warning(above, order, order), "") << order;
    // The threshold's meaning: the truncated lobe's peak, sum over l < order of
    // z_l sqrt((2l + 1) / (4 pi)), against the true peak (n + 1) / (2 pi). The Gaussian model
    // says 1 - sqrt(1/4) = 1/2; the exact lobe measured 0.546 (order 2), 0.516 (3), 0.505 (5),
    // 0.502 (8), 0.501 (10): asserted within [0.45, 0.6].
    const std::vector<double> z = sh::phong_lobe_zonal(order, lo);
    double peak = 0.0;
    for (int l = 0; l < order; ++l) {
      peak += z[static_cast<std::size_t>(l)] * std::sqrt((2.0 * l + 1.0) / (4.0 * kPi));
    }
    const double ratio = peak / ((lo + 1.0) / (2.0 * kPi));
    std::printf("         peak kept at the threshold %.3f\n", ratio);
    EXPECT_GT(ratio, 0.45) << order;
    EXPECT_LT(ratio, 0.6) << order;
  }
  // Monotone: a sharper lobe never loses less, a higher order never more.
  double last = 0.0;
  for (const char* spec : {"phong:1", "phong:10", "phong:100", "phong:1000", "phong:10000"}) {
    const double f = lobe_energy_above(mat(spec), 5);
    EXPECT_GE(f, last) << spec;
    EXPECT_GE(f, 0.0);
    EXPECT_LE(f, 1.0);
    EXPECT_LE(lobe_energy_above(mat(spec), 10), f) << spec;
    last = f;
  }
  EXPECT_THROW(lobe_resolution_warning(mat("phong:8"), 0, 5), std::invalid_argument);
  EXPECT_THROW(lobe_energy_above(mat("phong:8"), sh::kMaxOrder + 1), std::invalid_argument);
}

// The Ward equivalence n = 1 / (2 a^2): the energy fraction of the actual isotropic Ward lobe
// at normal incidence (zonal about +z there), projected by quadrature, against the Phong
// model's. Only a moderate alpha can be integrated by a plain rule; the model is a width
// match, so agreement within kWardModelTolerance (absolute fraction) is what it promises.
TEST(MaterialExtremes, WardLobeEnergyMatchesItsPhongEquivalent) {
  constexpr double kWardModelTolerance = 0.05;  // measured differences 0.011, 0.024, 0.004
  for (const char* spec : {"ward:0.3", "ward:0.15", "ward:0.08"}) {
    const Material m = mat(spec);
    const Eigen::Vector3d v(0, 0, 1);
    const sh::SphereFunction f = [&](const Eigen::Vector3d& s) { return brdf(m, v, s); };
    const int order = 5;
    const std::vector<double> c = sh::project(order, f, 400);
    double below = 0.0;
    for (int l = 0; l < order; ++l)
      below += c[static_cast<std::size_t>(sh::index(l, 0))] *
               c[static_cast<std::size_t>(sh::index(l, 0))];
    const HemiRule r = hemi_rule(64, 8, 8, 0.0);
    double total = 0.0;
    for (std::size_t k = 0; k < r.d.size(); ++k) total += r.w[k] * std::pow(f(r.d[k]), 2);
    const double measured = 1.0 - below / total;
    const double model = lobe_energy_above(m, order);
    std::printf("  %-9s energy above band 4: Ward lobe %.3f, Phong-equivalent model %.3f\n", spec,
                measured, model);
    EXPECT_NEAR(measured, model, kWardModelTolerance) << spec;
  }
}

}  // namespace
}  // namespace prt
