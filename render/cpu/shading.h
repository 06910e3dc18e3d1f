// The CPU side of rendering a .cpca file (docs/render.md; Sloan et al. 2003, section 6): the
// per-frame cluster constants and the reference per-vertex radiance the GPU must reproduce.
// No GL here: render/gl/gl_renderer.h uploads these constants and evaluates the same formula in
// its vertex shader; tests compare the two.
//
// Conventions (host/core/sh.h): lighting is an RGB SH vector in the world frame, 3 x N_l floats
// (channel-major: red's N_l coefficients, then green's, then blue's). A transfer with one
// channel is applied to each light channel; a transfer with three channels applies channel c
// to light channel c.
//
// Per-frame constants, for cluster k, term i = 0 (the mean) .. max_pca, light channel c and
// row r (N_r rows for exit matrices, 1 for diffuse vectors):
//   E[k][i][c][r] = sum_j B^k_i[tc][r][j] * l_c[j]     (tc = c with 3 transfer channels, else 0)
// where B^k_0 is cluster k's mean and B^k_i its i-th PCA vector, each viewed as
// channels x rows x cols. Terms i > n'_k are zero. Cost: K (max_pca + 1) 3 N_r N_l multiply-adds.
// Per vertex p in cluster k with weights w_p:
//   e_p[c][r] = E[k][0][c][r] + sum_{i=1..n'_k} w_p^i E[k][i][c][r]
// Radiance of vertex p towards the eye, per light channel c:
//   diffuse:  e_p[c][0];
//   exit:     sum_r y_r(v_local) e_p[c][r], v_local = horizon_view(F_p^T normalize(eye - x_p)),
//             F_p the file's (tangent, bitangent, normal) of the vertex, y of the file's exit
//             order;
//   incident: a_c sum_r u_r(v_local) e_p[c][r], u the weights of a run-time lobe with albedo a
//             (render/cpu/lobe.h: Lambert or Phong, chosen at run time, evaluated about the mirror
//             direction of v_local), rows = N_l (the transferred incident radiance's SH).
// Every kind's radiance is then multiplied per channel by the vertex's own albedo alpha_p when
// the file has a per-vertex albedo (CpcaHeader::albedo, Mesh::albedo; 1 otherwise): the
// transfer leaves it out (host/bake/bake.h), in every function below.
// The incident functions take the lobe as `incident_lobe` (required for incident files, of the
// file's light order: InternalError otherwise; ignored for the other kinds).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/io/cpca_file.h"
#include "host/lighting/lighting.h"
#include "render/cpu/lobe.h"

namespace prt::render {

// The local view the exit and incident rows are evaluated at: v itself on or above the horizon
// (v_z >= 0); below it (a silhouette, where the vertex's normal turns away from the eye), the
// horizon direction of the same azimuth, (v_x, v_y, 0) normalised, or +x when v has no azimuth.
// The exit fit is constrained over the upper hemisphere only; below it the SH are unconstrained
// (docs/render.md, "Views below the horizon"). The GLSL applies the same rule.
Eigen::Vector3d horizon_view(const Eigen::Vector3d& v);

struct ClusterConstants {
  std::size_t clusters = 0;
  int terms = 0;              // max_pca + 1
  int rows = 0;               // N_r (1 for diffuse)
  std::vector<float> values;  // clusters x terms x 3 x rows, row-major
};

// Throws InputError(subject "lighting", ...) when lighting.order differs from the file's light
// order or rgb.size() != 3 N_l. Accumulates in double, stores float. The light order is not
// capped (cost above).
ClusterConstants compute_constants(const CpcaFile& file, const lighting::Lighting& lighting);

// Reference radiance of every vertex towards `eye` (world position): rgb holds V x 3 floats.
// Accumulates in double. Precondition: constants computed from this file (InternalError if the
// sizes disagree).
void vertex_radiance(const CpcaFile& file, const ClusterConstants& constants,
                     const Eigen::Vector3d& eye, std::vector<float>* rgb,
                     const IncidentLobe* incident_lobe = nullptr);

// The same from the uncompressed transfer stored in the file (file.header.has_reference; else
// InputError("cpca", "... --keep-uncompressed ...")): the ground truth of the viewer's
// "uncompressed" mode.
void vertex_radiance_uncompressed(const CpcaFile& file, const lighting::Lighting& lighting,
                                  const Eigen::Vector3d& eye, std::vector<float>* rgb,
                                  const IncidentLobe* incident_lobe = nullptr);

// The viewer's "unshadowed" mode: the same material, frames and orders with visibility 1 and
// no interreflection (the bake's direct pass of host/bake/bake.h with V = 1, in closed form):
//   diffuse: t_local,j = albedo (1/pi) int_H y_j(s) s_z ds (clamped-cosine zonal coefficients),
//   exit:    M_local = albedo C G, C = local_operator(material, exit order, light order,
//            projection) (host/core/brdf.h), G = hemisphere_gram(light order) (host/core/hemisphere_gram.h),
// and per vertex the lighting turned into the vertex's frame, l_local = Rot(F_p^T) l_c, so
//   incident: T_local = A, the plain hemisphere Gram matrix A_ij = int_H y_i y_j (the incident
//            bake's direct term with V = 1, host/bake/bake.h), no albedo (the lobe's applies),
//   diffuse radiance_c = t_local . l_local (albedo channel c),
//   exit    radiance_c = y(v_local) . (M_local l_local) (albedo channel c),
//   incident radiance_c = u(v_local) . (A l_local) (the lobe's albedo channel c).
// Material and projection come from the header (material, projection), the albedo from the
// header's bake_options_json field "albedo" ([r, g, b]; absent, or an empty field: 1, 1, 1).
// Built once per file (exit: one local_operator, host/core/brdf.h).
// Per vertex the exit path evaluates (Rot(F_p) (M_local^T y(v_local))) . l_c, the same value
// with one rotation instead of three; the frame is re-orthonormalised in double first.
struct UnshadowedTransfer {
  TransferKind kind = TransferKind::Diffuse;
  int light_order = 0, exit_order = 0;  // exit_order 0 for diffuse
  std::vector<double> local;            // rows x cols, unit albedo (rows 1 for diffuse; then
                                        // zonal: only the m = 0 entries are non-zero, which
                                        // vertex_radiance_unshadowed relies on)
  double albedo[3] = {1, 1, 1};
};
// InputError("cpca", ...) for a material / projection / albedo in the header of a diffuse or
// exit file that host/core/brdf.h refuses (the message names the field).
UnshadowedTransfer unshadowed_transfer(const CpcaFile& file);

// V x 3 floats, accumulated in double; parallel over vertices (host/core/parallel.h). Same
// lighting checks as compute_constants.
void vertex_radiance_unshadowed(const CpcaFile& file, const UnshadowedTransfer& transfer,
                                const lighting::Lighting& lighting, const Eigen::Vector3d& eye,
                                std::vector<float>* rgb,
                                const IncidentLobe* incident_lobe = nullptr);

// The run-time material of an incident file: `spec` as parse_material reads it (lambert or
// phong:EXPONENT), or, when empty, the header's material (the one the bake's bounces used),
// with the header's albedo (bake_options_json "albedo"; absent: 1, 1, 1) either way.
// InputError::value("material", ...) for a file of another kind (its material is baked in: the
// message names the kind and that material), for Ward (spec or header: not a zonal lobe), and
// parse_material's errors for a bad spec; InputError("cpca", ...) for a header material or
// albedo that host/core/brdf.h refuses.
Material incident_material(const CpcaFile& file, const std::string& spec);

}  // namespace prt::render
