#include "host/bake/reference.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/brdf_sampling.h"
#include "host/core/parallel.h"
#include "host/core/random.h"
#include "host/mesh/mesh_scale.h"
#include "host/rays/ray_caster.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"

namespace prt {
namespace {


// ---- Random numbers: SplitMix64 (host/core/random.h), its own streams, so that nothing is
// shared with the bake's Sobol points. 2^64 period per stream; plenty for ~10^9 draws per
// (vertex, view).
using Rng = SplitMix64;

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

// Veach's power heuristic (exponent 2): the weight of the strategy with density `a` at a
// direction the other strategy would draw with density `b`. The two weights of a direction
// sum to 1 wherever a + b > 0.
double power_heuristic(double a, double b) {
  const double a2 = a * a, b2 = b * b;
  return a2 > 0.0 ? a2 / (a2 + b2) : 0.0;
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
  if (!mesh.has_frames()) fail("the mesh has no frames (host/mesh/mesh_frames.h compute_frames)");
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
  Eigen::Vector3d x;     // current surface point
  Eigen::Matrix3d F;     // its frame
  Eigen::Vector3d v;     // view, local to F
  Eigen::Vector3d beta;  // throughput: product of albedo * weight so far
  Eigen::Vector3d d;     // world direction of the current level's BRDF ray
  double pdf_brdf;       // its density
  bool alive;
  Eigen::Vector3f n_g, p_error;  // x's ray-origin rule inputs (host/rays/ray_caster.h spawn_origin)
  // x's albedo: the material's times the mesh's per-vertex albedo (at a hit point interpolated
  // over the triangle by its barycentrics), host/bake/reference.h.
  Eigen::Vector3d albedo;
};

// An environment sample waiting for its occlusion ray: the path, the world direction and the
// scalar factor f s_z w_e / p_env (times the path's beta and albedo when it is visible).
struct EnvRay {
  std::size_t path;
  Eigen::Vector3d dir;
  Eigen::Vector3d factor;  // beta albedo f s_z w_e / p_env
};

struct Scratch {
  std::vector<Path> paths;
  std::vector<Eigen::Vector3d> sums;  // paths x lights: the radiance each path gathered per light
  std::vector<std::size_t> active;
  std::vector<Eigen::Vector3f> origins, dirs;
  std::vector<RayHit> hits;
  std::vector<std::uint8_t> visible;
  std::vector<EnvRay> env_rays;
  std::vector<Eigen::Vector3f> env_origins, env_dirs;
  std::vector<std::uint8_t> env_visible;
};

// The environments one trace evaluates along the same paths: all[0] (the first), whose
// distribution (when used) draws the environment samples, then the others; `dist` is the
// distribution in use (null: BRDF sampling only).
struct Lights {
  std::vector<const Environment*> all;
  const EnvDistribution* dist;
  Eigen::Matrix3d to_world;  // the distribution's frame (Environment::distribution_to_world)
};

// Adds factor * L(dir) to path k's sum under each environment.
void gather(Scratch& sc, std::size_t k, const Eigen::Vector3d& factor, const Eigen::Vector3d& dir,
            const Lights& lights) {
  const std::size_t n = lights.all.size();
  for (std::size_t j = 0; j < n; ++j)
    sc.sums[k * n + j] += factor.cwiseProduct((*lights.all[j])(dir));
}

// Mean and standard error of each estimated quantity, in this order: the first environment's
// radiance, each other one's, and each difference first - other.
struct PairResult {
  std::vector<Eigen::Vector3d> mean, std_error;
  std::uint64_t rays;
};

// Paths are traced in chunks of this many, each chunk level by level (a wavefront: one batch
// of rays per level, so Embree sees batches and memory stays ~1 MiB per thread whatever
// `samples` is). Each chunk draws from its own stream, seeded by (pair, chunk index), so the
// first levels' directions of a path do not depend on the bounce count (tests rely on it:
// one more bounce only adds to every path).
constexpr std::size_t kPathChunk = 4096;

// The origin of every ray (bounce or occlusion) leaving the path's surface point: the
// ray-origin rule of host/rays/ray_caster.h (spawn_origin; host/bake/reference.h, RAYS), with tnear =
// kSpawnTnear, always on the side of p.n_g, which faces the way the path arrived (at a vertex:
// its shading normal). A reflected ray that leaves below that plane (possible where the
// interpolated shading normal tilts away from the triangle's own) goes into the surface and
// hits it, instead of starting on the far side of the wall. The one place that rule is applied.
Eigen::Vector3f ray_origin(const Path& p) {
  return spawn_origin(p.x.cast<float>(), p.n_g, p.p_error, p.n_g);
}

// The albedo at barycentrics (u, v) of triangle tri: the material's, times the per-vertex albedo
// interpolated there when the mesh has one.
Eigen::Vector3d surface_albedo(const Mesh& mesh, const ReferenceOptions& o,
                               const std::array<std::uint32_t, 3>& tri, double u, double v) {
  const Eigen::Vector3d material = o.material.albedo.cast<double>();
  if (!mesh.has_albedo()) return material;
  const Eigen::Vector3d a = (1.0 - u - v) * mesh.albedo[tri[0]].cast<double>() +
                            u * mesh.albedo[tri[1]].cast<double>() +
                            v * mesh.albedo[tri[2]].cast<double>();
  return material.cwiseProduct(a);
}

// Traces paths [0, n) of `sc.paths` (already initialised at the vertex); adds each path's
// radiance to its `sum`s. Returns the rays cast.
std::uint64_t trace_chunk(const Mesh& mesh, const RayCaster& caster, const Lights& lights,
                          const ReferenceOptions& o, Rng& rng, Scratch& sc) {
  const EnvDistribution* dist = lights.dist;
  const float tnear = kSpawnTnear;
  std::uint64_t rays = 0;
  for (int level = 0; level <= o.bounces; ++level) {
    const bool last = level == o.bounces;
    sc.active.clear();
    sc.origins.clear();
    sc.dirs.clear();
    sc.env_rays.clear();
    sc.env_origins.clear();
    sc.env_dirs.clear();
    for (std::size_t k = 0; k < sc.paths.size(); ++k) {
      Path& p = sc.paths[k];
      if (!p.alive) continue;
      const Eigen::Vector3d beta_albedo = p.beta.cwiseProduct(p.albedo);
      // Next-event estimation: one environment sample (two uniforms, drawn for every live
      // path so that the stream does not depend on what the sample finds).
      if (dist) {
        const double u1 = rng.uniform(), u2 = rng.uniform();
        EnvSample e = dist->sample(u1, u2);
        e.direction = (lights.to_world * e.direction).normalized();
        const Eigen::Vector3d s = (p.F.transpose() * e.direction).normalized();
        const double f = s.z() > 0.0 ? brdf(o.material, p.v, s) : 0.0;
        if (f > 0.0) {
          const double w = power_heuristic(e.pdf, brdf_pdf(o.material, p.v, s));
          const Eigen::Vector3d factor = beta_albedo * (f * s.z() * w / e.pdf);
          if (!o.shadows) {
            gather(sc, k, factor, e.direction, lights);
          } else {
            sc.env_rays.push_back({k, e.direction, factor});
            sc.env_origins.push_back(ray_origin(p));
            sc.env_dirs.push_back(e.direction.cast<float>());
          }
        }
      }
      const double u0 = rng.uniform(), u1 = rng.uniform(), u2 = rng.uniform();
      const BrdfSample smp = sample_brdf(o.material, p.v, u0, u1, u2);
      if (!(smp.weight > 0.0)) {
        p.alive = false;
        continue;
      }
      p.beta = beta_albedo * smp.weight;
      p.d = (p.F * smp.s).normalized();
      p.pdf_brdf = smp.pdf;
      sc.active.push_back(k);
      sc.origins.push_back(ray_origin(p));
      sc.dirs.push_back(p.d.cast<float>());
    }
    if (const std::size_t ne = sc.env_rays.size(); ne > 0) {
      sc.env_visible.resize(ne);
      caster.occluded(sc.env_origins.data(), sc.env_dirs.data(), ne, tnear, sc.env_visible.data());
      rays += ne;
      for (std::size_t i = 0; i < ne; ++i)
        if (sc.env_visible[i]) {
          const EnvRay& r = sc.env_rays[i];
          gather(sc, r.path, r.factor, r.dir, lights);
        }
    }
    const std::size_t n = sc.active.size();
    if (n == 0) break;
    // The BRDF ray's escape, with its MIS weight (the env density only looked up here).
    auto add_escape = [&](std::size_t k) {
      const Path& p = sc.paths[k];
      const double w =
          dist ? power_heuristic(p.pdf_brdf, dist->pdf(lights.to_world.transpose() * p.d)) : 1.0;
      if (w > 0.0) gather(sc, k, p.beta * w, p.d, lights);
    };
    if (last && !o.shadows) {  // nothing to trace: the environment in every direction
      for (std::size_t k : sc.active) add_escape(k);
      break;
    }
    if (last) {
      sc.visible.resize(n);
      caster.occluded(sc.origins.data(), sc.dirs.data(), n, tnear, sc.visible.data());
      rays += n;
      for (std::size_t i = 0; i < n; ++i)
        if (sc.visible[i]) add_escape(sc.active[i]);
      break;
    }
    sc.hits.resize(n);
    caster.intersect(sc.origins.data(), sc.dirs.data(), n, tnear, sc.hits.data());
    rays += n;
    for (std::size_t i = 0; i < n; ++i) {
      Path& p = sc.paths[sc.active[i]];
      const RayHit& h = sc.hits[i];
      const bool escaped = h.prim == RayHit::kNoHit;
      if (escaped || !o.shadows) add_escape(sc.active[i]);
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
      // Surfaces are one-sided, by the triangle's winding (its geometric normal), as the bake's
      // bounces are (host/bake/bake.cpp): a ray reaching a triangle from behind ends there. The
      // shading frame only orients the BRDF.
      const auto& tri = mesh.triangles[h.prim];
      const Eigen::Vector3f front = (mesh.positions[tri[1]] - mesh.positions[tri[0]])
                                        .cross(mesh.positions[tri[2]] - mesh.positions[tri[0]]);
      if (!(front.cast<double>().dot(p.d) < 0.0)) {
        p.alive = false;
        continue;
      }
      p.x = x;
      p.F = F;
      p.albedo = surface_albedo(mesh, o, tri, h.u, h.v);
      p.v = (F.transpose() * (-p.d)).normalized();
      p.n_g = front.normalized();  // faces the arriving ray
      p.p_error = triangle_spawn_error(mesh, h.prim);
    }
  }
  return rays;
}

PairResult trace_pair(const Mesh& mesh, const RayCaster& caster, std::uint32_t vertex,
                      const Eigen::Vector3d& view, const Lights& lights, const ReferenceOptions& o,
                      Scratch& sc) {
  const std::uint64_t seed = pair_seed(o.seed, vertex, view);
  const Eigen::Matrix3d F0 = vertex_frame(mesh, vertex);
  const Eigen::Vector3d x0 = mesh.positions[vertex].cast<double>();
  // The frame is orthonormal to float rounding; brdf wants unit length to 2e-6.
  const Eigen::Vector3d v0 = (F0.transpose() * view).normalized();
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const Eigen::Vector3d albedo0 =
      mesh.has_albedo() ? Eigen::Vector3d(o.material.albedo.cast<double>().cwiseProduct(
                              mesh.albedo[vertex].cast<double>()))
                        : Eigen::Vector3d(o.material.albedo.cast<double>());
  const std::size_t n_lights = lights.all.size();
  const std::size_t quantities = 2 * n_lights - 1;
  std::uint64_t rays = 0;
  // Means and standard errors over the paths (Welford's update, stable for any count).
  PairResult r;
  r.mean.assign(quantities, zero);
  r.std_error.assign(quantities, zero);
  std::vector<Eigen::Vector3d> m2(quantities, zero), value(quantities);
  std::size_t count = 0;
  for (std::size_t begin = 0, chunk = 0; begin < o.samples; begin += kPathChunk, ++chunk) {
    const std::size_t n = std::min(kPathChunk, o.samples - begin);
    sc.paths.assign(n, Path{x0, F0, v0, Eigen::Vector3d::Ones(), zero, 1.0, v0.z() > 0.0,
                            mesh.normals[vertex], caster.vertex_errors()[vertex], albedo0});
    sc.sums.assign(n * n_lights, zero);
    Rng rng(mix64(seed ^ mix64(chunk)));
    rays += trace_chunk(mesh, caster, lights, o, rng, sc);
    for (std::size_t k = 0; k < n; ++k) {
      ++count;
      const Eigen::Vector3d* sum = &sc.sums[k * n_lights];
      for (std::size_t j = 0; j < n_lights; ++j) {
        value[j] = sum[j];
        if (j > 0) value[n_lights + j - 1] = sum[0] - sum[j];
      }
      for (std::size_t q = 0; q < quantities; ++q) {
        const Eigen::Vector3d delta = value[q] - r.mean[q];
        r.mean[q] += delta / static_cast<double>(count);
        m2[q] += delta.cwiseProduct(value[q] - r.mean[q]);
      }
    }
  }
  r.rays = rays;
  if (count > 1)
    for (std::size_t q = 0; q < quantities; ++q)
      r.std_error[q] =
          (m2[q] / (static_cast<double>(count - 1) * static_cast<double>(count))).cwiseSqrt();
  return r;
}

// The reference under `first` and each of `others` along the same paths: `out` gets the
// quantities of PairResult, 1 + 2 others.size() results.
void run(const Mesh& input, const std::vector<std::uint32_t>& vertices,
         const std::vector<Eigen::Vector3d>& views, const Environment& first,
         const std::vector<const Environment*>& others, const ReferenceOptions& o,
         std::vector<ReferenceResult>& out) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(input, vertices, views, first, o);
  const RangeScaledMesh scaled(input);
  const Mesh& mesh = scaled.mesh();
  for (const Environment* e : others)
    if (!*e) fail("empty second environment");
  const std::size_t E = vertices.size();
  const std::size_t quantities = 1 + 2 * others.size();
  out.assign(quantities, ReferenceResult{});
  for (std::size_t q = 0; q < quantities; ++q) {
    out[q].radiance.assign(E, Eigen::Vector3d::Zero());
    out[q].std_error.assign(E, Eigen::Vector3d::Zero());
  }
  if (E == 0) return;
  const RayCaster caster(mesh);
  std::vector<const Environment*> all{&first};
  all.insert(all.end(), others.begin(), others.end());
  const Lights lights{all,
                      o.env_sampling && first.distribution && !first.distribution->empty()
                          ? first.distribution.get()
                          : nullptr,
                      first.distribution_to_world};

