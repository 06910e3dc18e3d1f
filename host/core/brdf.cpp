// Materials, BRDFs, hemispherical projections and the BRDF operator. Contracts: host/core/brdf.h;
// the definitions, the quadrature and the measurements behind its constants: docs/brdf.md.
#include "host/core/brdf.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

// ---- Parsing --------------------------------------------------------------------------------

constexpr const char* kMaterialForms =
    "accepted forms: lambert, phong:EXPONENT, ward:ALPHA, ward:ALPHA_X,ALPHA_Y, "
    "subsurface:PRESET, subsurface:SIGMA_S,SIGMA_A,ETA, subsurface:SR,SG,SB,AR,AG,AB,ETA, "
    "each subsurface form optionally +phong:EXPONENT or +ward:...";

// The shortest decimal text that reads back to the same double (std::to_chars), so that
// parse_material(to_string(m)) reproduces m exactly.
std::string shortest(double value) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, value);
  if (ec != std::errc()) return std::to_string(value);
  return std::string(buf, ptr);
}

[[noreturn]] void material_error(const std::string& spec, const std::string& problem) {
  throw InputError::value("material", "'" + spec + "': " + problem + " (" + kMaterialForms + ")");
}

// One parameter in [lower, upper] and > 0; `what` names it in the message.
double parse_parameter(const std::string& spec, std::string_view text, const char* what,
                       double lower, double upper) {
  if (text.empty()) material_error(spec, std::string("missing ") + what);
  double value = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || !std::isfinite(value)) {
    material_error(spec, std::string(what) + " '" + std::string(text) + "' is not a finite number");
  }
  if (!(value > 0.0)) {
    material_error(spec, std::string(what) + " must be > 0, got " + std::string(text));
  }
  if (value < lower || value > upper) {
    material_error(spec, std::string(what) + " must be in [" + shortest(lower) + ", " +
                             shortest(upper) + "], got " + std::string(text));
  }
  return value;
}

// ---- Validation of programmatic input (std::invalid_argument, like the rest of the core) ----

void check_material(const Material& m, const char* where) {
  const auto fail = [&](const std::string& what) {
    throw std::invalid_argument(std::string(where) + ": " + what);
  };
  switch (m.kind) {
    case Material::Kind::Lambert: return;
    case Material::Kind::Phong:
      if (!(m.exponent >= 0.0 && m.exponent <= kMaxPhongExponent)) {
        fail("Phong exponent must be in [0, " + shortest(kMaxPhongExponent) + "], got " +
             std::to_string(m.exponent));
      }
      return;
    case Material::Kind::Ward:
      for (double a : {m.alpha_x, m.alpha_y}) {
        if (!(a >= kMinWardAlpha && a <= kMaxWardAlpha)) {
          fail("Ward alpha must be in [" + shortest(kMinWardAlpha) + ", " +
               shortest(kMaxWardAlpha) + "], got " + std::to_string(a));
        }
      }
      return;
  }
  fail("unknown material kind");
}

void check_order(int order, const char* what, const char* where) {
  if (order < 1 || order > kMaxOperatorOrder) {
    throw std::invalid_argument(std::string(where) + ": " + what + " " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxOperatorOrder) + "]");
  }
}

void check_refinement(int refinement, const char* where) {
  if (refinement < 1 || refinement > kMaxRefinement) {
    throw std::invalid_argument(std::string(where) + ": refinement " + std::to_string(refinement) +
                                " is outside [1, " + std::to_string(kMaxRefinement) + "]");
  }
}

// The unit-length tolerance of host/core/sh.h (|d|^2 within 2e-6 of 1); written so that NaN fails.
void check_unit(const Eigen::Vector3d& d, const char* where) {
  const double n2 = d.squaredNorm();
  if (!(std::abs(n2 - 1.0) <= 2e-6)) {
    throw std::invalid_argument(
        std::string(where) + ": direction is not unit length (|d|^2 = " + std::to_string(n2) + ")");
  }
}

// ---- Quadrature building blocks -------------------------------------------------------------

// A node of a 1D rule: position and weight, with the Jacobian of any change of variable folded
// into the weight.
struct Node {
  double x, w;
};

// Gauss-Legendre rules on [0, 1], built once per node count and reused for every panel.
class UnitRules {
 public:
  const Rule1D& get(int n) {
    const auto i = static_cast<std::size_t>(n);
    if (rules_.size() <= i) rules_.resize(i + 1);
    if (rules_[i].nodes.empty()) rules_[i] = gauss_legendre(n, 0.0, 1.0);
    return rules_[i];
  }

 private:
  std::vector<Rule1D> rules_;
};

// A panel end where the integrand behaves like sqrt(x - a) (an arc that opens or closes, the
// edge of the lobe's support, a ring that meets the horizon). The map x = a + h u^2 turns
// sqrt(x - a) into sqrt(h) u, which Gauss-Legendre integrates at its exponential rate instead
// of the algebraic rate it has on the raw integrand. Both ends: the smoothstep map
// x = a + h u^2 (3 - 2u).
enum class Cluster { None, Left, Right, Both };

void append_panel(std::vector<Node>& out, const Rule1D& unit, double a, double b, Cluster c) {
  const double h = b - a;
  if (!(h > 0.0)) return;
  for (std::size_t k = 0; k < unit.nodes.size(); ++k) {
    const double u = unit.nodes[k], w = unit.weights[k];
    double x = 0.0, dx = 0.0;
    switch (c) {
      case Cluster::None:
        x = a + h * u;
        dx = h;
        break;
      case Cluster::Left:
        x = a + h * u * u;
        dx = 2.0 * h * u;
        break;
      case Cluster::Right: {
        const double r = 1.0 - u;
        x = b - h * r * r;
        dx = 2.0 * h * r;
        break;
      }
      case Cluster::Both:
        x = a + h * u * u * (3.0 - 2.0 * u);
        dx = 6.0 * h * u * (1.0 - u);
        break;
    }
    out.push_back({x, w * dx});
  }
}

struct Edge {
  double x;
  bool singular;
};

