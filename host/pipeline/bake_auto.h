// prt bake --auto --target-error E: choose the bake's settings from the scene, modelling only
// what it requires, each with the reason, from closed forms, a probe and a pilot of rays.
//
// E is a relative RMS radiance error: sqrt(sum |L_prt - L_ref|^2 / sum |L_ref|^2) over vertices
// (and, for glossy files, views 20-60 degrees off the normal), against the reference integrator
// (host/bake/reference.h) under the chosen environment (`--env`, default the built-in sky) turned
// onto the bake's up axis (base.up: lighting::scene_lighting, as the renderer shows it):
// exactly what `prt reference` measures (docs/tradeoff.md). The plan gives each error source
// a share E/2 (truncation and sampling are independent, so they add in quadrature to < E):
//  - kind: vectors for Lambert, exit matrices otherwise;
//  - light order and, for matrices, exit order: measured (host/pipeline/truncation_probe.h): the
//    error of converged transfer at every order up to the caps (kAutoMaxVectorLightOrder or
//    kAutoMaxMatrixLightOrder, and the renderer's gl::kMaxExitOrder) on sample (vertex, view)
//    pairs under the map with the mesh's shadows; the cheapest orders (n^2 e^2) within E/2, or
//    the least error with a warning and smaller sampling and compression shares. With a ringing
//    window (the one the file will be rendered with, host/core/sh_projection.h) the probe's SH light
//    is windowed, so its cost is measured with the rest;
//  - shadows: off only when the mesh is proven unable to shadow itself (closed, connected,
//    convex, every vertex's tangent plane above the mesh: host/mesh/mesh_convexity.h), else on;
//    the pilot's blocked fraction (below) does not decide it, as it misses small occluders;
//  - bounces: while (albedo x blocked fraction)^(b+1), the share a further bounce can add,
//    exceeds E/2 (at most 3), the blocked fraction measured by the pilot; none with shadows off;
//  - rays: the measured convergence of the bake's own (stratified) point sets on the pilot:
//    the direct term's estimate with 16, 64 and 256 directions per vertex, e(S) its RMS
//    difference to the 256-ray estimate relative to the RMS radiance, a rate alpha fitted from
//    e(16) / e(64), and S = 64 (e(64) / share)^(1/alpha) rounded up to a power of two in
//    [64, 65536] (share: the sampling share, E/2 unless the truncation took more).
//  - rays per vertex (per_vertex, with shadows, on a mesh larger than the pilot): counts from a
//    per-vertex error model fitted on the pilot (bake_auto.cpp, "Rays per vertex"), used when
//    they cast fewer rays than the uniform S, pilot included.
// The compression's cluster and PCA counts: plan_auto_compression (host/pipeline/compress_auto.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/bake/bake.h"
#include "host/mesh/mesh.h"
#include "host/core/sh_projection.h"
#include "host/lighting/environment.h"

namespace prt::pipeline {

struct AutoChoice {
  std::string option, value, reason;
};

struct AutoPlan {
  BakeOptions options;              // the input's material, device and seed, with the choices
  std::vector<AutoChoice> choices;  // in the order above
  std::uint64_t pilot_rays = 0;     // rays the pilot cast (counted in the bake's `rays`)
  std::string compress_hint;        // the recommended prt compress options
  // The error budget: each part's share and the prediction, relative RMS radiance errors as
  // prt reference measures them. expected_error = sqrt(truncation^2 + sampling^2 +
  // compression_share^2) (the compression's own figure replaces its share once measured).
  // truncation_error: the probe's prediction at the chosen orders (its estimate plus
  // kProbeExpectedSigmas), truncation_bound its upper bound (kProbeConfidence), on which the
  // orders are chosen, truncation_estimate its estimate, which can fall to 0 below the
  // probe's resolution.
  double truncation_error = 0, truncation_bound = 0, truncation_estimate = 0;
  double sampling_error = 0, expected_error = 0;
  double sampling_share = 0, compression_share = 0;
  double probe_noise = 0, probe_seconds = 0;
  std::vector<std::string> warnings;  // targets out of reach within the caps, with figures
};

// Pilot: up to kAutoPilotVertices vertices spread over the mesh, kAutoPilotRays directions
// each. The mesh needs frames. InputError::value("target_error", ...) unless 0 < E < 1.
inline constexpr std::size_t kAutoPilotVertices = 512;
inline constexpr int kAutoPilotRays = 64;
inline constexpr int kAutoVertexPilotRays = 16;  // per-vertex pilot: rays at every vertex
inline constexpr int kAutoMinVertexRays = 16;    // fewest rays a vertex gets per vertex
inline constexpr int kAutoMaxRays = 65536;       // most rays a vertex gets
// The truncation probe: orders probed, (vertex, view) pairs and directions per pair. Vectors
// under a map sample only the blocked directions (TruncationProbeOptions::exact_map), so their
// noise is mostly which vertices are picked: many vertices, few directions each.
inline constexpr int kAutoMaxVectorLightOrder = 16;
inline constexpr int kAutoMaxMatrixLightOrder = 10;  // the bake's matrix limit (host/bake/bake.h)
inline constexpr std::size_t kAutoProbeVertices = 1024, kAutoProbeVerticesMatrix = 256;
inline constexpr int kAutoProbeSamples = 2048, kAutoProbeSamplesMatrix = 32768;
// The check after an --auto bake (host/pipeline/measure.h check_bake): sample vertices, paths
// each, the vertex seed's offset from the bake's seed (so the check's vertices are not the
// probe's), and the standard errors of its squared figure within which the target counts as
// not resolved (the check cannot tell whether the target is met: a warning says so).
inline constexpr std::size_t kAutoCheckVertices = 1024, kAutoCheckSamples = 8192;
inline constexpr std::uint64_t kAutoCheckSeedOffset = 303;
inline constexpr double kAutoCheckSigmas = 2.0;
AutoPlan plan_auto_bake(const Mesh& mesh, const BakeOptions& base, double target_error,
                        const lighting::Environment& env, bool per_vertex = true,
                        sh::Window window = sh::Window::None);

// plan_auto_bake for any material, the planner of `prt bake --auto` and the Python module's
// auto=True: a subsurface medium is planned as what it blurs, the Lambert surface of albedo R_d
// (or its glossy layer with unit albedo, for exit matrices), whose orders and rays resolve the
// irradiance the dipole then spreads (docs/subsurface.md); the plan's options get the medium
// back, with kind diffuse (exit order 0) for a Lambert surface, else exit.
AutoPlan plan_auto_bake_material(const Mesh& mesh, const BakeOptions& base, double target_error,
                                 const lighting::Environment& env, bool per_vertex = true,
                                 sh::Window window = sh::Window::None);

}  // namespace prt::pipeline
