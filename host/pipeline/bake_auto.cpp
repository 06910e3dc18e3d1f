#include "host/pipeline/bake_auto.h"

#include "host/pipeline/measure.h"
#include "host/pipeline/truncation_probe.h"
#include "host/lighting/env_distribution.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/mesh/mesh_convexity.h"
#include "host/mesh/mesh_scale.h"
#include "host/rays/ray_caster.h"
#include "host/core/sampling.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "render/cpu/renderer_limits.h"

namespace prt::pipeline {
namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

// The mesh's frame at vertex v (tangent, bitangent, normal), as the pilots cast from it.
Frame mesh_frame(const Mesh& mesh, std::size_t v) {
  Frame f;
  f.col(0) = mesh.tangents[v];
  f.col(1) = mesh.bitangents[v];
  f.col(2) = mesh.normals[v];
  return f;
}

// The pilot: K vertices spread over the mesh by index, kAutoPilotRays directions of the bake's
// own point set each, and which of them are blocked.
struct Pilot {
  std::size_t K = 0;
  std::vector<Eigen::Vector3f> pos, nrm, spawn_err;
  std::vector<Frame> frames;
  std::vector<Eigen::Vector3f> dirs;
  std::vector<std::uint8_t> visible;
  double blocked_fraction = 0;
};

Pilot cast_pilot(const Mesh& mesh, const RayCaster& caster, bool glossy, std::uint64_t seed) {
  Pilot p;
  const std::size_t V = mesh.positions.size();
  p.K = std::min(V, kAutoPilotVertices);
  for (std::size_t i = 0; i < p.K; ++i) {
    const std::size_t v = p.K == V ? i : (i * V) / p.K;
    p.pos.push_back(mesh.positions[v]);
    p.nrm.push_back(mesh.normals[v]);
    p.spawn_err.push_back(caster.vertex_errors()[v]);
    p.frames.push_back(mesh_frame(mesh, v));
  }
  p.dirs = glossy ? uniform_hemisphere_samples(kAutoPilotRays, seed)
                  : cosine_hemisphere_samples(kAutoPilotRays, seed);
  p.visible.assign(p.K * p.dirs.size(), 1);
  caster.vertex_visibility(p.pos, p.nrm, p.spawn_err, p.frames, 0, p.K, p.dirs, p.visible.data());
  std::size_t blocked = 0;
  for (std::uint8_t v : p.visible) blocked += v ? 0 : 1;
  p.blocked_fraction = static_cast<double>(blocked) /
                       static_cast<double>(std::max<std::size_t>(1, p.visible.size()));
  return p;
}

// The direct term's integrand at one pilot direction: the lighting's luminance at the global
// direction, for glossy materials through the normal-view BRDF and cosine (uniform density).
class DirectIntegrand {
 public:
  DirectIntegrand(const lighting::Lighting& light, int order, const Material& m, bool glossy)
      : light_(light),
        order_(order),
        n_l_(order * order),
        m_(m),
        glossy_(glossy),
        y_(static_cast<std::size_t>(n_l_)) {}
  double operator()(const Frame& frame, const Eigen::Vector3f& dir) {
    const Eigen::Vector3d local = dir.cast<double>().normalized();
    const Eigen::Vector3d s = (frame.cast<double>() * local).normalized();
    sh::evaluate(order_, s, y_.data());
    double lum = 0;
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < n_l_; ++j)
        lum += y_[static_cast<std::size_t>(j)] *
               light_.rgb[static_cast<std::size_t>(c * n_l_ + j)] / 3.0;
    if (glossy_)
      lum *= brdf(m_, Eigen::Vector3d::UnitZ(), local) * local.z() * 2 * std::numbers::pi;
    return lum;
  }

 private:
  const lighting::Lighting& light_;
  int order_, n_l_;
  const Material& m_;
  bool glossy_;
  std::vector<double> y_;
};

