#include "host/cli/bake_auto.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "host/brdf.h"
#include "host/error.h"
#include "host/ray_caster.h"
#include "host/sampling.h"
#include "host/sh.h"
#include "host/sh_projection.h"
#include "render/gl_renderer.h"

namespace prt::cli {
namespace {

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

// The material's zonal filter per band (unshadowed transfer): |z_l| sqrt(4 pi / (2l + 1)).
std::vector<double> zonal_filter(const Material& m, int order) {
  const std::vector<double> z =
      m.kind == Material::Kind::Lambert
          ? sh::clamped_cosine_zonal(order)
          : sh::phong_lobe_zonal(order, lobe_equivalent_exponent(m));
  std::vector<double> f(static_cast<std::size_t>(order));
  for (int l = 0; l < order; ++l)
    f[static_cast<std::size_t>(l)] =
        std::abs(z[static_cast<std::size_t>(l)]) * std::sqrt(4 * M_PI / (2 * l + 1));
  return f;
}

}  // namespace

AutoPlan plan_auto_bake(const Mesh& mesh, const BakeOptions& base, double target,
                        const render::Environment& env) {
  if (!(target > 0 && target < 1))
    throw InputError("--target-error", "must be in (0, 1) (a relative RMS radiance error)");
  AutoPlan plan;
  BakeOptions& o = plan.options;
  o = base;
  const double share = target / 2;
  const Material& m = base.material;
  const bool glossy = m.kind != Material::Kind::Lambert;

  // Kind.
  o.kind = glossy ? TransferKind::Exit : TransferKind::Diffuse;
  plan.choices.push_back(
      {"--kind", to_string(o.kind),
       glossy ? "the material " + to_string(m) + " is glossy: its exit radiance depends on the "
                "view, so exit matrices"
              : std::string("Lambert: the exit radiance does not depend on the view, so one "
                            "transfer vector per vertex (no matrices)")});

  // Light order from the environment's spectrum through the material's filter.
  constexpr int kProbeOrder = 10;
  const render::Lighting full = render::environment_lighting(env, kProbeOrder);
  const std::vector<double> filter = zonal_filter(m, kProbeOrder);
  std::vector<double> band(kProbeOrder, 0.0);
  for (int c = 0; c < 3; ++c)
    for (int j = 0; j < kProbeOrder * kProbeOrder; ++j) {
      const double v = full.rgb[static_cast<std::size_t>(c * kProbeOrder * kProbeOrder + j)];
      const int l = sh::band_of(j);
      band[static_cast<std::size_t>(l)] += v * v * filter[static_cast<std::size_t>(l)] *
                                           filter[static_cast<std::size_t>(l)];
    }
  double total = 0;
  for (double e : band) total += e;
  int light = 1;
  auto lost_above = [&](int n) {
    double s = 0;
    for (int l = n; l < kProbeOrder; ++l) s += band[static_cast<std::size_t>(l)];
    return total > 0 ? s / total : 0.0;
  };
  while (light < kProbeOrder && std::sqrt(lost_above(light)) > share) ++light;

  // Pilot rays: blocked fraction and the direct estimator's spread.
  const std::size_t V = mesh.positions.size();
  const std::size_t K = std::min(V, kAutoPilotVertices);
  std::vector<Eigen::Vector3f> pos, nrm;
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < K; ++i) {
    const std::size_t v = K == V ? i : (i * V) / K;
    pos.push_back(mesh.positions[v]);
    nrm.push_back(mesh.normals[v]);
    Frame f;
    f.col(0) = mesh.tangents[v];
    f.col(1) = mesh.bitangents[v];
    f.col(2) = mesh.normals[v];
    frames.push_back(f);
  }
  const std::vector<Eigen::Vector3f> dirs =
      glossy ? uniform_hemisphere_samples(kAutoPilotRays, base.seed)
             : cosine_hemisphere_samples(kAutoPilotRays, base.seed);
  std::vector<std::uint8_t> visible(K * dirs.size(), 1);
  const RayCaster caster(mesh);
  caster.vertex_visibility(pos, nrm, frames, 0, K, dirs, visible.data());
  plan.pilot_rays = K * dirs.size();
  std::size_t blocked = 0;
  for (std::uint8_t v : visible) blocked += v ? 0 : 1;
  const double blocked_fraction =
      static_cast<double>(blocked) / static_cast<double>(std::max<std::size_t>(1, visible.size()));
  o.shadows = blocked > 0;
  plan.choices.push_back(
      {"--shadows", o.shadows ? "on" : "off",
       o.shadows ? fmt("%.3g of the pilot's rays are blocked", blocked_fraction) +
                       " (" + std::to_string(K) + " vertices x " +
                       std::to_string(dirs.size()) + " rays)"
                 : "no pilot ray is blocked (" + std::to_string(plan.pilot_rays) +
                       " rays): the mesh does not shadow itself, so no shadow rays"});

