#include "host/core/brdf_sampling.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

// Unit vector with polar cosine `c` and azimuth `phi` about the unit axis `a`.
Eigen::Vector3d around(const Eigen::Vector3d& a, double c, double phi) {
  const Eigen::Vector3d e1 = any_perpendicular(a), e2 = a.cross(e1);
  const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
  return (s * std::cos(phi) * e1 + s * std::sin(phi) * e2 + c * a).normalized();
}

Eigen::Vector3d mirror(const Eigen::Vector3d& v) { return {-v.x(), -v.y(), v.z()}; }

}  // namespace

Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& n) {
  // Branch on the larger component so that the cross term never vanishes.
  const Eigen::Vector3d a =
      std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (a - a.dot(n) * n).normalized();
}

double cosine_pdf(const Eigen::Vector3d& s) { return std::max(0.0, s.z()) / kPi; }

Eigen::Vector3d sample_cosine(double u1, double u2) {
  const double r = std::sqrt(u1), phi = 2.0 * kPi * u2;
  return Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0, 1.0 - u1)))
      .normalized();
}

double phong_pdf(double n, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  // The integral of c^n over the cap is 2 pi / (n + 1).
  const double c = mirror(v).dot(s);
  return c > 0.0 ? (n + 1.0) / (2.0 * kPi) * std::pow(c, n) : 0.0;
}

Eigen::Vector3d sample_phong(double n, const Eigen::Vector3d& v, double u1, double u2) {
  // CDF of c in (0, 1] with density (n + 1) c^n: c = u^(1 / (n + 1)); 1 - u1 avoids c = 0.
  const double c = std::pow(1.0 - u1, 1.0 / (n + 1.0));
  return around(mirror(v), c, 2.0 * kPi * u2);
}

double ward_pdf(double ax, double ay, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  const Eigen::Vector3d sum = v + s;
  const double len = sum.norm();
  if (!(len > 0.0)) return 0.0;
  const Eigen::Vector3d h = sum / len;
  const double vh = v.dot(h);
  if (!(h.z() > 0.0) || !(vh > 0.0)) return 0.0;
  const double px = h.x() / (h.z() * ax), py = h.y() / (h.z() * ay);
  const double e = px * px + py * py;
  if (!(e < 745.0)) return 0.0;  // exp underflows in double (as prt::brdf)
  const double pdf_h = std::exp(-e) / (kPi * ax * ay * h.z() * h.z() * h.z());
  return pdf_h / (4.0 * vh);
}

Eigen::Vector3d sample_ward(double ax, double ay, const Eigen::Vector3d& v, double u1, double u2) {
  // Marginal of phi proportional to 1 / g(phi): tan phi = (a_y / a_x) tan(2 pi u1), quadrant
  // kept by atan2.
  const double psi = 2.0 * kPi * u1;
  const double phi = std::atan2(ay * std::sin(psi), ax * std::cos(psi));
  const double cp = std::cos(phi), sp = std::sin(phi);
  const double g = cp * cp / (ax * ax) + sp * sp / (ay * ay);
  const double t = std::sqrt(-std::log(1.0 - u2) / g);  // 1 - u2 in (0, 1]: log finite
  const Eigen::Vector3d h = Eigen::Vector3d(t * cp, t * sp, 1.0).normalized();
  return (2.0 * v.dot(h) * h - v).normalized();
}

double lobe_pdf(const Material& m, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  if (!(s.z() > 0.0)) return 0.0;
  switch (m.kind) {
    case Material::Kind::Lambert: return cosine_pdf(s);
    case Material::Kind::Phong: return phong_pdf(m.exponent, v, s);
    default: return ward_pdf(m.alpha_x, m.alpha_y, v, s);
  }
}

Eigen::Vector3d sample_lobe(const Material& m, const Eigen::Vector3d& v, double u1, double u2) {
  switch (m.kind) {
    case Material::Kind::Lambert: return sample_cosine(u1, u2);
    case Material::Kind::Phong: return sample_phong(m.exponent, v, u1, u2);
    default: return sample_ward(m.alpha_x, m.alpha_y, v, u1, u2);
  }
}

double brdf_pdf(const Material& m, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  if (!(s.z() > 0.0)) return 0.0;
  if (m.kind == Material::Kind::Lambert) return cosine_pdf(s);
  return kCosineMixture * cosine_pdf(s) + (1.0 - kCosineMixture) * lobe_pdf(m, v, s);
}

BrdfSample sample_brdf(const Material& m, const Eigen::Vector3d& v, double u0, double u1,
                       double u2) {
  BrdfSample out{{0, 0, 1}, 0.0, 0.0};
  if (m.kind == Material::Kind::Lambert) {
    out.s = sample_cosine(u1, u2);
    // f s_z / p = (1 / pi) s_z / (s_z / pi) = 1 wherever s_z > 0.
    out.pdf = cosine_pdf(out.s);
    out.weight = out.s.z() > 0.0 ? 1.0 : 0.0;
    return out;
  }
  out.s = u0 < kCosineMixture ? sample_cosine(u1, u2) : sample_lobe(m, v, u1, u2);
  if (!(out.s.z() > 0.0)) return out;
  out.pdf = brdf_pdf(m, v, out.s);
  if (!(out.pdf > 0.0)) return out;
  out.weight = brdf(m, v, out.s) * out.s.z() / out.pdf;
  return out;
}

}  // namespace prt
