#include "host/reference.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include "host/ray_caster.h"
#include "host/sh.h"
#include "host/sh_projection.h"

namespace prt {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---- Random numbers: SplitMix64 (Steele, Lea and Flood 2014, "Fast splittable pseudorandom
// number generators"), its own code so that nothing is shared with the bake's Sobol points.
// 2^64 period per stream, passes BigCrush; plenty for ~10^9 draws per (vertex, view).
std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  // Uniform in [0, 1): the top 53 bits.
  double uniform() {
    state_ += 0x9e3779b97f4a7c15ull;
    return static_cast<double>(mix64(state_) >> 11) * 0x1.0p-53;
  }

 private:
  std::uint64_t state_;
};

std::uint64_t pair_seed(std::uint64_t seed, std::uint32_t vertex, const Eigen::Vector3d& view) {
  std::uint64_t h = mix64(seed ^ 0x5245464552454e43ull);  // "REFERENC"
  h = mix64(h ^ vertex);
  for (int i = 0; i < 3; ++i) h = mix64(h ^ std::bit_cast<std::uint64_t>(view[i]));
  return h;
}

// ---- Local frames (double). Columns (tangent, bitangent, normal), local s -> world F s.
Eigen::Matrix3d vertex_frame(const Mesh& m, std::uint32_t v) {
  Eigen::Matrix3d F;
  F.col(0) = m.tangents[v].cast<double>();
  F.col(1) = m.bitangents[v].cast<double>();
  F.col(2) = m.normals[v].cast<double>();
  return F;
}

// Any unit vector orthogonal to unit n (Frisvad-style branch on the larger component).
Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& n) {
  const Eigen::Vector3d a = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX()
                                                  : Eigen::Vector3d::UnitY();
  return (a - a.dot(n) * n).normalized();
}

// The frame interpolated at barycentrics (1 - u - v, u, v) of triangle `tri`: normal and
// tangent blended and renormalised, tangent made orthogonal to the normal, bitangent n x t.
// Returns false where the blended normal vanishes (opposite normals cancelling).
bool hit_frame(const Mesh& m, const std::array<std::uint32_t, 3>& tri, double u, double v,
               Eigen::Vector3d* x, Eigen::Matrix3d* F) {
  const double b[3] = {1.0 - u - v, u, v};
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), n = p, t = p;
  for (int i = 0; i < 3; ++i) {
    p += b[i] * m.positions[tri[i]].cast<double>();
    n += b[i] * m.normals[tri[i]].cast<double>();
    t += b[i] * m.tangents[tri[i]].cast<double>();
  }
  const double nn = n.norm();
  if (!(nn > 1e-12)) return false;  // 1e-12: far below any real blend of unit normals
  n /= nn;
  t -= t.dot(n) * n;
  const double tn = t.norm();
  t = tn > 1e-9 ? Eigen::Vector3d(t / tn) : any_perpendicular(n);  // 1e-9: direction still good
  *x = p;
  F->col(0) = t;
  F->col(1) = n.cross(t);
  F->col(2) = n;
  return true;
}

// ---- Sampling (local frame, +z the normal) -----------------------------------------------

// Unit vector with polar cosine `c` and azimuth `phi` about the unit axis `a`.
Eigen::Vector3d around(const Eigen::Vector3d& a, double c, double phi) {
  const Eigen::Vector3d e1 = any_perpendicular(a), e2 = a.cross(e1);
  const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
  return (s * std::cos(phi) * e1 + s * std::sin(phi) * e2 + c * a).normalized();
}

double cosine_pdf(const Eigen::Vector3d& s) { return std::max(0.0, s.z()) / kPi; }

Eigen::Vector3d sample_cosine(double u1, double u2) {
  const double r = std::sqrt(u1), phi = 2.0 * kPi * u2;
  return Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0, 1.0 - u1)))
      .normalized();
}

Eigen::Vector3d mirror(const Eigen::Vector3d& v) { return {-v.x(), -v.y(), v.z()}; }