  const unsigned threads = o.threads > 0 ? static_cast<unsigned>(o.threads) : 0u;
  std::vector<Scratch> scratch(parallel_workers(E, threads));
  std::atomic<std::uint64_t> rays{0};
  parallel_for(
      E,
      [&](std::size_t i, unsigned worker) {
        const std::uint32_t vtx = vertices[i];
        const Eigen::Vector3d view = views.empty()
                                         ? mesh.normals[vtx].cast<double>().normalized()
                                         : (views.size() == 1 ? views[0] : views[i]).normalized();
        const PairResult r = trace_pair(mesh, caster, vtx, view, lights, o, scratch[worker]);
        for (std::size_t q = 0; q < quantities; ++q) {
          out[q].radiance[i] = r.mean[q];
          out[q].std_error[i] = r.std_error[q];
        }
        rays += r.rays;
      },
      threads);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (std::size_t q = 0; q < quantities; ++q) {
    out[q].rays = rays.load();
    out[q].seconds = seconds;
  }
}

// A subsurface material (host/core/dipole.h, the bake's model in host/bake/subsurface.h), by
// brute force: the irradiance over pi at every vertex E_j (this reference with Lambert of albedo
// R_d, divided by R_d: its bounces carry R_d, the direct term none), at
// kSubsurfacePointSampleShare of the paths (each vertex's radiance sums hundreds of points,
// whose independent noises average), then at each asked vertex p, per channel,
//   L = disk(R_p) E_p + sum over every other vertex j of R_d(|p - x_j|) A_j E_j
// (A_j a third of its triangles' area, R_p = sqrt(A_p / pi), in double, no tree and no
// cut-off), zero for a view at or below p's horizon; with a glossy layer, F0 times the
// layer's own reference (unit albedo, direct light) plus (1 - F0) L. Standard errors
// propagate: the sum's variance is sum w_j^2 var(E_j) (independent points), plus the layer's.
constexpr std::size_t kSubsurfacePointSampleShare = 16;
constexpr std::size_t kMinSubsurfacePointSamples = 16;

void run_subsurface(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                    const std::vector<Eigen::Vector3d>& views, const Environment& first,
                    const std::vector<const Environment*>& others, const ReferenceOptions& o,
                    std::vector<ReferenceResult>& out) {
  const auto t0 = std::chrono::steady_clock::now();
  const Medium& medium = *o.material.medium;
  validate_medium(medium);
  const Eigen::Vector3d rd = total_diffuse_reflectance(medium);
  {
    ReferenceOptions layer_only = o;
    layer_only.material.medium.reset();
    validate(mesh, vertices, views, first, layer_only);
  }
  const std::size_t V = mesh.positions.size();
  // Irradiance at every vertex, along its normal (a Lambert surface's radiance is the same
  // towards every view above its horizon).
  ReferenceOptions io = o;
  io.material = Material();
  io.material.albedo = rd.cast<float>();
  io.samples = std::max(kMinSubsurfacePointSamples, o.samples / kSubsurfacePointSampleShare);
  std::vector<std::uint32_t> all(V);
  for (std::size_t v = 0; v < V; ++v) all[v] = static_cast<std::uint32_t>(v);
  std::vector<ReferenceResult> irr;
  run(mesh, all, {}, first, others, io, irr);
  for (ReferenceResult& r : irr)
    for (std::size_t v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c) {
        const double k = rd[c] > 0 ? 1 / rd[c] : 0.0;
        r.radiance[v][c] *= k;
        r.std_error[v][c] *= k;
      }
  std::vector<double> area(V, 0.0);
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions[t[0]].cast<double>();
    const double third = (mesh.positions[t[1]].cast<double>() - a)
                             .cross(mesh.positions[t[2]].cast<double>() - a)
                             .norm() /
                         6.0;
    for (int i = 0; i < 3; ++i) area[t[i]] += third;
  }
  Dipole d[3];
  for (int c = 0; c < 3; ++c) d[c] = make_dipole(medium, c);
  const bool layer = o.material.kind != Material::Kind::Lambert;
  const double f0 = layer ? normal_fresnel_reflectance(medium.eta) : 0.0;
  std::vector<ReferenceResult> top;
  if (layer) {
    ReferenceOptions lo = o;
    lo.material.medium.reset();
    lo.material.albedo = Eigen::Vector3f::Ones();
    lo.bounces = 0;
    run(mesh, vertices, views, first, others, lo, top);
  }
  const std::size_t E = vertices.size();
  out.assign(irr.size(), ReferenceResult{});
  for (std::size_t q = 0; q < out.size(); ++q) {
    out[q].radiance.assign(E, Eigen::Vector3d::Zero());
    out[q].std_error.assign(E, Eigen::Vector3d::Zero());
  }
  const unsigned threads = o.threads > 0 ? static_cast<unsigned>(o.threads) : 0u;
  parallel_for(
      E,
      [&](std::size_t i, unsigned) {
        const std::uint32_t p = vertices[i];
        const Eigen::Vector3d view = views.empty()
                                         ? mesh.normals[p].cast<double>().normalized()
                                         : (views.size() == 1 ? views[0] : views[i]).normalized();
        const bool above = view.dot(mesh.normals[p].cast<double>()) > 0;
        const Eigen::Vector3d x = mesh.positions[p].cast<double>();
        std::vector<Eigen::Vector3d> sum(out.size(), Eigen::Vector3d::Zero()),
            var(out.size(), Eigen::Vector3d::Zero());
        if (above)
          for (std::size_t j = 0; j < V; ++j) {
            Eigen::Vector3d w;
            const double r = (mesh.positions[j].cast<double>() - x).norm();
            for (int c = 0; c < 3; ++c)
              w[c] = j == p ? d[c].disk(std::sqrt(area[p] / std::numbers::pi))
                            : d[c].profile(r) * area[j];
            for (std::size_t q = 0; q < out.size(); ++q) {
              sum[q] += w.cwiseProduct(irr[q].radiance[j]);
              var[q] += w.cwiseProduct(irr[q].std_error[j]).cwiseAbs2();
            }
          }
        for (std::size_t q = 0; q < out.size(); ++q) {
          Eigen::Vector3d L = (1 - f0) * sum[q];
          Eigen::Vector3d v2 = (1 - f0) * (1 - f0) * var[q];
          if (layer) {
            L += f0 * top[q].radiance[i];
            v2 += (f0 * top[q].std_error[i]).cwiseAbs2();
          }
          out[q].radiance[i] = L;
          out[q].std_error[i] = v2.cwiseSqrt();
        }
      },
      threads);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (std::size_t q = 0; q < out.size(); ++q) {
    out[q].rays = irr[q].rays + (layer ? top[q].rays : 0);
    out[q].seconds = seconds;
  }
}

