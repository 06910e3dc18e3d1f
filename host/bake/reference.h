// The reference solution: an independent brute-force Monte Carlo integrator of the
// exit radiance at chosen vertices, towards chosen view directions, under an environment given
// as a function of direction. It is what the PRT result (bake, CPCA, evaluation) is measured
// against, so it shares no integration code with the bake (host/bake/bake.cpp,
// host/transfer_kernels.*, kernels/): only the ray tracer (host/rays/ray_caster.h) and the BRDF
// (prt::brdf, host/core/brdf.h). No SH anywhere on the transfer side: the light is evaluated as a
// function of direction, the BRDF pointwise, the visibility ray by ray; the only truncation is
// what the caller's Environment itself contains (sh_environment is band-limited by design).
//
// WHAT IT COMPUTES, at vertex p (mesh frame F_p = (tangent, bitangent, normal), unrotated: the
// frame the bake stores for matrices), towards the world view direction w (towards the eye;
// v = F_p^T w):
//   L(p, v, 0..B) = integral over H of albedo f(v, s) s_z [ D(p, s) + G(p, s) ] ds,
//   D(p, s) = env(F_p s) when shadows are off or the ray from p along F_p s escapes, else 0,
//   G(p, s) = 0 at the last level (B bounces used up) or when the ray escapes; otherwise the
//             ray hits triangle (t_0, t_1, t_2) at barycentrics b and G is the radiance leaving
//             the hit point q towards -d (d = F_p s), L(q, F_q^T(-d), one bounce fewer), with q's
//             position, normal, tangent interpolated from the triangle's vertices by b
//             (normal and tangent renormalised, tangent re-orthogonalised, bitangent = n x t).
//             It is 0 when the ray reaches the hit triangle from behind (d . n_g >= 0, n_g =
//             (p1 - p0) x (p2 - p0), the winding's front: surfaces are one-sided by their
//             geometry, as the bake's bounces are), and 0 through f when -d is at or below q's
//             interpolated horizon (the shading frame orients the BRDF only).
// f is prt::brdf with unit albedo (0 unless v_z > 0 and s_z > 0, so a view at or below p's
// horizon gives exactly 0, for Lambert too) times the material's RGB albedo at every bounce,
// and times the surface point's own albedo when the mesh has a per-vertex one (Mesh::albedo):
// alpha_p at p, at a hit point q the hit triangle's vertex albedos interpolated by b. (The bake
// interpolates the product alpha_{t_i} L(t_i) instead, docs/bake.md: the same to the mesh's
// resolution, like the radiance below.)
// This is the bake's model (host/bake/bake.h): the same direct term with and without shadows (with
// shadows off, D = env(F_p s) for every s, and bounces still cast closest-hit rays), the same
// "bounce adds the hit's exit radiance, nothing from a triangle's back" rule, one material on
// the whole mesh, the bounce count summed 0..B. The one deliberate difference: the bake
// interpolates the radiance of the hit triangle's three VERTICES (sum_i b_i w_i L(t_i, -d),
// Gouraud, w_i the per-vertex horizon test), while this evaluates the radiance at the hit
// POINT itself, the physically right answer. The two agree to the mesh's resolution; the
// difference is part of the bake's discretisation error, which is what a reference must show.
//
// RAYS: the ray-origin rule of host/rays/ray_caster.h (spawn_origin, tnear 0): at the vertex, the
// bake's exact rays (the origin off p along its shading normal by the vertex's float error
// bound, vertex_errors()), so both see the same self-shadowing; at a hit point, the offset is
// along the hit triangle's own geometric normal by the triangle's error bound
// (triangle_spawn_error), to the side the path arrived from (its front: a path arriving at
// a triangle's back has ended): surfaces are opaque and reflect on their front
// only, so a sampled direction that goes below the hit triangle's plane (possible where the
// interpolated normal tilts, near creases) hits that triangle, as a vertex ray below one of its
// triangles does in the bake; started behind the triangle it would pass through (out of a
// closed box, which Reference.ClosedBoxNeverSeesTheEnvironment tests).
//
// ESTIMATOR: path tracing with next-event estimation and multiple importance sampling at every
// vertex of the path (Veach 1997, "Robust Monte Carlo Methods for Light Transport Simulation",
// ch. 9), `samples` independent paths per (vertex, view). At each path vertex (level 0..B,
// local view v, throughput beta) the direct term int albedo f s_z D ds is estimated from two
// directions:
//  - an ENVIRONMENT sample s_e ~ p_env (host/lighting/env_distribution.h: the map's texels by radiance
//    times solid angle) when the Environment carries a distribution and env_sampling is on:
//    beta albedo f(v, s_e) s_e,z env(s_e) w_e / p_env(s_e), with one occlusion ray when
//    shadows are on (none when they are off); nothing when s_e is at or below the horizon;
//  - a BRDF sample s_b ~ p_brdf: beta albedo f s_b,z / p_brdf(s_b) env(s_b) w_b when the ray
//    along s_b escapes (or shadows are off);
// with Veach's power heuristic (exponent 2), w_e = p_env^2 / (p_env^2 + p_brdf^2) and
// w_b = p_brdf^2 / (p_brdf^2 + p_env^2), both densities evaluated exactly for the direction at
// hand (p_env by EnvDistribution::pdf, p_brdf by the mixture below); without env sampling
// w_b = 1. The weights of the two strategies sum to 1 wherever either density is positive, and
// p_brdf covers every direction above the horizon, so the estimator is unbiased whatever the
// distribution (a distribution built from a different map only costs variance). The path then
// continues from the BRDF sample's hit (closest-hit ray; the level-B vertex casts no bounce).
// BRDF directions come from the mixture p_brdf of host/core/brdf_sampling.h (a kCosineMixture
// share of cosine directions, the rest from the material's lobe). The weight f s_z / p_brdf is
// bounded (about (n+2)/(n+1)/(1-c) for Phong), so sharp lobes converge, and the cosine part
// keeps broad lobes and their far tails covered. A BRDF direction with s_z <= 0 or zero
// weight ends the path.
// Without env sampling (no distribution, env_sampling off, an empty distribution) this is
// plain BRDF-sampled path tracing, which finds a small bright source (a sun) rarely: its error
// bars are then unreliable (rare large values the sample variance misses).
// Per path the RGB radiance estimate is recorded; the result is their mean and the standard
// error of the mean, sqrt(sample variance / samples): an honest 1-sigma error bar (plain Monte
// Carlo, independent paths; no quasi-random points, so the error bar is valid for any integrand
// whose per-path values have a finite variance, which env sampling gives a map's sun).
//
// SUBSURFACE (a material with a medium, host/core/dipole.h): the dipole model by brute force
// over every vertex, from this integrator's own irradiance at each (reference.cpp
// run_subsurface has the formula and the sample counts).
//
// DETERMINISM: the random streams of a (vertex, view) pair are seeded by a hash of (seed,
// vertex index, the bit patterns of the normalised view in double, the index of the chunk of
// 4096 paths), so results do not depend on the thread count, on the order of the list, or on
// which other pairs are in it; a repeated pair gives the same result (and is therefore not an
// independent estimate). Every level draws the same count of uniforms per live path whatever
// `bounces` is, so a path's first levels do not depend on `bounces`, and with the same seed one
// more bounce only adds light to every path.
//
// Thread safety: reference_radiance may be called from several threads at once (it builds its
// own RayCaster); the Environment it is given is called from `threads` threads at once and must
// be thread-safe (the helpers below are: they only read their captured data).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "host/core/brdf.h"
#include "host/lighting/env_distribution.h"
#include "host/core/image.h"
#include "host/mesh/mesh.h"