// The plan, one choice per step, in the order of bake_auto.h.
class AutoPlanner {
 public:
  AutoPlanner(const Mesh& mesh, const BakeOptions& base, double target,
              const lighting::Environment& env, bool per_vertex, sh::Window window)
      : mesh_(mesh),
        base_(base),
        target_(target),
        share_(target / 2),
        env_(env),
        per_vertex_(per_vertex),
        window_(window),
        m_(base.material),
        glossy_(m_.kind != Material::Kind::Lambert),
        caster_(mesh) {
    plan_.options = base;
  }
  AutoPlan plan() {
    choose_kind();
    pilot_ = cast_pilot(mesh_, caster_, glossy_, base_.seed);
    plan_.pilot_rays = pilot_.K * pilot_.dirs.size();
    choose_shadows();
    choose_orders();
    choose_bounces();
    choose_rays();
    finish();
    return plan_;
  }

 private:
  void choose_kind();
  void choose_shadows();
  void choose_orders();
  void choose_bounces();
  std::vector<double> estimates(int count, DirectIntegrand& integrand);
  void choose_rays();
  void choose_vertex_rays(DirectIntegrand& integrand, const std::vector<double>& e16,
                          const std::vector<double>& e64, const std::vector<double>& e256,
                          double alpha, const std::string& uniform_reason);
  void finish();

  const Mesh& mesh_;
  const BakeOptions& base_;
  const double target_, share_;
  const lighting::Environment& env_;
  const bool per_vertex_;
  const sh::Window window_;
  const Material& m_;
  const bool glossy_;
  const RayCaster caster_;
  AutoPlan plan_;
  BakeOptions& o_ = plan_.options;
  Pilot pilot_;
  double err64_ = 0, alpha_ = 1;  // the rays' convergence (choose_rays)
};

void AutoPlanner::choose_kind() {
  o_.kind = glossy_ ? TransferKind::Exit : TransferKind::Diffuse;
  plan_.choices.push_back(
      {"--kind", to_string(o_.kind),
       glossy_ ? "the material " + to_string(m_) +
                     " is glossy: its exit radiance depends on the "
                     "view, so exit matrices"
               : std::string("Lambert: the exit radiance does not depend on the view, so one "
                             "transfer vector per vertex (no matrices)")});
}

// Shadows off only when proven unnecessary (host/mesh/mesh_convexity.h): a pilot that sees no
// blocked ray proves nothing (it misses a small dent, or a small object over the mesh).
void AutoPlanner::choose_shadows() {
  const SelfShadowProof proof = prove_no_self_shadowing(mesh_);
  o_.shadows = !proof.proven;
  const std::string pilot_seen =
      fmt("%.3g of the pilot's rays are blocked", pilot_.blocked_fraction) + " (" +
      std::to_string(pilot_.K) + " vertices x " + std::to_string(pilot_.dirs.size()) + " rays)";
  plan_.choices.push_back(
      {"--shadows", o_.shadows ? "on" : "off",
       o_.shadows ? "the mesh is not proven shadow-free (" + proof.reason + "); " + pilot_seen
                  : "proven: " + proof.reason + ", so no shadow rays"});
}