// run, or run_subsurface for a material with a medium.
void run_any(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
             const std::vector<Eigen::Vector3d>& views, const Environment& first,
             const std::vector<const Environment*>& others, const ReferenceOptions& o,
             std::vector<ReferenceResult>& out) {
  if (o.material.medium)
    run_subsurface(mesh, vertices, views, first, others, o, out);
  else
    run(mesh, vertices, views, first, others, o, out);
}

}  // namespace

ReferenceResult reference_radiance(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                   const std::vector<Eigen::Vector3d>& views,
                                   const Environment& env, const ReferenceOptions& o) {
  std::vector<ReferenceResult> out;
  run_any(mesh, vertices, views, env, {}, o, out);
  return std::move(out[0]);
}

ReferencePair reference_radiance_pair(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                      const std::vector<Eigen::Vector3d>& views,
                                      const Environment& first, const Environment& second,
                                      const ReferenceOptions& o) {
  std::vector<ReferenceResult> out;
  run_any(mesh, vertices, views, first, {&second}, o, out);
  return {std::move(out[0]), std::move(out[1]), std::move(out[2])};
}

ReferenceSet reference_radiance_set(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                    const std::vector<Eigen::Vector3d>& views,
                                    const Environment& first,
                                    const std::vector<Environment>& others,
                                    const ReferenceOptions& o) {
  std::vector<const Environment*> ptrs;
  for (const Environment& e : others) ptrs.push_back(&e);
  std::vector<ReferenceResult> out;
  run_any(mesh, vertices, views, first, ptrs, o, out);
  ReferenceSet set;
  set.first = std::move(out[0]);
  for (std::size_t j = 0; j < others.size(); ++j) {
    set.others.push_back(std::move(out[1 + j]));
    set.differences.push_back(std::move(out[1 + others.size() + j]));
  }
  return set;
}