// Panel edges covering [0, end]. Widths start at `fine` and grow geometrically (each at most
// half the distance already covered) up to `coarse`, so a lobe with scales between the two is
// resolved near 0 without wasting panels further out. Every breakpoint in (0, end) becomes a
// singular edge, and a regular edge closer to a breakpoint than a quarter of its panel is
// dropped (no sliver panels). `end_singular` marks the last edge.
std::vector<Edge> panel_edges(double end, double fine, double coarse,
                              std::vector<double> breakpoints, bool end_singular) {
  std::vector<Edge> regular;
  double e = 0.0;
  for (;;) {
    const double step = std::clamp(0.5 * e, fine, coarse);
    if (end - e <= 1.3 * step) break;  // the last panel takes up to 1.3 steps
    e += step;
    regular.push_back({e, false});
  }
  std::sort(breakpoints.begin(), breakpoints.end());
  std::vector<Edge> edges{{0.0, false}};
  for (double bp : breakpoints) {
    if (bp > 0.0 && bp < end && bp > edges.back().x) edges.push_back({bp, true});
  }
  const std::size_t n_breaks = edges.size();
  for (const Edge& r : regular) {
    const double step = std::clamp(0.5 * r.x, fine, coarse);
    bool near = false;
    for (std::size_t k = 1; k < n_breaks; ++k) {
      near = near || std::abs(edges[k].x - r.x) < 0.25 * step;
    }
    if (!near) edges.push_back(r);
  }
  std::sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) { return a.x < b.x; });
  edges.push_back({end, end_singular});
  return edges;
}

void append_panels(std::vector<Node>& out, const std::vector<Edge>& edges, const Rule1D& unit) {
  for (std::size_t k = 0; k + 1 < edges.size(); ++k) {
    const bool left = edges[k].singular, right = edges[k + 1].singular;
    const Cluster c = left && right ? Cluster::Both
                      : left        ? Cluster::Left
                      : right       ? Cluster::Right
                                    : Cluster::None;
    append_panel(out, unit, edges[k].x, edges[k + 1].x, c);
  }
}

// Node counts of the rules below. Each was chosen by a convergence study (docs/brdf.md,
// "Accuracy and cost"): raising it alone no longer changed B beyond the errors documented in
// host/core/brdf.h for the materials there; `refinement` multiplies all of them.
struct Counts {
  int radial;      // Gauss-Legendre nodes per radial panel (light side)
  int phong_full;  // uniform nodes on a Phong ring wholly above the horizon
  int phong_arc;   // Gauss-Legendre nodes on a clipped Phong ring
  int ward_full;   // uniform nodes on a Ward ring wholly inside the visible disk
  int ward_arc;    // Gauss-Legendre nodes on each arc of a clipped Ward ring
  int view_panel;  // Gauss-Legendre nodes per panel in z_v = cos theta_v (view side)
  int view_phi;    // uniform view azimuths over the circle (anisotropic only); % 4 == 0
};

Counts counts_for(const Material& m, int exit_order, int light_order, int refinement) {
  // Anisotropic Ward: the ring integrand in the elliptical angle and the exit radiance in the
  // view azimuth both gain harmonics with the axis ratio; the study found ~8 ln(ratio) more
  // nodes enough (0.1 x 0.2, 0.2 x 0.5, 0.05 x 0.3).
  int boost = 0;
  if (m.kind == Material::Kind::Ward && m.alpha_x != m.alpha_y) {
    const double ratio = std::max(m.alpha_x, m.alpha_y) / std::min(m.alpha_x, m.alpha_y);
    boost = static_cast<int>(std::ceil(8.0 * std::log(ratio)));
  }
  Counts c{};
  c.radial = (8 + light_order / 2) * refinement;
  // y_j(s) s_z on a Phong ring is a trigonometric polynomial of degree <= light_order in the
  // ring angle (s is linear in cos, sin), so light_order + 1 uniform nodes are exact.
  c.phong_full = (light_order + 2) * refinement;
  c.phong_arc = (8 + 2 * light_order) * refinement;
  // Ward rings carry the rational factor s_z / ((h.v) h_z) and s quadratic in h: no exact
  // count, these are measured.
  c.ward_full = (12 + light_order + boost) * refinement;
  c.ward_arc = (12 + 2 * light_order + boost) * refinement;
  c.view_panel = (6 + (exit_order + light_order) / 2) * refinement;
  c.view_phi = 4 * ((exit_order + light_order + 8 + boost) * refinement / 4 + 1);
  return c;
}

// The lobes are cut where their weight falls below e^-40 = 4e-18 of the peak: the neglected
// tail is then far below the rule's error (and double rounding of the result).
constexpr double kLobeCutoffExponent = 40.0;

// One light-side sample: direction s (unit, s_z > 0) and the weight that multiplies y(s) in
// g_j(v) = integral over H of y_j(s) f(v, s) s_z ds.
struct Sample {
  Eigen::Vector3d s;
  double w;
};

// Uniform nodes on the whole circle starting at lo, or Gauss-Legendre on the arc [lo, hi].
void ring_nodes(std::vector<Node>& out, UnitRules& rules, bool full, double lo, double hi,
                int n_full, int n_arc, Cluster cluster) {
  out.clear();
  if (full) {
    const double w = 2.0 * kPi / n_full;
    for (int k = 0; k < n_full; ++k) out.push_back({lo + w * k, w});
  } else {
    append_panel(out, rules.get(n_arc), lo, hi, cluster);
  }
}