// Phong lobe: density (n + 1) / (2 pi) (r . s)^n on the cap r . s > 0 (integrates to 1 over
// it: integral of c^n over the cap is 2 pi / (n + 1)).
double phong_pdf(double n, const Eigen::Vector3d& v, const Eigen::Vector3d& s) {
  const double c = mirror(v).dot(s);
  return c > 0.0 ? (n + 1.0) / (2.0 * kPi) * std::pow(c, n) : 0.0;
}

Eigen::Vector3d sample_phong(double n, const Eigen::Vector3d& v, double u1, double u2) {
  // CDF of c in (0, 1] with density (n + 1) c^n: c = u^(1 / (n + 1)); 1 - u1 avoids c = 0.
  const double c = std::pow(1.0 - u1, 1.0 / (n + 1.0));
  return around(mirror(v), c, 2.0 * kPi * u2);
}

// Ward: half vector h with density exp(-tan^2(d) g(phi)) / (pi a_x a_y cos^3(d)),
// g = cos^2 phi / a_x^2 + sin^2 phi / a_y^2 (normalised over the hemisphere: the integral of
// exp(-t^2 g) t dt is 1 / (2 g), and that of 1 / (2 g) over phi is pi a_x a_y); then s is the
// reflection of v about h, density pdf_h / (4 v . h).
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

Eigen::Vector3d sample_ward(double ax, double ay, const Eigen::Vector3d& v, double u1,
                            double u2) {
  // Marginal of phi proportional to 1 / g(phi): tan phi = (a_y / a_x) tan(2 pi u1), quadrant
  // kept by atan2 (Walter 2005, "Notes on the Ward BRDF", Cornell PCG-05-06).
  const double psi = 2.0 * kPi * u1;
  const double phi = std::atan2(ay * std::sin(psi), ax * std::cos(psi));
  const double cp = std::cos(phi), sp = std::sin(phi);
  const double g = cp * cp / (ax * ax) + sp * sp / (ay * ay);
  const double t = std::sqrt(-std::log(1.0 - u2) / g);  // 1 - u2 in (0, 1]: log finite
  const Eigen::Vector3d h = Eigen::Vector3d(t * cp, t * sp, 1.0).normalized();
  return (2.0 * v.dot(h) * h - v).normalized();
}

// One direction for view v (local, v_z > 0) and its weight f(v, s) s_z / p(s) with unit
// albedo; weight 0 means the path ends (s below the horizon, or outside the lobe).
struct Sample {
  Eigen::Vector3d s;
  double weight;
};

Sample sample_brdf(const Material& m, const Eigen::Vector3d& v, Rng& rng) {
  const double u0 = rng.uniform(), u1 = rng.uniform(), u2 = rng.uniform();
  Sample out{{0, 0, 1}, 0.0};
  if (m.kind == Material::Kind::Lambert) {
    out.s = sample_cosine(u1, u2);
    // f s_z / p = (1 / pi) s_z / (s_z / pi) = 1 wherever s_z > 0.
    out.weight = out.s.z() > 0.0 ? 1.0 : 0.0;
    return out;
  }
  const bool phong = m.kind == Material::Kind::Phong;
  if (u0 < kCosineMixture)
    out.s = sample_cosine(u1, u2);
  else if (phong)
    out.s = sample_phong(m.exponent, v, u1, u2);
  else
    out.s = sample_ward(m.alpha_x, m.alpha_y, v, u1, u2);
  if (!(out.s.z() > 0.0)) return out;
  const double lobe = phong ? phong_pdf(m.exponent, v, out.s)
                            : ward_pdf(m.alpha_x, m.alpha_y, v, out.s);
  const double pdf = kCosineMixture * cosine_pdf(out.s) + (1.0 - kCosineMixture) * lobe;
  if (!(pdf > 0.0)) return out;
  out.weight = brdf(m, v, out.s) * out.s.z() / pdf;
  return out;
}

// ---- Validation ---------------------------------------------------------------------------

[[noreturn]] void fail(const std::string& what) {
  throw std::invalid_argument("reference_radiance: " + what);
}

