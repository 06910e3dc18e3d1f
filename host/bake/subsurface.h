// The subsurface bake (docs/subsurface.md): the dipole diffusion approximation (host/core/dipole.h)
// with the two-pass method of Jensen and Buhler 2002 ("A Rapid Hierarchical Rendering Technique
// for Translucent Materials"), baked into the same transfer vectors and exit matrices as every
// other material.
//
// Pass 1, irradiance: the mesh vertices are the sample points, each with its area A_j (a third
// of its triangles' areas). Their irradiance transfer t_j (the shadowed irradiance over pi, as a
// vector on the global lighting, interreflected with --bounces off surfaces of albedo R_d, the
// medium's total diffuse reflectance) is the ordinary diffuse bake with a unit-albedo direct
// term (BakeOptions::irradiance).
// Pass 2, the dipole gather, per vertex p and channel c:
//   t_ss,p = self_p t_p + sum over j != p of R_d,c(|p - x_j|) A_j t_j,
// self_p = the dipole's closed-form integral over a disk of area A_p (so a mean free path far
// below the vertex spacing gives R_d t_p, the Lambert bake of albedo R_d), over a kd-tree of the
// points (host/cl/dipole_kernel.h): far nodes stand in for their points (Barnes-Hut:
// bounding radius < kDipoleTheta x distance, and below kDipoleSizeLimit / sigma_tr,max so that
// the profile's exponential varies little across a node), and nothing beyond the radius that
// leaves kDipoleTailFraction of the channel's energy outside. The cost per vertex is then
// bounded by the medium's scale, not by the vertex count (measured in docs/subsurface.md).
// Output: Diffuse, t_ss (3 channels; 1 when the medium is grey). Exit (a glossy layer):
//   M_p = F0 M_layer,p + (1 - F0) sqrt(4 pi) e_0 t_ss,p^T,
// F0 the layer's normal-incidence Fresnel reflectance, M_layer the layer's own exit matrix
// (unit albedo, direct light: the layer's interreflections are not modelled), e_0 the constant
// exit function (y_00 = 1 / sqrt(4 pi)): the medium's light leaves diffusely.
// The gather runs on every device of options.device, each taking chunks of vertices as it
// finishes the last. The single-scattering term is omitted (docs/subsurface.md says why).
#pragma once

#include <string>

#include "host/bake/bake.h"
#include "host/cl/dipole_kernel.h"

namespace prt {

inline constexpr double kDipoleTheta = 0.1;
inline constexpr double kDipoleSizeLimit = 1.0;
inline constexpr double kDipoleTailFraction = 1e-4;

// How the gather walks the points.
struct DipoleTreeOptions {
  double theta = kDipoleTheta;            // 0: no node stands in for its points
  double size_limit = kDipoleSizeLimit;   // in units of 1 / sigma_tr,max
  double tail_fraction = kDipoleTailFraction;  // 0: no cut-off
};

// The gather's input for `mesh` and the irradiance transfer `irradiance` (V x in_channels x
// coeffs), for `medium` in the mesh's units. The scene is in the mesh's range-scaled frame
// (host/mesh/mesh_scale.h: positions x 2^k, coefficients x 2^-k, exact), so that any scale the
// ray passes accept stays within float's range; its gather is the same at every scale.
DipoleScene make_dipole_scene(const Mesh& mesh, const Medium& medium,
                              const std::vector<float>& irradiance, int in_channels, int coeffs,
                              const DipoleTreeOptions& tree = {});

// The kinds a subsurface material allows (InputError::value("kind", ...) as below); called by
// validate_bake_options when the material has a medium.
void check_subsurface_kind(const BakeOptions& options);

// Called by bake() for a material with a medium; same contract. Throws
// InputError::value("kind", ...) for incident transfer, for a glossy layer with kind diffuse,
// and for kind exit without a layer.
BakeFile bake_subsurface(const Mesh& mesh, const BakeOptions& options, BakeStats* stats,
                         const BakeProgress& progress, const DipoleTreeOptions& tree = {});

// The --auto and bake warnings about the medium's scale against the mesh's: "" when neither
// applies, else one line with the figures. `mean_edge` is the mean edge length, `extent` the
// bounding-box diagonal, in the mesh's units.
//  - effectively Lambert: the radius holding 99% of every channel's energy is below half the
//    mean edge (the light leaves where it entered);
//  - larger than the mesh: the radius holding half of some channel's energy exceeds the extent.
enum class MediumScale { Resolved, BelowVertexSpacing, BeyondMesh };
MediumScale classify_medium_scale(const Medium& medium, double mean_edge, double extent,
                                  std::string* message);
double mean_edge_length(const Mesh& mesh);

}  // namespace prt