// Phong: f = (n + 2) / (2 pi) (r . s)^n on r . s > 0, r = (-v_x, -v_y, v_z). Coordinates
// centred on the lobe axis r: polar angle t from r, ring angle psi from the direction e1 that
// points from r towards +z. On the ring t, s_z = cos t cos theta_r + sin t sin theta_r cos psi,
// so the part above the horizon is the arc cos psi > -cot t cot theta_r: the whole ring for
// t <= pi/2 - theta_r, an arc of closed-form half-width beyond (that radius is a singular panel
// edge). The ring weight cos^n t sin t is resolved by radial panels no wider than
// 1.5 / sqrt(n), the lobe's Gaussian width (cos^n t <= exp(-n t^2 / 2)), nor than 0.5 rad,
// where the light's bands vary; it is cut at n t^2 / 2 = 40.
void phong_samples(double n, const Eigen::Vector3d& v, const Counts& q, UnitRules& rules,
                   std::vector<Sample>& out) {
  out.clear();
  const Eigen::Vector3d r(-v.x(), -v.y(), v.z());
  const double cos_r = v.z();
  const double sin_r = std::hypot(v.x(), v.y());
  Eigen::Vector3d e1(1.0, 0.0, 0.0), e2(0.0, 1.0, 0.0);
  double t_full = 0.5 * kPi;  // rings up to here lie wholly above the horizon
  // Below 1e-12 the tilt is invisible to the rule (its effect on s is below rounding), and e1
  // would be undefined: treat the lobe as untilted.
  if (sin_r > 1e-12) {
    const double hx = r.x() / sin_r, hy = r.y() / sin_r;
    e1 = Eigen::Vector3d(-cos_r * hx, -cos_r * hy, sin_r);
    e2 = Eigen::Vector3d(-hy, hx, 0.0);
    t_full = std::atan2(cos_r, sin_r);
  }
  const double scale = std::min(0.5, 1.5 / std::sqrt(std::max(n, 1.0)));
  const double end =
      n > 0.0 ? std::min(0.5 * kPi, std::sqrt(2.0 * kLobeCutoffExponent / n)) : 0.5 * kPi;
  const bool end_is_support_edge = end == 0.5 * kPi;  // (r.s)^n has an end point there
  std::vector<Node> radial, ring;
  append_panels(radial, panel_edges(end, scale, scale, {t_full}, end_is_support_edge),
                rules.get(q.radial));
  const double norm = (n + 2.0) / (2.0 * kPi);
  for (const Node& t : radial) {
    const double ct = std::cos(t.x), st = std::sin(t.x);
    const double wr = t.w * norm * std::pow(ct, n) * st;
    if (wr == 0.0) continue;
    const bool full = t.x <= t_full;
    double beta = kPi;
    if (!full) beta = std::acos(std::clamp(-ct * cos_r / (st * sin_r), -1.0, 1.0));
    // The arc's ends are where s meets the horizon: s_z vanishes linearly, no clustering.
    ring_nodes(ring, rules, full, -beta, beta, q.phong_full, q.phong_arc, Cluster::None);
    for (const Node& p : ring) {
      Eigen::Vector3d s = ct * r + st * (std::cos(p.x) * e1 + std::sin(p.x) * e2);
      if (!(s.z() > 0.0)) continue;  // an arc end, to rounding
      s.normalize();
      out.push_back({s, wr * p.w * s.z()});
    }
  }
}

// A trigonometric polynomial of degree 2, g(x) = a0 + a1 cos x + b1 sin x + a2 cos 2x + b2 sin 2x.
struct Trig2 {
  double a0, a1, b1, a2, b2;
  // From cos x and sin x (the double angles by identity: one sincos per evaluation).
  double at(double c, double s) const {
    return a0 + a1 * c + b1 * s + a2 * (2.0 * c * c - 1.0) + b2 * (2.0 * s * c);
  }
  double operator()(double x) const { return at(std::cos(x), std::sin(x)); }
  double derivative(double c, double s) const {
    return -a1 * s + b1 * c - 4.0 * a2 * s * c + 2.0 * b2 * (2.0 * c * c - 1.0);
  }
  double lipschitz() const {  // an upper bound of |g'|
    return std::abs(a1) + std::abs(b1) + 2.0 * (std::abs(a2) + std::abs(b2));
  }
};

// The sign changes of g on [0, 2 pi), ascending (at most 4: e^(2ix) g is a quartic in e^(ix));
// g >= 0 counts as positive. An interval whose ends have the same sign cannot hide a pair of
// roots when |g(a)| + |g(b)| > L (b - a) with L >= |g'|; otherwise it is halved, down to
// 2 pi / 2^20 = 6e-6 rad, so only a sliver narrower than that can be missed (where g dips
// through zero by less than L * 6e-6: a ring almost tangent to the circle), which changes the
// ring's integral by that order. Each bracketed root is polished by Newton steps kept inside
// the bracket (bisection where a step leaves it) to 1e-14 rad.
void sign_changes(const Trig2& g, std::vector<double>& roots) {
  constexpr int kBase = 32;
  constexpr int kMaxDepth = 15;  // 2 pi / 32 / 2^15 = 6e-6 rad
  struct Table {
    double c[kBase + 1], s[kBase + 1];
    Table() {
      for (int k = 0; k <= kBase; ++k) {
        c[k] = std::cos(2.0 * kPi * k / kBase);
        s[k] = std::sin(2.0 * kPi * k / kBase);
      }
      c[kBase] = c[0];  // the same point as x = 0, so the circle closes exactly
      s[kBase] = s[0];
    }
  };
  static const Table table;  // thread-safe one-time initialisation
  roots.clear();
  const double lip = g.lipschitz();
  const auto positive = [](double value) { return value >= 0.0; };
  const auto polish = [&](double a, double ga, double b) {
    double x = 0.5 * (a + b);
    for (int it = 0; it < 100 && b - a > 1e-14; ++it) {
      const double c = std::cos(x), sn = std::sin(x);
      const double gx = g.at(c, sn);
      if (positive(gx) == positive(ga)) {
        a = x;
        ga = gx;
      } else {
        b = x;
      }
      const double d = g.derivative(c, sn);
      double next = d != 0.0 ? x - gx / d : 0.5 * (a + b);
      if (!(next > a && next < b)) next = 0.5 * (a + b);
      const bool done = std::abs(next - x) <= 1e-14;
      x = next;
      if (done) break;
    }
    roots.push_back(x);
  };
  const auto scan = [&](auto&& self, double a, double ga, double b, double gb, int depth) -> void {
    if (positive(ga) != positive(gb)) {
      polish(a, ga, b);
      return;
    }
    if (std::abs(ga) + std::abs(gb) > lip * (b - a) || depth >= kMaxDepth) return;
    const double m = 0.5 * (a + b), gm = g(m);
    self(self, a, ga, m, gm, depth + 1);
    self(self, m, gm, b, gb, depth + 1);
  };
  double ga = g.at(table.c[0], table.s[0]);
  for (int k = 1; k <= kBase; ++k) {
    const double gb = g.at(table.c[k], table.s[k]);
    scan(scan, 2.0 * kPi * (k - 1) / kBase, ga, 2.0 * kPi * k / kBase, gb, 0);
    ga = gb;
  }
}