namespace prt {

// RGB radiance arriving from world direction s (unit, pointing away from the surface towards
// the source). Must be thread-safe and return finite values.
using RadianceFunction = std::function<Eigen::Vector3d(const Eigen::Vector3d& s)>;

// The light the reference integrates: the radiance function and, optionally, a distribution to
// importance-sample it by (host/lighting/env_distribution.h). The distribution should follow the
// function (built from the map it reads, or from a sampled copy of an analytic function) for
// low variance; the estimator is unbiased with any distribution (file comment). Implicitly
// made from any callable, so a lambda is an Environment without a distribution.
struct Environment {
  RadianceFunction radiance;
  std::shared_ptr<const EnvDistribution> distribution;  // null: BRDF sampling only
  // World direction = distribution_to_world * the distribution's direction (a rotation: the
  // scene's up axis, host/lighting/environment.h up_rotation); identity when the map's frame is the
  // world's.
  Eigen::Matrix3d distribution_to_world = Eigen::Matrix3d::Identity();

  Environment() = default;
  template <class F>
  requires(!std::is_same_v<std::remove_cvref_t<F>, Environment> &&
           std::is_constructible_v<RadianceFunction, F>)
      Environment(F&& f, std::shared_ptr<const EnvDistribution> d = nullptr)  // implicit on purpose
      : radiance(std::forward<F>(f)), distribution(std::move(d)) {}