  // Orders: the unshadowed exit radiance is the environment convolved with the material's
  // zonal filter, so its band l carries filter_l^2 E_l; `light` is the smallest order that
  // loses at most (E/2)^2 of that. Shadowing spreads transfer into higher bands, which the
  // unshadowed spectrum does not see: one band more when the mesh shadows itself (on the
  // bunny, docs/tradeoff.md: glossy order 4 gives 2.1e-2, order 5 1.2e-2).
  o.order = std::min(std::max(light + (o.shadows ? 1 : 0), 2), glossy ? 10 : 32);
  plan.choices.push_back(
      {"--order", std::to_string(o.order),
       fmt("the environment seen through the material's filter keeps a share %.2g of its "
           "energy in bands >= %.0f (sqrt %.2g <= E/2)",
           lost_above(light), light, std::sqrt(lost_above(light))) +
           " (" + env.name + ", probed to order 10)" +
           (o.shadows ? "; one band more because the mesh shadows itself" : "")});
  if (glossy) {
    o.exit_order = std::min(o.order, gl::kMaxExitOrder);
    plan.choices.push_back(
        {"--exit-order", std::to_string(o.exit_order),
         std::string("the exit radiance has the same spectrum as the light's, through the "
                     "lobe: the same order") +
             (o.order > gl::kMaxExitOrder ? ", capped at the renderer's order 5" : "") +
             (lobe_energy_above(m, o.exit_order) > kLobeWarnEnergyFraction
                  ? fmt("; the lobe itself keeps %.2g of its energy beyond it (blurred "
                        "highlight, see the warning)",
                        lobe_energy_above(m, o.exit_order))
                  : std::string())});
  }
  const double albedo = std::max({m.albedo.x(), m.albedo.y(), m.albedo.z()});
  int bounces = 0;
  while (o.shadows && bounces < 3 &&
         std::pow(albedo * blocked_fraction, bounces + 1) > share)
    ++bounces;
  o.bounces = bounces;
  plan.choices.push_back(
      {"--bounces", std::to_string(bounces),
       !o.shadows ? std::string("nothing to bounce off (no ray hits the mesh)")
                  : fmt("bounce %.0f would add at most (albedo %.2g x blocked %.3g)^b", bounces + 1,
                        albedo, blocked_fraction) +
                        fmt(" = %.2g of the light, below E/2 = %.2g",
                            std::pow(albedo * blocked_fraction, bounces + 1), share)});

  // Rays from the measured convergence of the bake's own sampling: per pilot vertex, the
  // direct term's estimate (radiance under the chosen lighting, cosine-weighted point sets for
  // vectors, uniform ones for matrices, as the bake draws them) with 16, 64 and 256 directions.
  // e(S) = RMS over vertices of (estimate_S - estimate_256) relative to the RMS estimate; the
  // bake's point sets are stratified, so e falls faster than 1/sqrt(S): the rate alpha is
  // fitted from e(16) / e(64) (clamped to [0.5, 1.5]) and S solves e(64) (S / 64)^-alpha = E/2.
  const render::Lighting light_sh = render::environment_lighting(env, o.order);
  const int n_l = o.order * o.order;
  std::vector<double> y(static_cast<std::size_t>(n_l));
  auto estimates = [&](int count) {
    // The 64-direction set is the one the blocked fraction was measured with: reuse its rays
    // (with shadows off none was blocked, so every set is all visible).
    const bool cast = count != kAutoPilotRays;
    const std::vector<Eigen::Vector3f> d =
        !cast ? dirs
              : glossy ? uniform_hemisphere_samples(count, base.seed)
                       : cosine_hemisphere_samples(count, base.seed);
    std::vector<std::uint8_t> vis = cast ? std::vector<std::uint8_t>(K * d.size(), 1) : visible;
    if (cast && o.shadows) {
      caster.vertex_visibility(pos, nrm, frames, 0, K, d, vis.data());
      plan.pilot_rays += K * d.size();
    }
    std::vector<double> est(K, 0.0);
    for (std::size_t i = 0; i < K; ++i) {
      double sum = 0;
      for (std::size_t k = 0; k < d.size(); ++k) {
        if (!vis[i * d.size() + k]) continue;
        const Eigen::Vector3d local = d[k].cast<double>().normalized();
        const Eigen::Vector3d s = (frames[i].cast<double>() * local).normalized();
        sh::evaluate(o.order, s, y.data());
        double lum = 0;
        for (int c = 0; c < 3; ++c)
          for (int j = 0; j < n_l; ++j)
            lum += y[static_cast<std::size_t>(j)] *
                   light_sh.rgb[static_cast<std::size_t>(c * n_l + j)] / 3.0;
        if (glossy) lum *= brdf(m, Eigen::Vector3d::UnitZ(), local) * local.z() * 2 * M_PI;
        sum += lum;
      }
      est[i] = sum / static_cast<double>(d.size());
    }
    return est;
  };
  const std::vector<double> e16 = estimates(16), e64 = estimates(64), e256 = estimates(256);
  auto rel = [&](const std::vector<double>& a) {
    double num = 0, den = 0;
    for (std::size_t i = 0; i < K; ++i) {
      num += (a[i] - e256[i]) * (a[i] - e256[i]);
      den += e256[i] * e256[i];
    }
    return den > 0 ? std::sqrt(num / den) : 0.0;
  };
  const double err16 = rel(e16), err64 = rel(e64);
  const double alpha =
      err64 > 0 && err16 > 0 ? std::clamp(std::log(err16 / err64) / std::log(4.0), 0.5, 1.5)
                             : 1.0;
  const double need = err64 > share ? 64 * std::pow(err64 / share, 1 / alpha) : 64;
  int rays = 64;
  while (rays < 65536 && rays < need) rays *= 2;
  o.rays = rays;
  plan.choices.push_back(
      {"--rays", std::to_string(rays),
       fmt("the pilot's direct estimate is off by %.3g at 16 rays and %.3g at 64 (against "
           "256), a rate S^-%.2f",
           err16, err64, alpha) +
           fmt(": E/2 needs %.0f rays", need) +
           " (rounded up to a power of two in [64, 65536]; every vertex gets the same count)"});
  char hint[160];
  std::snprintf(hint, sizeof hint, "prt compress BAKE -o OUT.cpca --adaptive --target-error %.3g",
                share * share);
  plan.compress_hint = hint;
  return plan;
}

}  // namespace prt::cli