// Ward (bounded-albedo normalisation, see brdf()), integrated over the half vector h in
// elliptical slope coordinates (p, q) = (h_x, h_y) / h_z = (a_x rho cos psi, a_y rho sin psi),
// where the lobe's Gaussian is exactly exp(-rho^2) whatever the anisotropy. With
// d(omega_s) = 4 (h.v) d(omega_h), d(omega_h) = h_z^3 dp dq and dp dq = a_x a_y rho drho dpsi,
//   f(v, s) s_z d(omega_s) = exp(-rho^2) rho s_z / (pi (h.v) h_z) drho dpsi.
// s_z > 0 is exactly the disk |(p, q) - c| < R, c = (v_x, v_y) / v_z, R = 1 / v_z (expand
// 2 (h.v) h_z > v_z; note R^2 - |c|^2 = 1). A ring (an ellipse in (p, q)) meets that disk in
// at most two arcs, bounded by the roots of the degree-2 trigonometric polynomial
//   g(psi) = |(p, q) - c|^2 - R^2
//          = rho^2 (a_x^2 cos^2 psi + a_y^2 sin^2 psi) - 2 rho (a_x c_x cos psi + a_y c_y sin psi) - 1,
// in closed form when a_x = a_y. The arcs change in number only at the radii where an ellipse
// touches the circle, the critical values of rho along the circle; those are singular panel
// edges, so each panel integrates a smooth function. Arc ends are clustered: near them s_z and
// (h.v) h_z - v_z / 2 vanish together, and for grazing views the factor s_z / ((h.v) h_z)
// varies on the scale of v_z there. The radial weight is cut at rho^2 = 40.
void ward_samples(double ax, double ay, const Eigen::Vector3d& v, const Counts& q, UnitRules& rules,
                  std::vector<Sample>& out) {
  out.clear();
  const double vz = v.z();
  const double cx = v.x() / vz, cy = v.y() / vz, R = 1.0 / vz;
  const double c_len = std::hypot(cx, cy), phi_c = std::atan2(cy, cx);
  const bool isotropic = ax == ay;
  // rho^2 along the circle c + R (cos b, sin b), and its derivative in b.
  const double ix2 = 1.0 / (ax * ax), iy2 = 1.0 / (ay * ay);
  const double k0 = cx * cx * ix2 + cy * cy * iy2 + 0.5 * R * R * (ix2 + iy2);
  const Trig2 rho2{k0, 2.0 * R * cx * ix2, 2.0 * R * cy * iy2, 0.5 * R * R * (ix2 - iy2), 0.0};
  std::vector<double> crit;
  if (isotropic) {
    // rho^2 = |c + R (cos b, sin b)|^2 / a^2 is extreme towards and away from c.
    if (c_len > 0.0) crit = {phi_c, phi_c + kPi};
  } else {
    sign_changes(Trig2{0.0, rho2.b1, -rho2.a1, 2.0 * rho2.b2, -2.0 * rho2.a2}, crit);
  }
  double rho_min = std::numeric_limits<double>::infinity(), rho_max = 0.0;
  std::vector<double> breaks;
  for (double b : crit) {
    const double r = std::sqrt(std::max(rho2(b), 0.0));
    rho_min = std::min(rho_min, r);
    rho_max = std::max(rho_max, r);
    breaks.push_back(r);
  }
  if (crit.empty()) {  // rho^2 constant on the circle (v = +z and a_x = a_y)
    rho_min = rho_max = std::sqrt(std::max(rho2(0.0), 0.0));
    breaks.push_back(rho_min);
  }
  const double end = std::min(rho_max, std::sqrt(kLobeCutoffExponent));
  std::vector<Node> radial, ring;
  // Unit-width panels in rho: exp(-rho^2) rho over a unit interval is resolved to ~1e-12 by
  // the radial count; the study found narrower panels no better.
  append_panels(radial, panel_edges(end, 1.0, 1.0, breaks, end == rho_max), rules.get(q.radial));
  std::vector<double> roots;
  const auto emit = [&](double rho, double w_rho, const std::vector<Node>& nodes) {
    for (const Node& p : nodes) {
      const double px = ax * rho * std::cos(p.x), py = ay * rho * std::sin(p.x);
      const double inv = 1.0 / std::sqrt(1.0 + px * px + py * py);
      const Eigen::Vector3d h(px * inv, py * inv, inv);
      const double hv = h.dot(v);
      // |s|^2 = 4 (h.v)^2 |h|^2 - 4 (h.v)^2 + |v|^2 = 1 to rounding: no renormalisation.
      const Eigen::Vector3d s = 2.0 * hv * h - v;
      if (!(s.z() > 0.0) || !(hv > 0.0)) continue;  // an arc end, to rounding
      out.push_back({s, w_rho * p.w * s.z() / (kPi * hv * h.z())});
    }
  };
  const auto arc = [&](double lo, double hi, double rho, double w_rho) {
    ring_nodes(ring, rules, false, lo, hi, q.ward_full, q.ward_arc, Cluster::Both);
    emit(rho, w_rho, ring);
  };
  for (const Node& r : radial) {
    const double rho = r.x;
    const double w_rho = r.w * std::exp(-rho * rho) * rho;
    if (rho < rho_min) {
      ring_nodes(ring, rules, true, 0.0, 2.0 * kPi, q.ward_full, q.ward_arc, Cluster::None);
      emit(rho, w_rho, ring);
      continue;
    }
    if (isotropic) {
      // g = rho^2 a^2 - 2 rho a |c| cos(psi - phi_c) - 1 < 0: one arc around phi_c.
      const double x = (rho * rho * ax * ax - 1.0) / (2.0 * rho * ax * c_len);
      if (!(x < 1.0)) continue;
      const double beta = std::acos(std::max(x, -1.0));
      arc(phi_c - beta, phi_c + beta, rho, w_rho);
      continue;
    }
    const Trig2 g{0.5 * rho * rho * (ax * ax + ay * ay) - 1.0, -2.0 * rho * ax * cx,
                  -2.0 * rho * ay * cy, 0.5 * rho * rho * (ax * ax - ay * ay), 0.0};
    sign_changes(g, roots);
    if (roots.empty()) {
      if (g(0.0) < 0.0) {
        ring_nodes(ring, rules, true, 0.0, 2.0 * kPi, q.ward_full, q.ward_arc, Cluster::None);
        emit(rho, w_rho, ring);
      }
      continue;
    }
    // Each gap between consecutive roots (cyclically) lies wholly inside or outside the disk.
    const std::size_t n = roots.size();
    for (std::size_t k = 0; k < n; ++k) {
      const double lo = roots[k];
      const double hi = k + 1 < n ? roots[k + 1] : roots[0] + 2.0 * kPi;
      if (g(0.5 * (lo + hi)) < 0.0) arc(lo, hi, rho, w_rho);
    }
  }
}