// Orders: measured, not predicted. The truncation probe (host/pipeline/truncation_probe.h)
// gives, on sample (vertex, view) pairs chosen as prt reference chooses them, the error of
// converged transfer at every light order (and exit order) up to the caps, under this map with
// its shadows. The cheapest orders within the truncation share are kept; when none is, the
// orders with the least error, and the shares of sampling and compression shrink so that the
// parts still add (in quadrature) to at most E, or a warning says E is out of reach.
void AutoPlanner::choose_orders() {
  const int max_light = glossy_ ? kAutoMaxMatrixLightOrder : kAutoMaxVectorLightOrder;
  const int max_exit = glossy_ ? gl::kMaxExitOrder : 1;
  const Samples probe_at =
      pick_samples(mesh_, glossy_ ? kAutoProbeVerticesMatrix : kAutoProbeVertices, glossy_,
                   base_.seed + 101, o_.up);
  const lighting::Lighting probe_light = lighting::environment_lighting(env_, max_light);
  const Eigen::MatrixX3d env_sh = lighting_coefficients(probe_light);
  // A map is read by texel, as its SH projection reads it (host/core/sh_projection.h pixel
  // cells): L - L_n is then exactly the residual of the projection, and the importance density
  // is exactly proportional to the luminance in each texel, so a sun's samples carry almost
  // equal weights. The built-in sky is its analytic function.
  const Environment probe_env = env_.builtin
                                    ? reference_environment(env_)
                                    : equirect_environment(env_.map, EquirectFilter::kNearest);
  TruncationProbeOptions po;
  po.material = m_;
  po.projection = base_.projection;
  po.shadows = o_.shadows;
  po.max_light_order = max_light;
  po.max_exit_order = max_exit;
  po.samples = glossy_ ? kAutoProbeSamplesMatrix : kAutoProbeSamples;
  po.seed = base_.seed;
  po.window = window_;
  po.env_to_world = lighting::up_rotation(o_.up);
  po.exact_map = env_.builtin ? nullptr : &env_.map;
  const TruncationProbe probe =
      probe_truncation(mesh_, probe_at.vertices, probe_at.views, probe_env, env_sh, po);
  plan_.pilot_rays += probe.rays;
  plan_.probe_seconds = probe.seconds;
  int light = max_light, exit = max_exit;
  // The truncation of a small bright light oscillates with the order (a band can add or
  // cancel), so a low figure at one order between higher ones is luck of the sample, not a
  // property of the map: each order is credited with the largest estimate at any order at or
  // above it (n' >= n, e' >= e), which falls with the order. The choice is made on the larger
  // of that and the probe's upper bound at the order itself (what it can certify), the
  // prediction on the estimate.
  std::vector<double> tr_est(probe.error.size()), ub(probe.error.size()),
      central(probe.error.size());
  for (int n = max_light; n >= 1; --n)
    for (int e = max_exit; e >= 1; --e) {
      const std::size_t i = probe.index(n, e);
      tr_est[i] = probe.at(n, e);
      if (n < max_light) tr_est[i] = std::max(tr_est[i], tr_est[probe.index(n + 1, e)]);
      if (e < max_exit) tr_est[i] = std::max(tr_est[i], tr_est[probe.index(n, e + 1)]);
      ub[i] = std::max(tr_est[i], probe.upper(n, e));
      central[i] = std::max(tr_est[i], probe.expected(n, e));
    }
  double cheapest = -1, best_err = ub[probe.index(max_light, max_exit)];
  double least_cost = double(max_light * max_light) * double(max_exit * max_exit);
  // (ub is not monotone in the order: the least is searched over all of them.)
  bool meets = false;
  for (int n = 1; n <= max_light; ++n)
    for (int e = 1; e <= max_exit; ++e) {
      const double err = ub[probe.index(n, e)], cost = double(n * n) * double(e * e);
      if (err <= share_ && (!meets || cost < cheapest)) {
        meets = true, cheapest = cost, light = n, exit = e;
      }
      // Else the least error, the cheapest orders among equal ones (the plateau of the maxima).
      if (!meets && (err < best_err || (err == best_err && cost < least_cost)))
        best_err = err, least_cost = cost, light = n, exit = e;
    }
  if (light < 2) light = 2;
  // The prediction takes the estimate plus one deviation (kProbeExpectedSigmas): near the
  // probe's resolution the estimate alone can fall to 0 where the reference still measures
  // the truncation, and the bound is a margin for the choice, not a prediction.
  plan_.truncation_estimate = tr_est[probe.index(light, exit)];
  const double certified = ub[probe.index(light, exit)];
  plan_.truncation_bound = certified;
  plan_.truncation_error = central[probe.index(light, exit)];
  plan_.probe_noise = probe.relative_noise;
  // The other parts' shares: E/2 each when the truncation fits its share; else what is left of
  // E^2, split between them, or E/2 each when nothing is left (the warning below).
  double rest = share_;
  if (!meets) {
    const double left = target_ * target_ - certified * certified;
    rest = left > 0 ? std::sqrt(left / 2) : share_;
    plan_.warnings.push_back(
        fmt("the orders' truncation cannot be shown within its share E/2 = %.3g: at the caps "
            "(light order %.0f",
            share_, light) +
        (glossy_ ? fmt(", exit order %.0f", exit) : std::string()) +
        fmt(") the probe measures %.3g, at most %.3g", plan_.truncation_estimate, certified) +
        (left > 0 ? fmt("; sampling and compression get %.3g each instead", rest)
                  : fmt("; the target %.3g cannot be met under this map", target_)));
  }
  plan_.sampling_share = rest;
  plan_.compression_share = rest;
  o_.order = light;
  auto table = [&](int e) {
    std::string t;
    for (int n = 1; n <= max_light; ++n)
      t += (n > 1 ? ", " : "") + std::to_string(n) + ": " + fmt("%.3g", probe.at(n, e));
    return t;
  };
  plan_.choices.push_back(
      {"--order", std::to_string(o_.order),
       std::string(meets ? "the cheapest orders whose truncation "
                         : "the orders whose truncation ") +
           fmt("%.3g (at most %.3g) is ", plan_.truncation_estimate, certified) +
           (meets ? fmt("within E/2 = %.3g", share_) : fmt("least (above E/2 = %.3g)", share_)) +
           ", measured on " + std::to_string(probe_at.vertices.size()) + " vertices x " +
           std::to_string(po.samples) + " directions under " + env_.name +
           (o_.shadows ? " with their shadows" : "") +
           (window_ != sh::Window::None
                ? std::string(", the light under the ") + sh::to_string(window_) + " window"
                : std::string()) +
           fmt(" (probe noise %.2g); error by light order", probe.relative_noise) +
           (glossy_ ? fmt(" at exit order %.0f", exit) : std::string()) + ": " + table(exit)});
  if (!glossy_) return;
  o_.exit_order = exit;
  std::string by_exit;
  for (int e = 1; e <= max_exit; ++e)
    by_exit += (e > 1 ? ", " : "") + std::to_string(e) + ": " + fmt("%.3g", probe.at(light, e));
  plan_.choices.push_back(
      {"--exit-order", std::to_string(o_.exit_order),
       "measured with the light order (renderer's cap " + std::to_string(gl::kMaxExitOrder) +
           "); error by exit order at light order " + std::to_string(light) + ": " + by_exit +
           (lobe_energy_above(m_, o_.exit_order) > kLobeWarnEnergyFraction
                ? fmt("; the lobe itself keeps %.2g of its energy beyond it (blurred "
                      "highlight, see the warning)",
                      lobe_energy_above(m_, o_.exit_order))
                : std::string())});
}