void validate(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
              const std::vector<Eigen::Vector3d>& views, const Environment& env,
              const ReferenceOptions& o) {
  if (o.bounces < 0 || o.bounces > kMaxReferenceBounces)
    fail("bounces must be in [0, " + std::to_string(kMaxReferenceBounces) + "], got " +
         std::to_string(o.bounces));
  if (o.samples < 1 || o.samples > kMaxReferenceSamples)
    fail("samples must be in [1, 2^31], got " + std::to_string(o.samples));
  if (o.threads < 0) fail("threads must be >= 0, got " + std::to_string(o.threads));
  for (int c = 0; c < 3; ++c)
    if (!(o.material.albedo[c] >= 0.0f && o.material.albedo[c] <= 1.0f))
      fail("each albedo component must be in [0, 1]");
  // prt::brdf's own material check (throws std::invalid_argument naming "brdf").
  (void)brdf(o.material, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ());
  if (!env) fail("empty environment");
  if (vertices.empty()) return;
  if (mesh.triangles.empty()) fail("the mesh has no triangles");
  if (!mesh.has_frames()) fail("the mesh has no frames (host/mesh_frames.h compute_frames)");
  for (std::uint32_t v : vertices)
    if (v >= mesh.positions.size())
      fail("vertex " + std::to_string(v) + " out of range (" +
           std::to_string(mesh.positions.size()) + " vertices)");
  if (!(views.empty() || views.size() == 1 || views.size() == vertices.size()))
    fail("views must hold 0, 1 or vertices.size() = " + std::to_string(vertices.size()) +
         " directions, got " + std::to_string(views.size()));
  for (const Eigen::Vector3d& w : views)
    if (!w.allFinite() || !(w.norm() > 0.0)) fail("a view direction is zero or non-finite");
}

// ---- One (vertex, view) pair: `samples` paths traced level by level ------------------------

struct Path {
  Eigen::Vector3d x;       // current surface point
  Eigen::Matrix3d F;       // its frame
  Eigen::Vector3d v;       // view, local to F
  Eigen::Vector3d beta;    // throughput: product of albedo * weight so far
  Eigen::Vector3d sum;     // radiance gathered by this path
  Eigen::Vector3d d;       // world direction of the current level's ray
  bool alive;
  Eigen::Vector3f n_g, p_error;  // x's ray-origin rule inputs (host/ray_caster.h spawn_origin)
};

struct Scratch {
  std::vector<Path> paths;
  std::vector<std::size_t> active;
  std::vector<Eigen::Vector3f> origins, dirs;
  std::vector<RayHit> hits;
  std::vector<std::uint8_t> visible;
};

struct PairResult {
  Eigen::Vector3d mean, std_error;
  std::uint64_t rays;
};

// Paths are traced in chunks of this many, each chunk level by level (a wavefront: one batch
// of rays per level, so Embree sees batches and memory stays ~1 MiB per thread whatever
// `samples` is). Each chunk draws from its own stream, seeded by (pair, chunk index), so the
// first levels' directions of a path do not depend on the bounce count (tests rely on it:
// one more bounce only adds to every path).
constexpr std::size_t kPathChunk = 4096;

