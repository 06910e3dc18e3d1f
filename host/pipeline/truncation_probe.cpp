#include "host/pipeline/truncation_probe.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <stdexcept>

#include "host/core/brdf_sampling.h"
#include "host/core/exit_kernel.h"
#include "host/core/parallel.h"
#include "host/core/quadrature.h"
#include "host/mesh/mesh_scale.h"
#include "host/rays/ray_caster.h"
#include "host/core/sh.h"

namespace prt::pipeline {
namespace {

constexpr double kPi = std::numbers::pi;

// Sums of one vertex: per (n, e) the difference D and its squared terms, and R(full).
// With the unshadowed part exact (TruncationProbeOptions::exact_map), the terms are those of
// the blocked directions only, and d0, r0 the exact parts added to their sums.
struct VertexSums {
  std::vector<Eigen::Vector3d> d, d2;  // per (n, e): sum of terms, sum of squared terms
  std::vector<Eigen::Vector3d> d0;     // per (n, e): exact part (zero without exact_map)
  Eigen::Vector3d r = Eigen::Vector3d::Zero(), r2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d r0 = Eigen::Vector3d::Zero();
};

// The map's texels as the exact unshadowed integrals read them: direction (environment frame)
// and radiance times solid angle, at the texel centre (the midpoint rule of
// sh::project_equirect).
struct TexelSum {
  std::vector<Eigen::Vector3f> dir;
  std::vector<Eigen::Vector3f> weighted;  // L_t * solid angle_t
};

TexelSum texel_sum(const Image& map) {
  TexelSum t;
  const double dphi = 2 * kPi / map.width;
  for (int y = 0; y < map.height; ++y) {
    const double omega =
        dphi * (std::cos(kPi * y / map.height) - std::cos(kPi * (y + 1) / map.height));
    for (int x = 0; x < map.width; ++x) {
      const float* px = map.pixel(x, y);
      if (!(px[0] > 0 || px[1] > 0 || px[2] > 0)) continue;
      t.dir.push_back(
          sh::equirect_direction((x + 0.5) / map.width, (y + 0.5) / map.height).cast<float>());
      t.weighted.push_back(Eigen::Vector3f(px[0], px[1], px[2]) * static_cast<float>(omega));
    }
  }
  return t;
}

// integral over the sphere of max(n . s, 0) L(s) ds by the texel sum, in double.
Eigen::Vector3d cosine_integral(const TexelSum& t, const Eigen::Vector3d& n) {
  const Eigen::Vector3f nf = n.cast<float>();
  Eigen::Vector3d acc = Eigen::Vector3d::Zero();
  Eigen::Vector3f part = Eigen::Vector3f::Zero();
  for (std::size_t i = 0; i < t.dir.size(); ++i) {
    const float c = nf.dot(t.dir[i]);
    if (c > 0) part += c * t.weighted[i];
    if ((i & 1023u) == 1023u) {
      acc += part.cast<double>();
      part.setZero();
    }
  }
  return acc + part.cast<double>();
}

// A hemisphere rule over views: Gauss-Legendre in z on [0, 1] times equal azimuths.
struct ViewRule {
  std::vector<Eigen::Vector3d> v;
  std::vector<double> w;
};

ViewRule view_rule() {
  ViewRule r;
  const Rule1D z = gauss_legendre(kProbeViewsZ, 0.0, 1.0);
  for (std::size_t i = 0; i < z.nodes.size(); ++i)
    for (int k = 0; k < kProbeViewsPhi; ++k) {
      const double phi = 2 * kPi * (k + 0.5) / kProbeViewsPhi;
      const double s = std::sqrt(std::max(0.0, 1 - z.nodes[i] * z.nodes[i]));
      r.v.emplace_back(s * std::cos(phi), s * std::sin(phi), z.nodes[i]);
      r.w.push_back(z.weights[i] * 2 * kPi / kProbeViewsPhi);
    }
  return r;
}

// The ringing of the truncated light: L_n spreads a small bright light into lobes ~pi / n wide,
// where the map itself (and so its distribution) is dark; cosine samples alone find them rarely
// and with large weights. This strategy samples sum_n |L_n| over the probed orders, tabulated
// on a kRingingMapWidth x kRingingMapWidth / 2 grid.
EnvDistribution ringing_distribution(const Eigen::MatrixX3d& env_sh, int NL) {
  Image g;
  g.width = kRingingMapWidth;
  g.height = kRingingMapWidth / 2;
  g.rgb.assign(static_cast<std::size_t>(3 * g.width * g.height), 0.0f);
  std::vector<double> yy(static_cast<std::size_t>(NL * NL));
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c) {
      sh::evaluate(NL, sh::equirect_direction((c + 0.5) / g.width, (r + 0.5) / g.height),
                   yy.data());
      Eigen::Vector3d acc = Eigen::Vector3d::Zero(), sum = Eigen::Vector3d::Zero();
      for (int n = 1; n <= NL; ++n) {
        for (int j = (n - 1) * (n - 1); j < n * n; ++j)
          acc += yy[static_cast<std::size_t>(j)] * env_sh.row(j).transpose();
        sum += acc.cwiseAbs();
      }
      for (int ch = 0; ch < 3; ++ch)
        g.rgb[static_cast<std::size_t>(3 * (r * g.width + c) + ch)] = static_cast<float>(sum[ch]);
    }
  return EnvDistribution(g, EquirectFilter::kNearest);
}

// The windowed light of every order n = 1..NL at a direction of the environment frame.
class LightOrders {
 public:
  LightOrders(const Eigen::MatrixX3d& env_sh, int NL, sh::Window window)
      : env_sh_(env_sh), NL_(NL), window_weight_(static_cast<std::size_t>(NL * NL), 0.0) {
    for (int n = 1; n <= NL; ++n)
      for (int l = 0; l < n; ++l)
        window_weight_[static_cast<std::size_t>((n - 1) * NL + l)] = window_factor(window, l, n);
  }
  // Into out[n - 1]; with band_scale, band l scaled by band_scale[l] first (the clamped
  // cosine's Funk-Hecke factors turn it into the irradiance at normal d). y and band are
  // scratch of NL^2 and NL entries.
  void operator()(const Eigen::Vector3d& d, const std::vector<double>* band_scale,
                  std::vector<double>& y, std::vector<Eigen::Vector3d>& band,
                  Eigen::Vector3d* out) const {
    const int NL = NL_;
    sh::evaluate(NL, d, y.data());
    for (int l = 0; l < NL; ++l) {
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      for (int j = l * l; j < (l + 1) * (l + 1); ++j)
        b += y[static_cast<std::size_t>(j)] * env_sh_.row(j).transpose();
      band[static_cast<std::size_t>(l)] =
          band_scale ? Eigen::Vector3d((*band_scale)[static_cast<std::size_t>(l)] * b) : b;
    }
    for (int n = 1; n <= NL; ++n) {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      for (int l = 0; l < n; ++l)
        acc += window_weight_[static_cast<std::size_t>((n - 1) * NL + l)] *
               band[static_cast<std::size_t>(l)];
      out[n - 1] = acc;
    }
  }