void AutoPlanner::choose_bounces() {
  const double albedo = std::max({m_.albedo.x(), m_.albedo.y(), m_.albedo.z()});
  const double blocked_fraction = pilot_.blocked_fraction;
  int bounces = 0;
  while (o_.shadows && bounces < 3 && std::pow(albedo * blocked_fraction, bounces + 1) > share_)
    ++bounces;
  o_.bounces = bounces;
  plan_.choices.push_back(
      {"--bounces", std::to_string(bounces),
       !o_.shadows ? std::string("nothing to bounce off (proven: no ray hits the mesh)")
                   : fmt("bounce %.0f would add at most (albedo %.2g x blocked %.3g)^b",
                         bounces + 1, albedo, blocked_fraction) +
                         fmt(" = %.2g of the light, below E/2 = %.2g",
                             std::pow(albedo * blocked_fraction, bounces + 1), share_)});
}

// Per pilot vertex, the direct term's estimate with `count` directions of the bake's point set.
std::vector<double> AutoPlanner::estimates(int count, DirectIntegrand& integrand) {
  const std::size_t K = pilot_.K;
  // The 64-direction set is the one the blocked fraction was measured with: reuse its rays
  // (with shadows off none was blocked, so every set is all visible).
  const bool cast = count != kAutoPilotRays;
  const std::vector<Eigen::Vector3f> d = !cast     ? pilot_.dirs
                                         : glossy_ ? uniform_hemisphere_samples(count, base_.seed)
                                                   : cosine_hemisphere_samples(count, base_.seed);
  std::vector<std::uint8_t> vis =
      cast ? std::vector<std::uint8_t>(K * d.size(), 1) : pilot_.visible;
  if (cast && o_.shadows) {
    caster_.vertex_visibility(pilot_.pos, pilot_.nrm, pilot_.spawn_err, pilot_.frames, 0, K, d,
                              vis.data());
    plan_.pilot_rays += K * d.size();
  }
  std::vector<double> est(K, 0.0);
  for (std::size_t i = 0; i < K; ++i) {
    double sum = 0;
    for (std::size_t k = 0; k < d.size(); ++k) {
      if (!vis[i * d.size() + k]) continue;
      sum += integrand(pilot_.frames[i], d[k]);
    }
    est[i] = sum / static_cast<double>(d.size());
  }
  return est;
}