// Traces paths [0, n) of `sc.paths` (already initialised at the vertex); adds each path's
// radiance to its `sum`. Returns the rays cast.
std::uint64_t trace_chunk(const Mesh& mesh, const RayCaster& caster, const Environment& env,
                          const ReferenceOptions& o, Rng& rng, Scratch& sc) {
  const Eigen::Vector3d albedo = o.material.albedo.cast<double>();
  std::uint64_t rays = 0;
  for (int level = 0; level <= o.bounces; ++level) {
    const bool last = level == o.bounces;
    sc.active.clear();
    sc.origins.clear();
    sc.dirs.clear();
    for (std::size_t k = 0; k < sc.paths.size(); ++k) {
      Path& p = sc.paths[k];
      if (!p.alive) continue;
      const Sample smp = sample_brdf(o.material, p.v, rng);
      if (!(smp.weight > 0.0)) {
        p.alive = false;
        continue;
      }
      p.beta = p.beta.cwiseProduct(albedo) * smp.weight;
      p.d = (p.F * smp.s).normalized();
      sc.active.push_back(k);
      // On the front side (the shading normal's): an opaque, one-sided surface (see reference.h).
      sc.origins.push_back(
          spawn_origin(p.x.cast<float>(), p.n_g, p.p_error, p.F.col(2).cast<float>()));
      sc.dirs.push_back(p.d.cast<float>());
    }
    const std::size_t n = sc.active.size();
    if (n == 0) break;
    if (last && !o.shadows) {  // nothing to trace: the environment in every direction
      for (std::size_t k : sc.active) {
        Path& p = sc.paths[k];
        p.sum += p.beta.cwiseProduct(env(p.d));
      }
      break;
    }
    if (last) {
      sc.visible.resize(n);
      caster.occluded(sc.origins.data(), sc.dirs.data(), n, kSpawnTnear, sc.visible.data());
      rays += n;
      for (std::size_t i = 0; i < n; ++i) {
        Path& p = sc.paths[sc.active[i]];
        if (sc.visible[i]) p.sum += p.beta.cwiseProduct(env(p.d));
      }
      break;
    }
    sc.hits.resize(n);
    caster.intersect(sc.origins.data(), sc.dirs.data(), n, kSpawnTnear, sc.hits.data());
    rays += n;
    for (std::size_t i = 0; i < n; ++i) {
      Path& p = sc.paths[sc.active[i]];
      const RayHit& h = sc.hits[i];
      const bool escaped = h.prim == RayHit::kNoHit;
      if (escaped || !o.shadows) p.sum += p.beta.cwiseProduct(env(p.d));
      if (escaped) {
        p.alive = false;
        continue;
      }
      Eigen::Vector3d x;
      Eigen::Matrix3d F;
      if (!hit_frame(mesh, mesh.triangles[h.prim], h.u, h.v, &x, &F)) {
        p.alive = false;
        continue;
      }
      const Eigen::Vector3d vl = (F.transpose() * (-p.d)).normalized();
      if (!(vl.z() > 0.0)) {  // -d at or below the hit's horizon: contributes nothing
        p.alive = false;
        continue;
      }
      p.x = x;
      p.F = F;
      p.v = vl;
      const auto& tri = mesh.triangles[h.prim];
      p.n_g = (mesh.positions[tri[1]] - mesh.positions[tri[0]])
                  .cross(mesh.positions[tri[2]] - mesh.positions[tri[0]])
                  .normalized();
      p.p_error = triangle_spawn_error(mesh, h.prim);
    }
  }
  return rays;
}

PairResult trace_pair(const Mesh& mesh, const RayCaster& caster, std::uint32_t vertex,
                      const Eigen::Vector3d& view, const Environment& env,
                      const ReferenceOptions& o, Scratch& sc) {
  const std::uint64_t seed = pair_seed(o.seed, vertex, view);
  const Eigen::Matrix3d F0 = vertex_frame(mesh, vertex);
  const Eigen::Vector3d x0 = mesh.positions[vertex].cast<double>();
  // The frame is orthonormal to float rounding; brdf wants unit length to 2e-6.
  const Eigen::Vector3d v0 = (F0.transpose() * view).normalized();
  std::uint64_t rays = 0;
  // Mean and standard error over the paths (Welford's update, stable for any count).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), m2 = Eigen::Vector3d::Zero();
  std::size_t count = 0;
  for (std::size_t begin = 0, chunk = 0; begin < o.samples; begin += kPathChunk, ++chunk) {
    const std::size_t n = std::min(kPathChunk, o.samples - begin);
    sc.paths.assign(n, Path{x0, F0, v0, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero(),
                            Eigen::Vector3d::Zero(), v0.z() > 0.0, mesh.normals[vertex],
                            caster.vertex_errors()[vertex]});
    Rng rng(mix64(seed ^ mix64(chunk)));
    rays += trace_chunk(mesh, caster, env, o, rng, sc);
    for (const Path& p : sc.paths) {
      ++count;
      const Eigen::Vector3d delta = p.sum - mean;
      mean += delta / static_cast<double>(count);
      m2 += delta.cwiseProduct(p.sum - mean);
    }
  }
  PairResult r{mean, Eigen::Vector3d::Zero(), rays};
  if (count > 1)
    r.std_error =
        (m2 / (static_cast<double>(count - 1) * static_cast<double>(count))).cwiseSqrt();
  return r;
}

}  // namespace