  Eigen::Vector3d operator()(const Eigen::Vector3d& s) const { return radiance(s); }
  explicit operator bool() const { return static_cast<bool>(radiance); }
};

// Upper bounds of the options: 16 bounces as the bake (host/bake/bake.h); 2^31 paths per pair.
inline constexpr int kMaxReferenceBounces = 16;
inline constexpr std::size_t kMaxReferenceSamples = std::size_t{1} << 31;

struct ReferenceOptions {
  Material material;           // with albedo (host/core/brdf.h); validated as brdf() does
  int bounces = 0;             // interreflection bounces, in [0, kMaxReferenceBounces]
  bool shadows = true;         // false: the direct term sees the environment in every direction
  std::size_t samples = 4096;  // paths per (vertex, view), in [1, kMaxReferenceSamples]
  std::uint64_t seed = 1;
  int threads = 0;  // worker threads; 0 = std::thread::hardware_concurrency()
  // Next-event estimation from the Environment's distribution (file comment); false, or an
  // Environment without one, samples the BRDF only.
  bool env_sampling = true;
};

struct ReferenceResult {
  // One entry per requested vertex, in the order asked: the mean RGB exit radiance and the
  // standard error of that mean (0 when samples == 1, where no variance can be estimated).
  std::vector<Eigen::Vector3d> radiance;
  std::vector<Eigen::Vector3d> std_error;
  std::uint64_t rays = 0;  // every ray cast (occlusion and closest hit), all levels
  double seconds = 0;      // wall time, ray caster build included
};

// Exit radiance at mesh vertices `vertices[i]` towards the world view directions `views`:
//  - views.size() == vertices.size(): views[i] is the view of entry i;
//  - views.size() == 1: one view shared by every entry;
//  - views empty: each vertex's own normal (the natural view for Lambert, whose radiance does
//    not depend on it).
// Views need not be unit (they are normalised; zero or non-finite is an error). A vertex may be
// listed several times (e.g. with different views). The mesh needs positions, triangles and
// frames (host/mesh/mesh_frames.h compute_frames); the frames are used as they are.
// Cost: at most samples * (1 + bounces) rays per entry, twice that with env sampling and
// shadows (one occlusion ray per environment sample); memory ~1 MiB per thread (paths are
// traced in fixed chunks of 4096, each from its own seeded stream).
// Throws std::invalid_argument for: a mesh without frames or triangles (RayCaster's InputError
// for a malformed one), a vertex index out of range, a views size other than 0, 1 or
// vertices.size(), a zero or non-finite view, an empty env, options out of range or an invalid
// material (prt::brdf's check). An empty `vertices` gives an empty result (no ray caster built
// when nothing is asked). A non-finite env value propagates into the result (NaN in, NaN out).
ReferenceResult reference_radiance(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                   const std::vector<Eigen::Vector3d>& views,
                                   const Environment& env, const ReferenceOptions& options);

// Two environments along the same paths: the paths (directions, environment samples drawn
// from `first`'s distribution, rays) are those reference_radiance(first) traces, and each
// path's estimate is evaluated under both lights. `first` and `second` are then exactly the
// results reference_radiance would give for first, and for second traced with first's
// distribution (unbiased for both: file comment), and `difference` is first - second with its
// own standard error, which is far smaller than the two results' independent errors combined
// when the lights are close (common random numbers). rays and seconds are the shared trace's,
// the same in all three. Preconditions and errors as reference_radiance, and an empty `second`
// is an error too.
struct ReferencePair {
  ReferenceResult first, second, difference;
};
ReferencePair reference_radiance_pair(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                      const std::vector<Eigen::Vector3d>& views,
                                      const Environment& first, const Environment& second,
                                      const ReferenceOptions& options);

// Any number of environments along the same paths, as reference_radiance_pair: `others[j]` and
// `differences[j]` are exactly the `second` and `difference` reference_radiance_pair(first,
// others[j]) gives, and `first` its `first`, for the cost of one trace (plus one evaluation of
// each light per gathered sample). Errors as reference_radiance_pair for each of `others`.
struct ReferenceSet {
  ReferenceResult first;
  std::vector<ReferenceResult> others, differences;
};
ReferenceSet reference_radiance_set(const Mesh& mesh, const std::vector<std::uint32_t>& vertices,
                                    const std::vector<Eigen::Vector3d>& views,
                                    const Environment& first,
                                    const std::vector<Environment>& others,
                                    const ReferenceOptions& options);

// The environment L(s) = sum_j c_j y_j(s) per channel (host/core/sh.h convention), coeffs of
// order^2 x 3 as sh::project_equirect returns them, so a reference and a PRT render see the
// same band-limited light (the SH truncation of the LIGHT is then shared on purpose; only the
// transfer side differs). Values can be negative where the SH ring, so it carries no
// distribution of its own (alone it is BRDF-sampled: smooth light needs no more; as the second
// light of reference_radiance_pair it is traced with the first light's distribution). Throws
// std::invalid_argument for an order outside [1, sh::kMaxOrder] or coeffs not order^2 x 3.
Environment sh_environment(int order, const Eigen::MatrixX3d& coeffs);

// The environment read from an equirectangular map (host/core/sh_projection.h convention: row 0 the
// zenith +z, column 0 starting at +x then +y), a copy of the image held by the returned
// function, with the EnvDistribution of the same map and filter (host/lighting/env_distribution.h), so
// environment samples' densities follow the radiance actually read. Throws
// std::invalid_argument for an empty image, one whose rgb size is not 3 W H, or a non-finite
// pixel.
Environment equirect_environment(const Image& map,
                                 EquirectFilter filter = EquirectFilter::kBilinear);

// An analytic radiance function with the distribution of `map`, its samples at the pixel centres
// (e.g. lighting::default_environment_map for lighting::default_environment_radiance), read
// bilinearly. Throws std::invalid_argument for an empty f or a map EnvDistribution refuses.
Environment sampled_environment(RadianceFunction f, const Image& map);

}  // namespace prt