// Rays from the measured convergence of the bake's own sampling: per pilot vertex, the direct
// term's estimate (radiance under the chosen lighting, cosine-weighted point sets for vectors,
// uniform ones for matrices, as the bake draws them) with 16, 64 and 256 directions. e(S) = RMS
// over vertices of (estimate_S - estimate_256) relative to the RMS estimate; the bake's point
// sets are stratified, so e falls faster than 1/sqrt(S): the rate alpha is fitted from
// e(16) / e(64) (clamped to [0.5, 1.5]) and S solves e(64) (S / 64)^-alpha = E/2.
void AutoPlanner::choose_rays() {
  const lighting::Lighting light_sh = lighting::scene_lighting(env_, o_.order, o_.up, window_);
  DirectIntegrand integrand(light_sh, o_.order, m_, glossy_);
  const std::vector<double> e16 = estimates(16, integrand), e64 = estimates(64, integrand),
                            e256 = estimates(256, integrand);
  auto rel = [&](const std::vector<double>& a) {
    double num = 0, den = 0;
    for (std::size_t i = 0; i < pilot_.K; ++i) {
      num += (a[i] - e256[i]) * (a[i] - e256[i]);
      den += e256[i] * e256[i];
    }
    return den > 0 ? std::sqrt(num / den) : 0.0;
  };
  const double err16 = rel(e16), err64 = rel(e64);
  const double alpha =
      err64 > 0 && err16 > 0 ? std::clamp(std::log(err16 / err64) / std::log(4.0), 0.5, 1.5) : 1.0;
  err64_ = err64;
  alpha_ = alpha;
  const double sshare = plan_.sampling_share;
  const double need = err64 > sshare ? 64 * std::pow(err64 / sshare, 1 / alpha) : 64;
  int rays = 64;
  while (rays < kAutoMaxRays && rays < need) rays *= 2;
  o_.rays = rays;
  const std::string uniform_reason =
      fmt("the pilot's direct estimate is off by %.3g at 16 rays and %.3g at 64 (against "
          "256), a rate S^-%.2f",
          err16, err64, alpha) +
      fmt(": the sampling share %.3g needs %.0f rays", sshare, need) +
      " (rounded up to a power of two in [64, 65536])";
  if (per_vertex_ && o_.shadows && mesh_.positions.size() > pilot_.K) {
    choose_vertex_rays(integrand, e16, e64, e256, alpha, uniform_reason);
    return;
  }
  const std::string rays_reason =
      uniform_reason + (per_vertex_ ? (o_.shadows ? "; every vertex gets the same count (the mesh "
                                                    "has no more vertices than the pilot)"
                                                  : "; every vertex gets the same count (no "
                                                    "shadows: nothing varies between vertices)")
                                    : "; every vertex gets the same count (asked for)");
  plan_.choices.push_back({"--rays", std::to_string(rays), rays_reason});
}