// g += sum over samples of w y(s), light_order^2 entries.
void accumulate(int light_order, const std::vector<Sample>& samples, double* g) {
  const int n = sh::num_coeffs(light_order);
  double y[kMaxOperatorOrder * kMaxOperatorOrder];
  for (const Sample& smp : samples) {
    if (light_order <= sh::kFastMaxOrder) {
      sh::evaluate_fast(light_order, smp.s, y);
    } else {
      sh::evaluate(light_order, smp.s, y);
    }
    for (int j = 0; j < n; ++j) g[j] += smp.w * y[j];
  }
}

// g_j for a Lambert surface: (1/pi) integral over H of y_j s_z, the clamped-cosine zonal
// coefficients (host/core/sh_projection.h) on m = 0, the same for every v.
Eigen::VectorXd lambert_row(int light_order) {
  Eigen::VectorXd g = Eigen::VectorXd::Zero(sh::num_coeffs(light_order));
  const std::vector<double> z = sh::clamped_cosine_zonal(light_order);
  for (int l = 0; l < light_order; ++l) {
    g(sh::index(l, 0)) = z[static_cast<std::size_t>(l)] / kPi;
  }
  return g;
}

void light_samples(const Material& m, const Eigen::Vector3d& v, const Counts& q, UnitRules& rules,
                   std::vector<Sample>& out) {
  if (m.kind == Material::Kind::Phong) {
    phong_samples(m.exponent, v, q, rules, out);
  } else {
    ward_samples(m.alpha_x, m.alpha_y, v, q, rules, out);
  }
}

// The lobe's angular width, which sets the thickness of the horizon layer in z_v where the
// lobe is clipped: 1/sqrt(n) for Phong, about 2 alpha in s for Ward (s turns twice as fast as
// h), at most 1.
double angular_scale(const Material& m) {
  if (m.kind == Material::Kind::Phong) return 1.0 / std::sqrt(std::max(m.exponent, 1.0));
  if (m.kind == Material::Kind::Ward) return std::min(1.0, 2.0 * std::min(m.alpha_x, m.alpha_y));
  return 1.0;
}

// View-side nodes in z_v = cos theta_v on [0, 1], graded towards the horizon: edges at
// s/8, s/4, s/2, s, 2s, ... (s the angular scale, at most 1/2) up to 3/4, then 1. The layer where
// the lobe is clipped gets panels at its own scale and finer ones below it.
std::vector<Node> view_z_nodes(double scale, const Counts& q, UnitRules& rules) {
  std::vector<Edge> edges{{0.0, false}};
  for (double e = std::min(scale, 0.5) / 8.0; e < 0.75; e *= 2.0) edges.push_back({e, false});
  edges.push_back({1.0, false});
  std::vector<Node> out;
  append_panels(out, edges, rules.get(q.view_panel));
  return out;
}

// Signs of y_lm under the mirrors x -> -x (phi -> pi - phi) and y -> -y (phi -> -phi):
// cos(m phi) picks up (-1)^m and +1, sin(|m| phi) picks up -(-1)^|m| and -1.
int mirror_x_sign(int m) {
  const int p = (m < 0 ? -m : m) % 2 == 0 ? 1 : -1;
  return m >= 0 ? p : -p;
}
int mirror_y_sign(int m) { return m >= 0 ? 1 : -1; }

}  // namespace

namespace {

// The medium of "subsurface:PARAMS" (PARAMS without the layer).
Medium parse_medium(const std::string& spec, std::string_view params, double units_per_mm) {
  if (params.empty()) material_error(spec, "missing subsurface PRESET or coefficients");
  const bool named = std::isalpha(static_cast<unsigned char>(params.front())) != 0;
  if (named) return preset_medium(std::string(params), units_per_mm);
  if (units_per_mm != 1.0)
    throw InputError::value("scale", "converts a subsurface preset's mm^-1 coefficients; '" +
                                         spec + "' gives its coefficients in inverse scene units "
                                         "already (drop --scale, or use a preset)");
  std::vector<double> v;
  std::size_t at = 0;
  while (true) {
    const std::size_t comma = params.find(',', at);
    const std::string_view item = params.substr(at, comma == std::string_view::npos
                                                        ? std::string_view::npos
                                                        : comma - at);
    double x = 0;
    const auto [ptr, ec] = std::from_chars(item.data(), item.data() + item.size(), x);
    if (item.empty() || ec != std::errc() || ptr != item.data() + item.size() || !std::isfinite(x))
      material_error(spec, "subsurface parameter '" + std::string(item) +
                               "' is not a finite number");
    v.push_back(x);
    if (comma == std::string_view::npos) break;
    at = comma + 1;
  }
  Medium m;
  if (v.size() == 3) {
    m.sigma_s.setConstant(v[0]);
    m.sigma_a.setConstant(v[1]);
    m.eta = v[2];
  } else if (v.size() == 7) {
    m.sigma_s = Eigen::Vector3d(v[0], v[1], v[2]);
    m.sigma_a = Eigen::Vector3d(v[3], v[4], v[5]);
    m.eta = v[6];
  } else {
    material_error(spec, "subsurface takes a PRESET, 3 numbers (SIGMA_S,SIGMA_A,ETA) or 7 "
                         "(SR,SG,SB,AR,AG,AB,ETA), got " + std::to_string(v.size()) + " numbers");
  }
  validate_medium(m);
  return m;
}

}  // namespace

