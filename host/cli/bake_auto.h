// prt bake --auto --target-error E: choose the bake's settings from the scene (issue 6, "model
// only what the scene requires"), each with the reason, from closed forms and a pilot of rays.
//
// E is a relative RMS radiance error: sqrt(sum |L_prt - L_ref|^2 / sum |L_ref|^2) over vertices
// (and, for glossy files, views 20-60 degrees off the normal), against the reference integrator
// (host/reference.h) under the chosen environment (`--env`, default the built-in sky) turned
// onto the bake's up axis (base.up: render::scene_lighting, as the renderer shows it):
// exactly what `prt reference` measures (docs/tradeoff.md). The plan gives each error source
// a share E/2 (truncation and sampling are independent, so they add in quadrature to < E):
//  - kind: vectors for Lambert, exit matrices otherwise;
//  - light order: the smallest n whose lost share of the environment's energy, weighted by the
//    material's zonal filter (clamped cosine for Lambert, the lobe's zonal coefficients
//    otherwise: the unshadowed exit radiance's spectrum), has sqrt <= E/2, plus one band when
//    the mesh shadows itself (shadowing spreads transfer into higher bands). With a ringing
//    window (the one the file will be rendered with, host/sh_projection.h) the lost share of
//    order n also counts the window's attenuation of the bands it keeps: band l < n loses
//    (1 - window_factor(l, n))^2 of its energy;
//  - exit order (glossy): the same order (the exit radiance has that spectrum), at most the
//    renderer's 5;
//  - shadows: off when no pilot ray is blocked (a convex mesh), else on;
//  - bounces: while (albedo x blocked fraction)^(b+1), the share a further bounce can add,
//    exceeds E/2 (at most 3); none on a convex mesh;
//  - rays: the measured convergence of the bake's own (stratified) point sets on the pilot:
//    the direct term's estimate with 16, 64 and 256 directions per vertex, e(S) its RMS
//    difference to the 256-ray estimate relative to the RMS radiance, a rate alpha fitted from
//    e(16) / e(64), and S = 64 (e(64) / (E/2))^(1/alpha) rounded up to a power of two in
//    [64, 65536].
//  - rays per vertex (per_vertex, with shadows, on a mesh larger than the pilot): counts from a
//    per-vertex error model fitted on the pilot (bake_auto.cpp, "Rays per vertex"), used when
//    they cast fewer rays than the uniform S, pilot included.
// The compression's cluster and PCA counts: plan_auto_compression (host/cli/compress_auto.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/bake.h"
#include "host/mesh.h"
#include "host/sh_projection.h"
#include "render/environment.h"

namespace prt::cli {

struct AutoChoice {
  std::string option, value, reason;
};

struct AutoPlan {
  BakeOptions options;              // the input's material, device and seed, with the choices
  std::vector<AutoChoice> choices;  // in the order above
  std::uint64_t pilot_rays = 0;     // rays the pilot cast (counted in the bake's `rays`)
  std::string compress_hint;        // the recommended prt compress options
};

// Pilot: up to kAutoPilotVertices vertices spread over the mesh, kAutoPilotRays directions
// each. The mesh needs frames. InputError("--target-error", ...) unless 0 < E < 1.
inline constexpr std::size_t kAutoPilotVertices = 512;
inline constexpr int kAutoPilotRays = 64;
inline constexpr int kAutoVertexPilotRays = 16;  // per-vertex pilot: rays at every vertex
inline constexpr int kAutoMinVertexRays = 16;    // fewest rays a vertex gets per vertex
inline constexpr int kAutoMaxRays = 65536;       // most rays a vertex gets
AutoPlan plan_auto_bake(const Mesh& mesh, const BakeOptions& base, double target_error,
                        const render::Environment& env, bool per_vertex = true,
                        sh::Window window = sh::Window::None);

}  // namespace prt::cli