// Rays per vertex (adaptive): where the visibility is mixed, the direct estimate converges
// slowly; where a vertex sees all or none of the sky, only the smooth lighting is integrated,
// which the stratified point sets do faster. Every vertex gets kAutoVertexPilotRays rays (the
// first points of the bake's point set, in the mesh's frames); sigma_v, the spread over them of
// the shadowed part of the integrand, (1 - V) L, taken as the largest over the vertex and its
// neighbours (penumbrae are spatially coherent; a few rays miss thin ones), is the per-vertex
// indicator. Vertex v's squared error at S rays is modelled as
// err_v(S) = a sigma_v^2 (S/64)^(-2 alpha_d) + b (S/64)^(-2 alpha_s), fitted on the 512 pilot
// vertices (below). For a multiplier lambda each vertex takes the power of two in
// [kAutoMinVertexRays, kAutoMaxRays] minimising S_v + lambda err_v(S_v); the smallest lambda
// with sum_v err_v(S_v) <= (E/2)^2 sum_v L_v^2 (L from the pilot, scaled to the mesh) is found
// by bisection. Used when it casts fewer rays, pilot included, than V times the larger of the
// uniform S above and the same model's uniform answer.
void AutoPlanner::choose_vertex_rays(DirectIntegrand& integrand, const std::vector<double>& e16,
                                     const std::vector<double>& e64,
                                     const std::vector<double>& e256, double alpha,
                                     const std::string& uniform_reason) {
  const std::size_t V = mesh_.positions.size(), K = pilot_.K;
  const int rays = o_.rays;
  const double sshare = plan_.sampling_share;
  std::string rays_value = std::to_string(rays), rays_reason;
  const std::vector<Eigen::Vector3f> pd(pilot_.dirs.begin(),
                                        pilot_.dirs.begin() + kAutoVertexPilotRays);
  std::vector<Frame> all_frames(V);
  for (std::size_t v = 0; v < V; ++v) all_frames[v] = mesh_frame(mesh_, v);
  std::vector<std::uint8_t> vis(V * pd.size(), 1);
  caster_.vertex_visibility(mesh_.positions, mesh_.normals, caster_.vertex_errors(), all_frames, 0,
                            V, pd, vis.data());
  const std::uint64_t vertex_pilot = static_cast<std::uint64_t>(V) * pd.size();
  std::vector<double> sigma2(V, 0.0);
  for (std::size_t v = 0; v < V; ++v) {
    double m1 = 0, m2 = 0;
    for (std::size_t k = 0; k < pd.size(); ++k) {
      if (vis[v * pd.size() + k]) continue;
      const double b = integrand(all_frames[v], pd[k]);
      m1 += b;
      m2 += b * b;
    }
    const double n = static_cast<double>(pd.size());
    sigma2[v] = std::max(0.0, m2 / n - (m1 / n) * (m1 / n));
  }
  std::vector<double> dil = sigma2;
  for (const auto& t : mesh_.triangles)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) dil[t[a]] = std::max(dil[t[a]], sigma2[t[b]]);
  // Two error terms, fitted on the pilot vertices (d_i(S) = estimate_S - estimate_256):
  //  smooth: vertices whose indicator is 0 (all or none of the sky seen): b = mean d_i(64)^2,
  //          rate alpha_s from sum d(16)^2 / sum d(64)^2 (the smooth integrand converges fast);
  //  mixed:  the others: a = sum (d_i(64)^2 - b) / sum sigma_i^2 (>= 0), rate alpha_d likewise.
  // Vertex v's squared error at S rays: a sigma_v^2 (S/64)^(-2 alpha_d) + b (S/64)^(-2 alpha_s).
  double z16 = 0, z64 = 0, m16 = 0, m64 = 0, msig = 0, den = 0;
  std::size_t zn = 0, mn = 0;
  for (std::size_t i = 0; i < K; ++i) {
    const double x = dil[(i * V) / K];
    const double d16 = (e16[i] - e256[i]) * (e16[i] - e256[i]);
    const double d64 = (e64[i] - e256[i]) * (e64[i] - e256[i]);
    den += e256[i] * e256[i];
    if (x > 0) {
      m16 += d16, m64 += d64, msig += x, ++mn;
    } else {
      z16 += d16, z64 += d64, ++zn;
    }
  }
  auto rate = [](double e16sq, double e64sq, double lo_rate, double hi_rate, double fallback) {
    return e16sq > 0 && e64sq > 0
               ? std::clamp(0.5 * std::log(e16sq / e64sq) / std::log(4.0), lo_rate, hi_rate)
               : fallback;
  };
  const double fb = zn > 0 ? z64 / static_cast<double>(zn) : 0;
  // Neither part is assumed to converge faster than the whole pilot measured (alpha): the
  // model then matches the uniform rule at every uniform count or is more cautious, so the
  // per-vertex counts only move rays between vertices. (With a free smooth rate, 1.74 against
  // 1.50, the open teapot with Phong 16 got 256 rays everywhere where the rule asked for 258.)
  const double alpha_s = zn > 0 ? std::min(alpha, rate(z16, z64, 0.5, 2.0, 1.5)) : alpha;
  const double fa =
      mn > 0 && msig > 0 ? std::max(0.0, (m64 - fb * static_cast<double>(mn)) / msig) : 0;
  const double alpha_d = mn > 0 ? std::min(alpha, rate(m16, m64, 0.5, 1.5, alpha)) : alpha;
  const double kn = static_cast<double>(K);
  const double budget = sshare * sshare * den * static_cast<double>(V) / kn;
  auto vertex_error = [&](std::size_t v, int c) {
    return fa * dil[v] * std::pow(c / 64.0, -2 * alpha_d) + fb * std::pow(c / 64.0, -2 * alpha_s);
  };
  // For a multiplier lambda each vertex takes the power of two minimising c + lambda err_v(c)
  // (the Lagrangian of: fewest rays under the error budget, separable per vertex); the smallest
  // lambda whose total error is within budget is found by bisection.
  std::vector<int> counts(V, kAutoMinVertexRays);
  std::vector<int> level_rays;
  for (int c = kAutoMinVertexRays; c <= kAutoMaxRays; c *= 2) level_rays.push_back(c);
  const std::size_t L = level_rays.size();
  std::vector<double> level_error(V * L);  // err_v at each power of two, tabulated once
  for (std::size_t v = 0; v < V; ++v)
    for (std::size_t l = 0; l < L; ++l) level_error[v * L + l] = vertex_error(v, level_rays[l]);
  auto allocate = [&](double lambda) {
    double err = 0, sum_rays = 0;
    for (std::size_t v = 0; v < V; ++v) {
      std::size_t best = 0;
      double best_cost = level_rays[0] + lambda * level_error[v * L];
      for (std::size_t l = 1; l < L; ++l) {
        const double cost = level_rays[l] + lambda * level_error[v * L + l];
        if (cost < best_cost) best = l, best_cost = cost;
      }
      counts[v] = level_rays[best];
      err += level_error[v * L + best];
      sum_rays += level_rays[best];
    }
    return std::make_pair(err, sum_rays);
  };
  double lo = 1e-12, hi = 1e18;
  if (allocate(hi).first <= budget) {
    for (int it = 0; it < 60; ++it) {  // smallest lambda meeting the budget (log bisection)
      const double mid = std::sqrt(lo * hi);
      (allocate(mid).first <= budget ? hi : lo) = mid;
    }
  }
  const auto [pred, adaptive_total] = allocate(hi);
  // The uniform count the same model asks for (it can exceed the rule above, which fits one
  // rate to all vertices): per-vertex counts are compared against the larger of the two.
  int model_uniform = level_rays.back();
  for (std::size_t l = 0; l < L; ++l) {
    double err = 0;
    for (std::size_t v = 0; v < V; ++v) err += level_error[v * L + l];
    if (err <= budget) {
      model_uniform = level_rays[l];
      break;
    }
  }
  const double uniform_total = static_cast<double>(V) * std::max(rays, model_uniform);
  plan_.pilot_rays += vertex_pilot;
  // One count for every vertex is the uniform case (never below the rule's count, which meets
  // the uniform model by construction).
  const bool one_level =
      std::all_of(counts.begin(), counts.end(), [&](int c) { return c == counts.front(); });
  if (!one_level && adaptive_total + static_cast<double>(vertex_pilot) < uniform_total) {
    o_.vertex_rays = counts;
    std::vector<std::pair<int, std::size_t>> hist;
    for (int c = kAutoMinVertexRays; c <= kAutoMaxRays; c *= 2) {
      const auto n = static_cast<std::size_t>(std::count(counts.begin(), counts.end(), c));
      if (n > 0) hist.emplace_back(c, n);
    }
    std::string levels;
    for (const auto& [c, n] : hist)
      levels += (levels.empty() ? "" : ", ") + std::to_string(n) + " x " + std::to_string(c);
    rays_value = fmt("per vertex %.0f-%.0f, mean %.1f", hist.front().first, hist.back().first,
                     adaptive_total / static_cast<double>(V));
    rays_reason =
        uniform_reason +
        fmt(" (the per-vertex model below: %.0f) for every vertex, %.4g rays; per vertex "
            "instead: %.4g rays",
            model_uniform, uniform_total, adaptive_total) +
        fmt(" plus a %.4g-ray pilot. Each vertex's %.0f pilot rays give the spread sigma of its "
            "shadowed light (largest over its neighbours); the 512 pilot vertices fit its "
            "squared error at S rays as %.3g sigma^2 (S/64)^-2a",
            static_cast<double>(vertex_pilot), static_cast<double>(pd.size()), fa) +
        fmt(" + %.3g (S/64)^-2b, a = %.2f (mixed visibility), b = %.2f (smooth)", fb, alpha_d,
            alpha_s) +
        fmt(", predicted error %.3g <= the sampling share: ",
            std::sqrt(pred / (budget / (sshare * sshare)))) +
        levels + " vertices x rays";
  } else {
    rays_reason = uniform_reason +
                  fmt("; per vertex would cast %.4g rays plus a %.4g-ray pilot, not fewer "
                      "than the uniform count's (per-vertex model: %.0f) ",
                      adaptive_total, static_cast<double>(vertex_pilot), model_uniform) +
                  fmt("%.4g, so every vertex gets the same count", uniform_total);
  }
  plan_.choices.push_back({"--rays", rays_value, rays_reason});
}