 private:
  const Eigen::MatrixX3d& env_sh_;
  int NL_;
  std::vector<double> window_weight_;  // [n - 1][l]
};

// Exit fits: for an isotropic BRDF the tabulated exit kernel (host/core/exit_kernel.h); else
// P_e per order and a view rule.
struct ExitFits {
  bool tabulated = false;
  std::optional<ExitKernel> kernel;
  ViewRule rule;
  std::vector<Eigen::MatrixXd> proj;
  std::vector<Eigen::MatrixXd> y_rule;  // e^2 x Q each
};

ExitFits exit_fits(const TruncationProbeOptions& o, int NE, bool matrices) {
  ExitFits f;
  f.tabulated = matrices && ExitKernel::supports(o.material);
  if (f.tabulated) f.kernel.emplace(o.material, o.projection, NE);
  if (!matrices || f.tabulated) return f;
  f.rule = view_rule();
  f.proj.resize(static_cast<std::size_t>(NE));
  f.y_rule.resize(static_cast<std::size_t>(NE));
  for (int e = 1; e <= NE; ++e) {
    f.proj[static_cast<std::size_t>(e - 1)] = projection_operator(o.projection, e);
    Eigen::MatrixXd& Y = f.y_rule[static_cast<std::size_t>(e - 1)];
    Y.resize(e * e, static_cast<Eigen::Index>(f.rule.v.size()));
    for (std::size_t q = 0; q < f.rule.v.size(); ++q)
      sh::evaluate(e, f.rule.v[q], Y.col(static_cast<Eigen::Index>(q)).data());
  }
  return f;
}

// Per-worker buffers, reused from vertex to vertex.
struct Buffers {
  std::vector<Eigen::Vector3d> local, lfull, band, ln;
  std::vector<double> wv, y;
  std::vector<Eigen::Vector3f> org, dir;
  std::vector<std::uint8_t> vis;
  Eigen::MatrixXd wq;  // Q x S
  std::vector<Eigen::VectorXd> h;
};

// std::invalid_argument unless the orders, sample count, sizes and frames are as
// probe_truncation requires.
void check_arguments(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                     const std::vector<Eigen::Vector3d>& views, const Eigen::MatrixX3d& env_sh,
                     const TruncationProbeOptions& o) {
  const int NL = o.max_light_order, NE = o.max_exit_order;
  if (NL < 1 || NL > sh::kMaxOrder || NE < 1 || NE > kMaxOperatorOrder || o.samples < 2)
    throw std::invalid_argument("probe_truncation: orders or samples out of range");
  if (env_sh.rows() != NL * NL) throw std::invalid_argument("probe_truncation: env_sh size");
  if (views.size() != vertices.size())
    throw std::invalid_argument("probe_truncation: one view per vertex");
  if (!mesh.has_frames()) throw std::invalid_argument("probe_truncation: mesh without frames");
  if (o.exact_map && (o.exact_map->width < 1 || o.exact_map->height < 1 ||
                      o.exact_map->rgb.size() != 3u * static_cast<std::size_t>(o.exact_map->width) *
                                                     static_cast<std::size_t>(o.exact_map->height)))
    throw std::invalid_argument("probe_truncation: exact_map size");
}

// One probe: the strategies and fits shared by every vertex, then per vertex its sample
// directions, their visibility, the exit fits' weights and the sums, then the estimates.
class Prober {
 public:
  Prober(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
         const std::vector<Eigen::Vector3d>& views, const Environment& env,
         const Eigen::MatrixX3d& env_sh, const TruncationProbeOptions& o);
  TruncationProbe run();