Material parse_material(const std::string& spec, const Eigen::Vector3f& albedo,
                        double units_per_mm) {
  if (!std::isfinite(units_per_mm) || units_per_mm <= 0)
    throw InputError::value("scale", "scene units per millimetre must be finite and > 0, got " +
                                         shortest(units_per_mm));
  if (spec.rfind("subsurface", 0) == 0 && (spec.size() == 10 || spec[10] == ':')) {
    const std::size_t plus = spec.find('+');
    const std::string head = spec.substr(0, plus);
    const std::string_view params =
        head.size() > 11 ? std::string_view(head).substr(11) : std::string_view();
    const Medium medium = parse_medium(spec, params, units_per_mm);
    const Eigen::Vector3f rd = total_diffuse_reflectance(medium).cast<float>();
    if (albedo != Eigen::Vector3f::Ones() && albedo != rd)
      throw InputError::value("albedo", "does not apply to a subsurface material: its "
                                        "reflectance follows from its coefficients");
    Material m;
    if (plus != std::string::npos) {
      const std::string layer = spec.substr(plus + 1);
      if (layer.rfind("phong", 0) != 0 && layer.rfind("ward", 0) != 0)
        material_error(spec, "a subsurface layer is +phong:EXPONENT or +ward:..., got '+" +
                                 layer + "'");
      m = parse_material(layer, Eigen::Vector3f::Ones());
    }
    m.albedo = rd;
    m.medium = medium;
    return m;
  }
  for (int c = 0; c < 3; ++c) {
    const float a = albedo(c);
    if (!(a >= 0.0f && a <= 1.0f)) {
      throw InputError::value("albedo",
                              "each component must be in [0, 1], got " + std::to_string(a));
    }
  }
  Material m;
  m.albedo = albedo;
  if (spec.empty()) material_error(spec, "empty");
  const std::size_t colon = spec.find(':');
  const std::string name = spec.substr(0, colon);
  const bool has_params = colon != std::string::npos;
  const std::string_view params =
      has_params ? std::string_view(spec).substr(colon + 1) : std::string_view();
  if (name == "lambert") {
    if (has_params) material_error(spec, "lambert takes no parameter");
    m.kind = Material::Kind::Lambert;
    return m;
  }
  if (name == "phong") {
    if (!has_params) material_error(spec, "missing phong EXPONENT");
    if (params.find(',') != std::string_view::npos) {
      material_error(spec, "phong takes one parameter, the EXPONENT");
    }
    m.kind = Material::Kind::Phong;
    // Zero is refused although the formula allows it: phong:0 is not Lambert (the lobe is
    // still cut at r . s = 0), so a user asking for it almost certainly meant "lambert".
    m.exponent = parse_parameter(spec, params, "phong EXPONENT", 0.0, kMaxPhongExponent);
    return m;
  }
  if (name == "ward") {
    if (!has_params) material_error(spec, "missing ward ALPHA");
    m.kind = Material::Kind::Ward;
    const std::size_t comma = params.find(',');
    if (comma == std::string_view::npos) {
      m.alpha_x = m.alpha_y =
          parse_parameter(spec, params, "ward ALPHA", kMinWardAlpha, kMaxWardAlpha);
      return m;
    }
    const std::string_view rest = params.substr(comma + 1);
    if (rest.find(',') != std::string_view::npos) {
      material_error(spec, "ward takes one or two parameters");
    }
    m.alpha_x = parse_parameter(spec, params.substr(0, comma), "ward ALPHA_X", kMinWardAlpha,
                                kMaxWardAlpha);
    m.alpha_y = parse_parameter(spec, rest, "ward ALPHA_Y", kMinWardAlpha, kMaxWardAlpha);
    return m;
  }
  material_error(spec, "unknown material '" + name + "'");
}

std::string to_string(const Material& material) {
  if (material.medium) {
    const Medium& m = *material.medium;
    std::string out = "subsurface:";
    const auto grey = [](const Eigen::Vector3d& x) { return x[0] == x[1] && x[1] == x[2]; };
    if (grey(m.sigma_s) && grey(m.sigma_a)) {
      out += shortest(m.sigma_s[0]) + "," + shortest(m.sigma_a[0]);
    } else {
      for (int c = 0; c < 3; ++c) out += shortest(m.sigma_s[c]) + ",";
      for (int c = 0; c < 3; ++c) out += shortest(m.sigma_a[c]) + (c < 2 ? "," : "");
    }
    out += "," + shortest(m.eta);
    if (material.kind != Material::Kind::Lambert) {
      Material layer = material;
      layer.medium.reset();
      out += "+" + to_string(layer);
    }
    return out;
  }
  switch (material.kind) {
    case Material::Kind::Lambert: return "lambert";
    case Material::Kind::Phong: return "phong:" + shortest(material.exponent);
    case Material::Kind::Ward:
      if (material.alpha_x == material.alpha_y) return "ward:" + shortest(material.alpha_x);
      return "ward:" + shortest(material.alpha_x) + "," + shortest(material.alpha_y);
  }
  return "unknown";
}

double brdf(const Material& material, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  check_material(material, "brdf");
  check_unit(v, "brdf");
  check_unit(s, "brdf");
  if (!(v.z() > 0.0) || !(s.z() > 0.0)) return 0.0;
  switch (material.kind) {
    case Material::Kind::Lambert: return 1.0 / kPi;
    case Material::Kind::Phong: {
      const double c = -v.x() * s.x() - v.y() * s.y() + v.z() * s.z();  // r(v) . s
      if (!(c > 0.0)) return 0.0;
      const double n = material.exponent;
      return (n + 2.0) / (2.0 * kPi) * std::pow(c, n);
    }
    case Material::Kind::Ward: {
      const Eigen::Vector3d h = v + s;  // unnormalised half vector, h_z > 0
      const double hz = h.z();
      const double px = h.x() / (hz * material.alpha_x), py = h.y() / (hz * material.alpha_y);
      const double e = px * px + py * py;
      // exp(-e) is 0 in double beyond e ~ 745; returning first also avoids inf * 0 when h_z
      // is tiny (both directions grazing, far from the lobe).
      if (!(e < 745.0)) return 0.0;
      return h.squaredNorm() / (kPi * material.alpha_x * material.alpha_y * hz * hz * hz * hz) *
             std::exp(-e);
    }
  }
  return 0.0;
}

Projection parse_projection(const std::string& name) {
  if (name == "ls") return Projection::LeastSquares;
  if (name == "plain") return Projection::Plain;
  if (name == "odd") return Projection::Odd;
  if (name == "even") return Projection::Even;
  throw InputError::value("projection",
                          "unknown projection '" + name + "' (accepted: ls, plain, odd, even)");
}

const char* to_string(Projection projection) {
  switch (projection) {
    case Projection::LeastSquares: return "ls";
    case Projection::Plain: return "plain";
    case Projection::Odd: return "odd";
    case Projection::Even: return "even";
  }
  return "unknown";
}