ReferenceResult reference_radiance(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                   const std::vector<Eigen::Vector3d>& views,
                                   const Environment& env, const ReferenceOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(mesh, vertices, views, env, o);
  ReferenceResult out;
  const std::size_t E = vertices.size();
  out.radiance.assign(E, Eigen::Vector3d::Zero());
  out.std_error.assign(E, Eigen::Vector3d::Zero());
  if (E == 0) return out;
  const RayCaster caster(mesh);

  const std::size_t hw = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t T = std::min(E, o.threads > 0 ? static_cast<std::size_t>(o.threads) : hw);
  std::atomic<std::size_t> next{0};
  std::atomic<std::uint64_t> rays{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    try {
      Scratch sc;
      for (std::size_t i; (i = next.fetch_add(1)) < E;) {
        const std::uint32_t vtx = vertices[i];
        const Eigen::Vector3d view =
            views.empty() ? mesh.normals[vtx].cast<double>().normalized()
                          : (views.size() == 1 ? views[0] : views[i]).normalized();
        const PairResult r = trace_pair(mesh, caster, vtx, view, env, o, sc);
        out.radiance[i] = r.mean;
        out.std_error[i] = r.std_error;
        rays += r.rays;
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      next = E;  // stop the other workers early
    }
  };
  std::vector<std::thread> threads;
  for (std::size_t t = 1; t < T; ++t) threads.emplace_back(work);
  work();
  for (auto& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  out.rays = rays.load();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

Environment sh_environment(int order, const Eigen::MatrixX3d& coeffs) {
  if (order < 1 || order > sh::kMaxOrder)
    throw std::invalid_argument("sh_environment: order " + std::to_string(order) +
                                " outside [1, " + std::to_string(sh::kMaxOrder) + "]");
  if (coeffs.rows() != sh::num_coeffs(order))
    throw std::invalid_argument("sh_environment: coeffs has " + std::to_string(coeffs.rows()) +
                                " rows, expected order^2 = " +
                                std::to_string(sh::num_coeffs(order)));
  return [order, c = Eigen::MatrixX3d(coeffs)](const Eigen::Vector3d& s) -> Eigen::Vector3d {
    thread_local std::vector<double> y;
    y.resize(static_cast<std::size_t>(sh::num_coeffs(order)));
    sh::evaluate(order, s.normalized(), y.data());
    return c.transpose() * Eigen::Map<const Eigen::VectorXd>(y.data(), c.rows());
  };
}

Environment equirect_environment(const Image& map, EquirectFilter filter) {
  if (map.width <= 0 || map.height <= 0 ||
      map.rgb.size() != 3 * static_cast<std::size_t>(map.width) *
                            static_cast<std::size_t>(map.height))
    throw std::invalid_argument("equirect_environment: empty image or rgb size not 3 W H");
  auto img = std::make_shared<const Image>(map);
  return [img, filter](const Eigen::Vector3d& s) -> Eigen::Vector3d {
    const Eigen::Vector2d uv = sh::equirect_uv(s);
    const int W = img->width, H = img->height;
    auto texel = [&](int x, int y) {
      const float* p = img->pixel(x, y);
      return Eigen::Vector3d(p[0], p[1], p[2]);
    };
    if (filter == EquirectFilter::kNearest) {
      const int x = std::min(W - 1, static_cast<int>(uv.x() * W));
      const int y = std::min(H - 1, static_cast<int>(uv.y() * H));
      return texel(x, y);
    }
    const double fx = uv.x() * W - 0.5;
    const double fy = std::clamp(uv.y() * H - 0.5, 0.0, static_cast<double>(H - 1));
    const double x0f = std::floor(fx), y0f = std::floor(fy);
    const double tx = fx - x0f, ty = fy - y0f;
    const int x0 = (static_cast<int>(x0f) % W + W) % W, x1 = (x0 + 1) % W;
    const int y0 = static_cast<int>(y0f), y1 = std::min(H - 1, y0 + 1);
    return (1 - ty) * ((1 - tx) * texel(x0, y0) + tx * texel(x1, y0)) +
           ty * ((1 - tx) * texel(x0, y1) + tx * texel(x1, y1));
  };
}

}  // namespace prt