 private:
  // The vertex's frame (local -> world) and its view in that frame.
  void vertex(std::size_t i, Buffers& buf);
  // Draws the S directions (the mixture of strategies) with their weights 1 / (pdf S) into wv,
  // the full and order-n light at each, and casts the shadow rays; the visibility folded into
  // wv (with the exact unshadowed part, only the blocked directions remain, negated).
  void sample(std::uint32_t p, const Eigen::Matrix3d& F, const Eigen::Matrix3d& Fe,
              const Eigen::Vector3d& v, Buffers& buf);
  // For matrices, the fitted weights h_e(k) = sum_q a_q(e) f(v_q, s_k) s_z / pdf / S,
  // a_q(e) = w_q y_e(v) . P_e y_e(v_q) (or the tabulated kernel's).
  void exit_weights(const Eigen::Vector3d& v, Buffers& buf) const;
  void accumulate(std::size_t i, const Eigen::Matrix3d& Fe, const Eigen::Vector3d& v, Buffers& buf);
  TruncationProbe summarise() const;

  const Mesh& mesh_;
  const std::vector<std::uint32_t>& vertices_;
  const std::vector<Eigen::Vector3d>& views_;
  const Environment& env_;
  const TruncationProbeOptions& o_;
  const std::chrono::steady_clock::time_point t0_;
  const EnvDistribution* dist_;
  int NL_, NE_;
  bool matrices_, exact_, lobe_;
  std::size_t S_, P_, pairs_;
  TexelSum texels_;
  std::vector<double> cos_zonal_;  // sqrt(4 pi / (2l + 1)) z_l of the clamped cosine
  Eigen::Vector3d albedo_;
  EnvDistribution ringing_;
  double w_env_, w_ring_, w_lobe_, w_sum_;
  ExitFits fits_;
  LightOrders light_orders_;
  RayCaster caster_;
  Eigen::Matrix3d to_env_;
  std::vector<VertexSums> sums_;
  std::atomic<std::uint64_t> rays_{0};
};

Prober::Prober(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
               const std::vector<Eigen::Vector3d>& views, const Environment& env,
               const Eigen::MatrixX3d& env_sh, const TruncationProbeOptions& o)
    : mesh_(mesh),
      vertices_(vertices),
      views_(views),
      env_(env),
      o_(o),
      t0_(std::chrono::steady_clock::now()),
      dist_(env.distribution && !env.distribution->empty() ? env.distribution.get() : nullptr),
      NL_(o.max_light_order),
      NE_(o.max_exit_order),
      ringing_(ringing_distribution(env_sh, o.max_light_order)),
      light_orders_(env_sh, o.max_light_order, o.window),
      caster_(mesh) {
  const int NL = NL_, NE = NE_;
  matrices_ = NE > 1 || o.material.kind != Material::Kind::Lambert;
  // The control variate: for vectors, R(g) = a / pi (integral of max(s_z, 0) g minus that over
  // the blocked directions); the first is exact (the map's texel sum for L, Funk-Hecke for L_n),
  // so only blocked directions carry sampling noise, and an unblocked vertex carries none.
  exact_ = o.exact_map && !matrices_;
  if (exact_) {
    texels_ = texel_sum(*o.exact_map);
    cos_zonal_ = sh::clamped_cosine_zonal(NL);
    for (int l = 0; l < NL; ++l)
      cos_zonal_[static_cast<std::size_t>(l)] *= std::sqrt(4 * kPi / (2 * l + 1));
  }
  albedo_ = o.material.albedo.cast<double>();
  S_ = static_cast<std::size_t>(o.samples);
  P_ = vertices.size();
  pairs_ = static_cast<std::size_t>(NL * NE);
  // Mixture weights of the strategies: cosine always, the map and the ringing when they exist,
  // and for a glossy BRDF its lobe at the vertex's view, where the exit radiance towards that
  // view gathers its light (cosine samples find a Phong 16 lobe about once in ten).
  lobe_ = matrices_ && o.material.kind != Material::Kind::Lambert;
  w_env_ = dist_ ? 1.0 : 0.0;
  w_ring_ = ringing_.empty() ? 0.0 : 1.0;
  w_lobe_ = lobe_ ? 1.0 : 0.0;
  w_sum_ = 1.0 + w_env_ + w_ring_ + w_lobe_;
  fits_ = exit_fits(o, NE, matrices_);
  to_env_ = o.env_to_world.transpose();
}

TruncationProbe Prober::run() {
  sums_.assign(P_, VertexSums{});
  std::vector<Buffers> buffers(parallel_workers(P_));
  for (Buffers& b : buffers) {
    b.local.resize(S_);
    b.lfull.resize(S_);
    b.band.resize(static_cast<std::size_t>(NL_));
    b.ln.resize(S_ * static_cast<std::size_t>(NL_));
    b.wv.resize(S_);
    b.y.resize(static_cast<std::size_t>(NL_ * NL_));
    b.org.resize(S_);
    b.dir.resize(S_);
    b.vis.resize(S_);
    b.h.resize(static_cast<std::size_t>(NE_));
  }
  parallel_for(P_, [&](std::size_t i, unsigned worker) { vertex(i, buffers[worker]); });
  return summarise();
}

void Prober::vertex(std::size_t i, Buffers& buf) {
  const std::uint32_t p = vertices_[i];
  Eigen::Matrix3d F;
  F.col(0) = mesh_.tangents[p].cast<double>();
  F.col(1) = mesh_.bitangents[p].cast<double>();
  F.col(2) = mesh_.normals[p].cast<double>();
  const Eigen::Matrix3d Fe = to_env_ * F;  // local -> environment frame
  const Eigen::Vector3d v = matrices_ ? Eigen::Vector3d((F.transpose() * views_[i]).normalized())
                                      : Eigen::Vector3d::UnitZ();
  sample(p, F, Fe, v, buf);
  exit_weights(v, buf);
  accumulate(i, Fe, v, buf);
}

void Prober::sample(std::uint32_t p, const Eigen::Matrix3d& F, const Eigen::Matrix3d& Fe,
                    const Eigen::Vector3d& v, Buffers& buf) {
  auto& [local, lfull, band, ln, wv, y, org, dir, vis, wq, h] = buf;
  const std::size_t S = S_, NL = static_cast<std::size_t>(NL_);
  std::mt19937_64 rng(o_.seed * 0x9e3779b97f4a7c15ull + p);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::size_t cast = 0;
  for (std::size_t k = 0; k < S; ++k) {
    Eigen::Vector3d s;  // local
    const double pick = u(rng) * w_sum_;
    const double u1 = u(rng), u2 = u(rng);
    if (pick < w_env_) {
      s = Fe.transpose() * dist_->sample(u1, u2).direction;
    } else if (pick < w_env_ + w_ring_) {
      s = Fe.transpose() * ringing_.sample(u1, u2).direction;
    } else if (pick < w_env_ + w_ring_ + w_lobe_) {
      s = sample_lobe(o_.material, v, u1, u2);
    } else {
      s = sample_cosine(u1, u2);
    }
    s.normalize();
    local[k] = s;
    wv[k] = 0;
    if (!(s.z() > 0)) continue;
    const Eigen::Vector3d se = Fe * s;
    const double pdf =
        (cosine_pdf(s) + (dist_ ? dist_->pdf(se) : 0.0) + (w_ring_ > 0 ? ringing_.pdf(se) : 0.0) +
         (lobe_ ? lobe_pdf(o_.material, v, s) : 0.0)) /
        w_sum_;
    if (!(pdf > 0)) continue;
    wv[k] = 1.0 / (pdf * static_cast<double>(S));  // f s_z applied per view below
    lfull[k] = env_(se);
    light_orders_(se, nullptr, y, band, &ln[k * NL]);
    if (o_.shadows) {
      dir[cast] = (F * s).normalized().cast<float>();
      org[cast] =
          spawn_origin(mesh_.positions[p], mesh_.normals[p], caster_.vertex_errors()[p], dir[cast]);
      ++cast;
    }
  }
  if (o_.shadows && cast > 0)
    caster_.occluded(org.data(), dir.data(), cast, kSpawnTnear, vis.data());
  rays_ += cast;
  for (std::size_t k = 0, c = 0; k < S; ++k) {
    if (wv[k] == 0) continue;
    const bool blocked = o_.shadows && !vis[c++];
    if (exact_)
      wv[k] = blocked ? -wv[k] : 0.0;
    else if (blocked)
      wv[k] = 0;
  }
}

void Prober::exit_weights(const Eigen::Vector3d& v, Buffers& buf) const {
  const std::size_t S = S_;
  const int NE = NE_;
  const std::vector<Eigen::Vector3d>& local = buf.local;
  const std::vector<double>& wv = buf.wv;
  std::vector<Eigen::VectorXd>& h = buf.h;
  if (fits_.tabulated) {
    std::vector<double> he(static_cast<std::size_t>(NE));
    for (int e = 1; e <= NE; ++e)
      h[static_cast<std::size_t>(e - 1)].setZero(static_cast<Eigen::Index>(S));
    for (std::size_t k = 0; k < S; ++k) {
      if (wv[k] == 0) continue;
      fits_.kernel->evaluate(v, local[k], he.data());
      for (int e = 1; e <= NE; ++e)
        h[static_cast<std::size_t>(e - 1)][static_cast<Eigen::Index>(k)] =
            wv[k] * he[static_cast<std::size_t>(e - 1)];
    }
    return;
  }
  if (!matrices_) return;
  const ViewRule& rule = fits_.rule;
  Eigen::MatrixXd& wq = buf.wq;
  wq.setZero(static_cast<Eigen::Index>(rule.v.size()), static_cast<Eigen::Index>(S));
  for (std::size_t k = 0; k < S; ++k) {
    if (wv[k] == 0) continue;
    for (std::size_t q = 0; q < rule.v.size(); ++q)
      wq(static_cast<Eigen::Index>(q), static_cast<Eigen::Index>(k)) =
          wv[k] * local[k].z() * brdf(o_.material, rule.v[q], local[k]);
  }
  for (int e = 1; e <= NE; ++e) {
    const auto ei = static_cast<std::size_t>(e - 1);
    Eigen::VectorXd ye(e * e);
    sh::evaluate(e, v, ye.data());
    const Eigen::VectorXd ue = fits_.proj[ei].transpose() * ye;
    Eigen::VectorXd a = (fits_.y_rule[ei].transpose() * ue);
    for (std::size_t q = 0; q < rule.v.size(); ++q) a[static_cast<Eigen::Index>(q)] *= rule.w[q];
    h[ei] = wq.transpose() * a;  // S
  }
}

// The vertex's sums: per sample the weight at the test view (f s_z / pdf / S), the full
// radiance's term and each (n, e) pair's difference term; with the exact unshadowed part,
// its closed forms as d0 and r0.
void Prober::accumulate(std::size_t i, const Eigen::Matrix3d& Fe, const Eigen::Vector3d& v,
                        Buffers& buf) {
  auto& [local, lfull, band, ln, wv, y, org, dir, vis, wq, h] = buf;
  const std::size_t S = S_;
  const int NL = NL_, NE = NE_;
  const Eigen::Vector3d& albedo = albedo_;
  std::vector<double> wt(S, 0.0);
  for (std::size_t k = 0; k < S; ++k)
    if (wv[k] != 0)
      wt[k] = wv[k] * local[k].z() * (matrices_ ? brdf(o_.material, v, local[k]) : 1.0 / kPi);
  VertexSums& vs = sums_[i];
  vs.d.assign(pairs_, Eigen::Vector3d::Zero());
  vs.d2.assign(pairs_, Eigen::Vector3d::Zero());
  vs.d0.assign(pairs_, Eigen::Vector3d::Zero());
  if (exact_) {
    const Eigen::Vector3d ne = Fe.col(2).normalized();
    const Eigen::Vector3d full = cosine_integral(texels_, ne).cwiseProduct(albedo) / kPi;
    std::vector<Eigen::Vector3d> irradiance(static_cast<std::size_t>(NL));
    light_orders_(ne, &cos_zonal_, y, band, irradiance.data());
    for (int n = 1; n <= NL; ++n)
      vs.d0[static_cast<std::size_t>(n - 1)] =
          irradiance[static_cast<std::size_t>(n - 1)].cwiseProduct(albedo) / kPi - full;
    vs.r0 = full;
  }
  for (std::size_t k = 0; k < S; ++k) {
    if (wv[k] == 0) continue;
    const Eigen::Vector3d full = wt[k] * lfull[k].cwiseProduct(albedo);
    vs.r += full;
    vs.r2 += full.cwiseProduct(full);
    for (int n = 1; n <= NL; ++n) {
      const Eigen::Vector3d lk =
          ln[k * static_cast<std::size_t>(NL) + static_cast<std::size_t>(n - 1)].cwiseProduct(
              albedo);
      for (int e = 1; e <= NE; ++e) {
        const double he =
            matrices_ ? h[static_cast<std::size_t>(e - 1)][static_cast<Eigen::Index>(k)] : wt[k];
        const Eigen::Vector3d t = he * lk - full;
        const std::size_t idx = static_cast<std::size_t>((n - 1) * NE + (e - 1));
        vs.d[idx] += t;
        vs.d2[idx] += t.cwiseProduct(t);
      }
    }
  }
}

// The estimates from the vertices' sums: unbiased squared sums |sum t|^2 - S/(S-1)
// sum (t - mean)^2 per channel, their spread, and the bounds.
TruncationProbe Prober::summarise() const {
  const double s = static_cast<double>(S_);
  auto unbiased = [&](const Eigen::Vector3d& sum, const Eigen::Vector3d& sq) {
    const Eigen::Vector3d var = (sq - sum.cwiseProduct(sum) / s) * (s / (s - 1));
    return (sum.cwiseProduct(sum) - var).sum();
  };
  auto variance = [&](const Eigen::Vector3d& sum, const Eigen::Vector3d& sq) {
    return ((sq - sum.cwiseProduct(sum) / s) * (s / (s - 1))).sum();
  };
  TruncationProbe out;
  out.max_light_order = NL_;
  out.max_exit_order = NE_;
  out.error.assign(pairs_, 0.0);
  double den = 0, noise = 0;
  // |c + sum t|^2 - var(sum t): the exact part c adds no variance.
  auto unbiased_with = [&](const Eigen::Vector3d& c, const Eigen::Vector3d& sum,
                           const Eigen::Vector3d& sq) {
    return unbiased(sum, sq) + (c.cwiseProduct(c) + 2 * c.cwiseProduct(sum)).sum();
  };
  for (const VertexSums& vs : sums_) {
    den += unbiased_with(vs.r0, vs.r, vs.r2);
    noise += variance(vs.r, vs.r2);
  }
  out.error_upper.assign(pairs_, 0.0);
  out.error_expected.assign(pairs_, 0.0);
  for (std::size_t idx = 0; idx < pairs_; ++idx) {
    // num estimates sum |D|^2; its variance per channel is about 4 D^2 var + 2 var^2 (D
    // normal with variance var), summed over vertices and channels.
    // Its spread is taken as the larger of that model and the vertices' own spread (the
    // variance of the per-vertex terms times their count), which also sees heavy tails.
    double num = 0, num_var = 0, u_sq = 0;
    for (const VertexSums& vs : sums_) {
      const double u = unbiased_with(vs.d0[idx], vs.d[idx], vs.d2[idx]);
      num += u;
      u_sq += u * u;
      const Eigen::Vector3d var =
          (vs.d2[idx] - vs.d[idx].cwiseProduct(vs.d[idx]) / s) * (s / (s - 1));
      const Eigen::Vector3d dt = vs.d0[idx] + vs.d[idx];
      for (int c = 0; c < 3; ++c) num_var += 4 * dt[c] * dt[c] * var[c] + 2 * var[c] * var[c];
    }
    const double np = static_cast<double>(sums_.size());
    if (np > 1) num_var = std::max(num_var, np / (np - 1) * (u_sq - num * num / np));
    out.error[idx] = den > 0 ? std::sqrt(std::max(0.0, num) / den) : 0.0;
    auto above = [&](double sigmas) {
      return den > 0 ? std::sqrt(std::max(0.0, num + sigmas * std::sqrt(num_var)) / den) : 0.0;
    };
    out.error_upper[idx] = above(kProbeConfidence);
    out.error_expected[idx] = above(kProbeExpectedSigmas);
  }
  out.relative_noise = den > 0 ? std::sqrt(std::max(0.0, noise) / den) : 0.0;
  out.rays = rays_.load();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  return out;
}

}  // namespace

TruncationProbe probe_truncation(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                 const std::vector<Eigen::Vector3d>& views, const Environment& env,
                                 const Eigen::MatrixX3d& env_sh, const TruncationProbeOptions& o) {
  check_arguments(mesh, vertices, views, env_sh, o);
  const RangeScaledMesh scaled(mesh);
  return Prober(scaled.mesh(), vertices, views, env, env_sh, o).run();
}

}  // namespace prt::pipeline