Eigen::MatrixXd projection_operator(Projection projection, int order, double eigen_floor) {
  if (order < 1 || order > sh::kMaxOrder) {
    throw std::invalid_argument("projection_operator: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(sh::kMaxOrder) + "]");
  }
  if (!(eigen_floor >= 0.0 && eigen_floor < 1.0)) {
    throw std::invalid_argument("projection_operator: eigen_floor must be in [0, 1), got " +
                                std::to_string(eigen_floor));
  }
  const int n = sh::num_coeffs(order);
  switch (projection) {
    case Projection::Plain: return Eigen::MatrixXd::Identity(n, n);
    case Projection::Odd:
    case Projection::Even: {
      // f extended by f(x, y, -z) = -/+ f(x, y, z), and y_lm(x, y, -z) = (-1)^(l+m) y_lm(x, y, z):
      // the lower half adds -/+ (-1)^(l+|m|) b_j to the upper half's b_j.
      const int keep = projection == Projection::Odd ? 1 : 0;
      Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n, n);
      for (int l = 0; l < order; ++l) {
        for (int m = -l; m <= l; ++m) {
          if ((l + (m < 0 ? -m : m)) % 2 == keep) P(sh::index(l, m), sh::index(l, m)) = 2.0;
        }
      }
      return P;
    }
    case Projection::LeastSquares: {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sh::hemisphere_gram(order));
      PRT_CHECK(eig.info() == Eigen::Success);
      // An exact zero floor on an eigenvalue that rounds to <= 0 would divide by zero: the
      // smallest positive double keeps the result finite (and shows the blow-up in tests).
      const double floor = std::max(eigen_floor, std::numeric_limits<double>::min());
      const Eigen::VectorXd inv =
          eig.eigenvalues().unaryExpr([floor](double l) { return 1.0 / std::max(l, floor); });
      return eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
    }
  }
  throw std::invalid_argument("projection_operator: unknown projection");
}

Eigen::VectorXd brdf_light_row(const Material& material, const Eigen::Vector3d& v, int light_order,
                               int refinement) {
  check_material(material, "brdf_light_row");
  check_order(light_order, "light order", "brdf_light_row");
  check_unit(v, "brdf_light_row");
  check_refinement(refinement, "brdf_light_row");
  const int n = sh::num_coeffs(light_order);
  if (!(v.z() > 0.0)) return Eigen::VectorXd::Zero(n);
  if (material.kind == Material::Kind::Lambert) return lambert_row(light_order);
  const Counts q = counts_for(material, 1, light_order, refinement);
  UnitRules rules;
  std::vector<Sample> samples;
  light_samples(material, v, q, rules, samples);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  accumulate(light_order, samples, g.data());
  return g;
}

Eigen::MatrixXd brdf_operator(const Material& material, int exit_order, int light_order,
                              int refinement) {
  check_material(material, "brdf_operator");
  check_order(exit_order, "exit order", "brdf_operator");
  check_order(light_order, "light order", "brdf_operator");
  check_refinement(refinement, "brdf_operator");
  const int nr = sh::num_coeffs(exit_order), nl = sh::num_coeffs(light_order);

  if (material.kind == Material::Kind::Lambert) {
    // B_ij = (integral over H of y_i) g_j with g the same for every v, and
    // integral over H of y_i = sqrt(4 pi) integral over H of y_i y_0 = sqrt(4 pi) A_i0.
    const Eigen::MatrixXd A = sh::hemisphere_gram(exit_order);
    return std::sqrt(4.0 * kPi) * A.col(0) * lambert_row(light_order).transpose();
  }

  const Counts q = counts_for(material, exit_order, light_order, refinement);
  UnitRules rules;
  const std::vector<Node> zs = view_z_nodes(angular_scale(material), q, rules);
  std::vector<Sample> samples;
  std::vector<double> g(static_cast<std::size_t>(nl));
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(nr, nl);

  if (material.kind == Material::Kind::Phong || material.alpha_x == material.alpha_y) {
    // Isotropic: g(R_z(phi) v) = D(phi) g(v), D the SH rotation about z, so only views in the
    // xz-plane are integrated, where g_(l,m) = 0 for m < 0 (the mirror y -> -y). The azimuthal
    // integral of y_i D is then in closed form: B couples only equal m, and
    //   B_(l,m),(l',m) = B_(l,-m),(l',-m) = c_m integral_0^1 Pbar_l^|m|(z) g_(l',|m|)(z) dz
    // with c_0 = 2 pi and c_m = sqrt(2) pi (y_lm = sqrt(2) Pbar cos m phi, cos^2 integrates to pi).
    std::vector<double> pbar(static_cast<std::size_t>(sh::num_legendre(exit_order)));
    for (const Node& z : zs) {
      const Eigen::Vector3d v(std::sqrt((1.0 - z.x) * (1.0 + z.x)), 0.0, z.x);
      light_samples(material, v, q, rules, samples);
      std::fill(g.begin(), g.end(), 0.0);
      accumulate(light_order, samples, g.data());
      sh::legendre(exit_order, z.x, pbar.data());
      for (int m = 0; m < std::min(exit_order, light_order); ++m) {
        const double cm = m == 0 ? 2.0 * kPi : std::sqrt(2.0) * kPi;
        for (int l = m; l < exit_order; ++l) {
          const double pw = z.w * cm * pbar[static_cast<std::size_t>(sh::legendre_index(l, m))];
          for (int lp = m; lp < light_order; ++lp) {
            const double value = pw * g[static_cast<std::size_t>(sh::index(lp, m))];
            B(sh::index(l, m), sh::index(lp, m)) += value;
            if (m > 0) B(sh::index(l, -m), sh::index(lp, -m)) += value;
          }
        }
      }
    }
    return B;
  }

  // Anisotropic Ward: f is unchanged when the mirror x -> -x (or y -> -y) is applied to both
  // directions, so g_j(M v) = sign_j(M) g_j(v), and over a view and its three mirror images
  // y_i g_j sums to 4 y_i g_j where i and j have the same signs under both mirrors, else to 0.
  // The azimuths (k + 1/2) 2 pi / N with N % 4 == 0 map onto themselves under both mirrors,
  // so only the first quadrant's N / 4 are integrated.
  std::vector<double> yv(static_cast<std::size_t>(nr));
  Eigen::MatrixXd Bq = Eigen::MatrixXd::Zero(nr, nl);
  const int n_phi = q.view_phi;
  for (const Node& z : zs) {
    const double rxy = std::sqrt((1.0 - z.x) * (1.0 + z.x));
    for (int k = 0; k < n_phi / 4; ++k) {
      const double phi = 2.0 * kPi * (k + 0.5) / n_phi;
      const Eigen::Vector3d v(rxy * std::cos(phi), rxy * std::sin(phi), z.x);
      light_samples(material, v, q, rules, samples);
      std::fill(g.begin(), g.end(), 0.0);
      accumulate(light_order, samples, g.data());
      sh::evaluate(exit_order, v, yv.data());
      const double w = z.w * 2.0 * kPi / n_phi;
      for (int i = 0; i < nr; ++i) {
        const double wy = w * yv[static_cast<std::size_t>(i)];
        for (int j = 0; j < nl; ++j) Bq(i, j) += wy * g[static_cast<std::size_t>(j)];
      }
    }
  }
  for (int li = 0; li < exit_order; ++li) {
    for (int mi = -li; mi <= li; ++mi) {
      for (int lj = 0; lj < light_order; ++lj) {
        for (int mj = -lj; mj <= lj; ++mj) {
          if (mirror_x_sign(mi) == mirror_x_sign(mj) && mirror_y_sign(mi) == mirror_y_sign(mj)) {
            const int i = sh::index(li, mi), j = sh::index(lj, mj);
            B(i, j) = 4.0 * Bq(i, j);
          }
        }
      }
    }
  }
  return B;
}

