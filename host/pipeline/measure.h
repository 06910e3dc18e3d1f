// Measuring PRT radiance against the reference integrator (host/bake/reference.h), shared by
// `prt bench tradeoff` (host/cli/cmd_tradeoff.cpp) and `prt reference` (cmd_reference.cpp).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "host/io/bake_file.h"
#include "host/cpca/cpca.h"
#include "host/mesh/mesh.h"
#include "host/bake/reference.h"
#include "host/lighting/environment.h"
#include "render/cpu/shading.h"

namespace prt::pipeline {

// Where the error is measured: sample vertices, each with a world view direction: the normal
// for diffuse transfer, a direction 20-60 degrees off the normal (random azimuth) for glossy,
// so that the lobe's shape matters. The vertices are a stratified sample, uniform over the
// mesh's vertices: normal_order(up) cut into `count` equal runs, one uniform pick in each, so each
// vertex is picked with probability count / V and an unweighted mean over the picks estimates
// the mean over all vertices, with less spread than independent picks where the error follows
// the normal (a small bright light lights the vertices that face it). Deterministic for a seed;
// a mesh turned with its up axis gets the same vertices. The mesh needs frames.
struct Samples {
  std::vector<std::uint32_t> vertices;
  std::vector<Eigen::Vector3d> views;  // world, unit
};
Samples pick_samples(const Mesh& mesh, std::size_t count, bool glossy, std::uint64_t seed,
                     char up = 'z');

// The mesh's vertex indices sorted along a Morton curve over the octahedral map of their
// normals in the environment's frame (up_rotation(up)^T n; ties by index): neighbours in the
// order have close normals. InputError::value("up", ...) for a bad axis, as up_rotation.
std::vector<std::uint32_t> normal_order(const Mesh& mesh, char up = 'z');

// The PRT radiance of one vertex's transfer x (channels x rows x cols, as BakeHeader says)
// towards world view w under lighting l (lighting::Lighting, channel-major RGB), in double:
// diffuse t_c . l_c, exit y(F_p^T w) . (M_c l_c).
Eigen::Vector3d prt_radiance(const BakeHeader& h, const Mesh& mesh, std::uint32_t p, const float* x,
                             const Eigen::Vector3d& w, const lighting::Lighting& l);

// The environment as the reference integrator sees it in a scene with up axis `up`: the
// built-in sky's analytic function (lighting::default_environment_radiance), or the map read
// bilinearly (equirect_environment), each with the distribution of its map to sample it by
// (host/bake/reference.h Environment), as a function of the world direction s evaluated at
// up_rotation(up)^T s, the frame lighting::scene_lighting and the renderer use. InputError::value("up",
// ...) for a bad axis.
Environment reference_environment(const lighting::Environment& env, char up = 'z');

// l's coefficients as an l.order^2 x 3 matrix (column c: channel c), the layout of
// sh::project_equirect.
Eigen::MatrixX3d lighting_coefficients(const lighting::Lighting& l);

// The band-limited environment a PRT render lights with: sh_environment of l's coefficients (all
// of l.order^2 per channel), as the reference's second light (reference_radiance_pair), so that
// the lighting part of an error is measured along the same paths as the full environment.
Environment lighting_environment(const lighting::Lighting& l);

// The reference's own relative standard error over its samples: sqrt(sum |std_error|^2 /
// sum |radiance|^2) (0 for an all-zero result).
double relative_noise(const ReferenceResult& r);

// The compression's part of the radiance error: relative_rms of the CPCA reconstruction's
// radiance against the uncompressed transfer's, under lighting `l` (order = the bake's light
// order), at `count` pairs of pick_samples(seed). The bake's header and mesh describe `model`.
double compression_radiance_error(const BakeFile& bake, const cpca::Model& model,
                                  const lighting::Lighting& l, std::size_t count,
                                  std::uint64_t seed);

// The reference's paths use the sample seed plus this offset unless told otherwise (prt
// reference --reference-seed), so that they do not repeat the sample choice's stream.
inline constexpr std::uint64_t kReferencePathSeedOffset = 17;

// The reference's options for a PRT file's scene: its material (with albedo), bounces and
// shadows, `samples` paths per pair drawn with `path_seed`, environment sampling on.
ReferenceOptions scene_reference_options(const Material& material, int bounces, bool shadows,
                                         std::size_t samples, std::uint64_t path_seed);

// A bake's total error as `prt reference` measures it: relative_rms of the PRT radiance (the
// CPCA reconstruction when `model` is given, else the uncompressed transfer) under
// lighting::scene_lighting(env, light order, the file's up, window) against the reference with
// `material`, the file's bounces and shadows, and the full environment
// (reference_environment), at `count` pairs of pick_samples(seed) with `samples` paths each.
// `corrected` removes the reference's own noise in quadrature, sqrt(max(0, total^2 - noise^2)):
// the expected squared difference against a noisy reference is the true squared error plus
// the noise's. corrected_sq_std_error is the standard error of corrected^2 as an estimate of the
// true squared error, over the sampled vertices and the reference's paths (the ratio estimator's
// spread, sum_i (a_i - c^2 b_i)^2 V / (V - 1) / (sum_i b_i)^2 with a_i = |prt_i - ref_i|^2 -
// |se_i|^2 and b_i = |ref_i|^2): what says whether a target is resolved. Exit and diffuse bakes
// only (InternalError for incident).
struct BakeCheck {
  double total = 0, noise = 0, corrected = 0, corrected_sq_std_error = 0, seconds = 0;
  std::size_t vertices = 0, samples = 0;
};
BakeCheck check_bake(const BakeFile& bake, const cpca::Model* model, const Material& material,
                     const lighting::Environment& env, sh::Window window, std::size_t count,
                     std::size_t samples, std::uint64_t seed);

// sqrt(sum |a - b|^2 / sum |b|^2); 0 when b is all zero.
double relative_rms(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b);

}  // namespace prt::pipeline