// The compression hint, the sampling error at the chosen rays and the prediction.
void AutoPlanner::finish() {
  const double sshare = plan_.sampling_share;
  char hint[160];
  std::snprintf(hint, sizeof hint, "prt compress BAKE -o OUT.cpca --adaptive --target-error %.3g",
                plan_.compression_share * plan_.compression_share);
  plan_.compress_hint = hint;
  plan_.sampling_error = err64_ * std::pow(o_.rays / 64.0, -alpha_);
  if (!o_.vertex_rays.empty()) plan_.sampling_error = sshare;  // the per-vertex plan's bound
  if (plan_.sampling_error > sshare * (1 + 1e-9))
    plan_.warnings.push_back(fmt("%.0f rays per vertex (the cap) leave a sampling error of %.3g, ",
                                 o_.rays, plan_.sampling_error) +
                             fmt("above its share %.3g", sshare));
  plan_.expected_error = std::sqrt(plan_.truncation_error * plan_.truncation_error +
                                   plan_.sampling_error * plan_.sampling_error +
                                   plan_.compression_share * plan_.compression_share);
}

}  // namespace

AutoPlan plan_auto_bake(const Mesh& mesh, const BakeOptions& base, double target,
                        const lighting::Environment& env, bool per_vertex, sh::Window window) {
  if (!(target > 0 && target < 1))
    throw InputError::value("target_error", "must be in (0, 1) (a relative RMS radiance error)");
  const RangeScaledMesh scaled(mesh);
  return AutoPlanner(scaled.mesh(), base, target, env, per_vertex, window).plan();
}

AutoPlan plan_auto_bake_material(const Mesh& mesh, const BakeOptions& base, double target_error,
                                 const lighting::Environment& env, bool per_vertex,
                                 sh::Window window) {
  const Material& material = base.material;
  if (!material.medium) return plan_auto_bake(mesh, base, target_error, env, per_vertex, window);
  BakeOptions surface = base;
  surface.material.medium.reset();
  if (material.kind != Material::Kind::Lambert) surface.material.albedo.setOnes();
  AutoPlan plan = plan_auto_bake(mesh, surface, target_error, env, per_vertex, window);
  plan.options.material = material;
  if (material.kind == Material::Kind::Lambert) {
    plan.options.kind = TransferKind::Diffuse;
    plan.options.exit_order = 0;
  } else {
    plan.options.kind = TransferKind::Exit;
  }
  return plan;
}

}  // namespace prt::pipeline