Eigen::MatrixXd local_operator(const Material& material, int exit_order, int light_order,
                               Projection projection, double eigen_floor) {
  const Eigen::MatrixXd B = brdf_operator(material, exit_order, light_order);
  return projection_operator(projection, exit_order, eigen_floor) * B *
         projection_operator(projection, light_order, eigen_floor);
}

LeastSquaresStability least_squares_stability(int order, double eigen_floor) {
  const Eigen::MatrixXd P = projection_operator(Projection::LeastSquares, order, eigen_floor);
  const Eigen::MatrixXd A = sh::hemisphere_gram(order);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(A, Eigen::EigenvaluesOnly);
  PRT_CHECK(eig.info() == Eigen::Success);
  LeastSquaresStability r;
  r.order = order;
  r.condition_number = sh::condition_number(A);
  r.min_eigenvalue = eig.eigenvalues().minCoeff();
  for (Eigen::Index k = 0; k < eig.eigenvalues().size(); ++k) {
    r.floored += eig.eigenvalues()(k) < eigen_floor;
  }
  // P is symmetric by construction (V D V^T); symmetrise the rounding before the solvers.
  const Eigen::MatrixXd Ps = 0.5 * (P + P.transpose());
  r.amplification = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Ps, Eigen::EigenvaluesOnly)
                        .eigenvalues()
                        .cwiseAbs()
                        .maxCoeff();
  const Eigen::MatrixXd PAP = Ps * A * Ps;
  r.hemisphere_amplification =
      std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(
                                  0.5 * (PAP + PAP.transpose()), Eigen::EigenvaluesOnly)
                                  .eigenvalues()
                                  .maxCoeff()));
  std::mt19937 rng(1);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Index n = A.rows();
  for (int t = 0; t < 8; ++t) {
    Eigen::VectorXd c(n);
    for (Eigen::Index i = 0; i < n; ++i) c(i) = normal(rng);
    const Eigen::VectorXd e = P * (A * c) - c;
    r.round_trip_error = std::max(r.round_trip_error, std::sqrt(e.dot(A * e) / c.dot(A * c)));
  }
  return r;
}

namespace {

void check_sh_order(int order, const char* where) {
  if (order < 1 || order > sh::kMaxOrder) {
    throw std::invalid_argument(std::string(where) + ": order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(sh::kMaxOrder) + "]");
  }
}

// Fraction of the normalised Phong lobe's energy in bands >= order (see the header).
double phong_energy_above(double n, int order) {
  const std::vector<double> z = sh::phong_lobe_zonal(order, n);
  double below = 0.0;
  for (double zl : z) below += zl * zl;
  const double total = (n + 1.0) * (n + 1.0) / (2.0 * std::numbers::pi * (2.0 * n + 1.0));
  // Rounding can put `below` a few ulps above `total` for a lobe the order holds exactly.
  return std::clamp(1.0 - below / total, 0.0, 1.0);
}

// The Phong exponent at which phong_energy_above(n, order) equals kLobeWarnEnergyFraction (it
// rises monotonically with n), or 0 when even n = 0 is above it (order 1). Bisection in log n
// over [1e-3, 1e7], 60 halvings: far finer than the one significant digit printed.
double threshold_exponent(int order) {
  if (phong_energy_above(0.0, order) > kLobeWarnEnergyFraction) return 0.0;
  double lo = std::log(1e-3), hi = std::log(1e7);
  if (phong_energy_above(std::exp(hi), order) <= kLobeWarnEnergyFraction) return std::exp(hi);
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (phong_energy_above(std::exp(mid), order) > kLobeWarnEnergyFraction ? hi : lo) = mid;
  }
  return std::exp(lo);
}

std::string two_digits(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2g", v);
  return buf;
}

}  // namespace

double lobe_equivalent_exponent(const Material& material) {
  check_material(material, "lobe_equivalent_exponent");
  switch (material.kind) {
    case Material::Kind::Lambert: return 0.0;
    case Material::Kind::Phong: return material.exponent;
    case Material::Kind::Ward: {
      const double a = std::min(material.alpha_x, material.alpha_y);
      return 1.0 / (2.0 * a * a);
    }
  }
  throw std::invalid_argument("lobe_equivalent_exponent: unknown material kind");
}

double lobe_width(const Material& material) {
  const double n = lobe_equivalent_exponent(material);
  if (material.kind == Material::Kind::Lambert || n <= 0.0) {
    return std::numeric_limits<double>::infinity();
  }
  return 1.0 / std::sqrt(n);
}

double lobe_energy_above(const Material& material, int order) {
  check_sh_order(order, "lobe_energy_above");
  if (material.kind == Material::Kind::Lambert) {
    check_material(material, "lobe_energy_above");
    return 0.0;
  }
  return phong_energy_above(lobe_equivalent_exponent(material), order);
}

std::string lobe_resolution_warning(const Material& material, int exit_order, int light_order) {
  check_sh_order(exit_order, "lobe_resolution_warning");
  check_sh_order(light_order, "lobe_resolution_warning");
  const int order = std::min(exit_order, light_order);
  const double lost = lobe_energy_above(material, order);
  if (lost <= kLobeWarnEnergyFraction) return "";
  const double n_star = threshold_exponent(order);
  const std::string resolves = n_star > 0.0
                                   ? "resolves ~" + two_digits(1.0 / std::sqrt(n_star)) + " rad"
                                   : "keeps only the lobe's mean";
  char pct[16];
  std::snprintf(pct, sizeof pct, "%.3g%%", 100.0 * lost);
  return to_string(material) + " has a lobe ~" + two_digits(lobe_width(material)) +
         " rad wide; order " + std::to_string(order) + " (exit " + std::to_string(exit_order) +
         ", light " + std::to_string(light_order) + ") " + resolves +
         ": the highlight will be blurred to the order's width (" + pct +
         " of the lobe's energy in bands >= " + std::to_string(order) + ")";
}

}  // namespace prt