Environment sh_environment(int order, const Eigen::MatrixX3d& coeffs) {
  if (order < 1 || order > sh::kMaxOrder)
    throw std::invalid_argument("sh_environment: order " + std::to_string(order) + " outside [1, " +
                                std::to_string(sh::kMaxOrder) + "]");
  if (coeffs.rows() != sh::num_coeffs(order))
    throw std::invalid_argument(
        "sh_environment: coeffs has " + std::to_string(coeffs.rows()) +
        " rows, expected order^2 = " + std::to_string(sh::num_coeffs(order)));
  return [order, c = Eigen::MatrixX3d(coeffs)](const Eigen::Vector3d& s) -> Eigen::Vector3d {
    thread_local std::vector<double> y;
    y.resize(static_cast<std::size_t>(sh::num_coeffs(order)));
    sh::evaluate(order, s.normalized(), y.data());
    return c.transpose() * Eigen::Map<const Eigen::VectorXd>(y.data(), c.rows());
  };
}

Environment equirect_environment(const Image& map, EquirectFilter filter) {
  if (map.width <= 0 || map.height <= 0 ||
      map.rgb.size() !=
          3 * static_cast<std::size_t>(map.width) * static_cast<std::size_t>(map.height))
    throw std::invalid_argument("equirect_environment: empty image or rgb size not 3 W H");
  auto img = std::make_shared<const Image>(map);
  auto dist = std::make_shared<const EnvDistribution>(map, filter);
  RadianceFunction f = [img, filter](const Eigen::Vector3d& s) -> Eigen::Vector3d {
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
  return Environment(std::move(f), std::move(dist));
}

Environment sampled_environment(RadianceFunction f, const Image& map) {
  if (!f) throw std::invalid_argument("sampled_environment: empty radiance function");
  return Environment(std::move(f),
                     std::make_shared<const EnvDistribution>(map, EquirectFilter::kBilinear));
}

}  // namespace prt
