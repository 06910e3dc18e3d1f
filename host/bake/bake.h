// The bake: per-vertex transfer vectors (diffuse) and transfer matrices (glossy) from a mesh
// and a material (docs/bake.md), with rays from Embree (host/rays/ray_caster.h) and the
// integration on one or several OpenCL devices (host/cl/transfer_kernels.h).
//
// Method, per vertex p with frame F_p = (tangent, bitangent, normal): for transfer vectors the
// mesh's frame turned about the normal by a per-vertex random azimuth (host/core/sampling.h), so
// that neighbours do not share one sampling pattern; for matrices exactly the mesh's frame, the
// one stored in the file, since their exit side is expressed in it (an anisotropic lobe follows
// the mesh's tangent, and neighbouring matrices stay coherent for CPCA):
//  - S shared local directions s_k: cosine-weighted for vectors, uniform for matrices.
//  - Vectors:  t_local,j = (1/S) sum_k V_p(s_k) y_j(s_k)        (= (1/pi) int_H V y_j z ds)
//  - Matrices: X_local = sum_k V_p(s_k) z_k y(s_k)^T, with z_k = (2 pi / S) C y(s_k) for
//              exiting radiance (C = P_r B P_l, host/core/brdf.h) or (2 pi / S) y(s_k) for
//              transferred incident radiance.
//  - Global light side: every row r is rotated into the global frame, r <- Rot(F_p) r, since
//    r . (Rot(F_p^T) l) = (Rot(F_p) r) . l. The exit side of M_p stays in the local frame:
//    the renderer evaluates y(v_local) . (M_p l), v_local in the file's tangent frame.
//  - Per-vertex albedo (Mesh::albedo, alpha_p; docs/bake.md): no vertex's own albedo is in
//    its transfer (the renderer multiplies by alpha_p), and every bounce gathers the previous
//    bounce times the hit vertices' albedos, alpha_q t^{b-1}_q, interpolated at the hit: the
//    radiance the renderer shows there. Three channels when some vertex is coloured and there
//    are bounces, else one. The material's albedo must then be 1 (validate in bake()).
//  - Albedo: RGB reflectance multiplies each channel (1 channel when R = G = B). Incident
//    matrices leave their own vertex's BRDF, albedo included, to the renderer: their direct term
//    has unit albedo (one channel), only their bounce terms carry the albedo of the vertices
//    the light bounced off (three channels for a coloured albedo with bounces).
//  - Interreflection, bounce b >= 1: closest-hit rays along the same local directions s_k
//    (d = F_p s_k), each hit at barycentrics b_i of triangle (t_0, t_1, t_2); the stored
//    transfer is the sum over b = 0..bounces. One material over the whole mesh.
//    Diffuse: t^b_p = albedo (1/S) sum over hits of t^{b-1} interpolated at the hit, over the
//    hits on a triangle's front (d . ((p1 - p0) x (p2 - p0)) < 0): surfaces are one-sided, a
//    back face blocks the sky but reflects nothing (bake.cpp drop_back_facing_hits).
//    Glossy: the light arriving at p from d is the previous bounce's exit radiance at the hit
//    towards -d, interpolated from the triangle's vertices, as a row on the global lighting:
//      r_k = sum_i b_i w_i E_{t_i}^T u_i,   v_i = F_{t_i}^T (-d),
//    with w_i = 0 when -d is below t_i's horizon (dot(n_{t_i}, -d) <= 0: back faces and the SH
//    extrapolation below a vertex's horizon contribute nothing), else 1, and
//      exit:     E = M^{b-1}, u_i = y(v_i) at the exit order;
//      incident: E = T^{b-1}, u_i = C^T y(v_i), C = local_operator at N_l x N_l (exit order =
//                light order): the hit's exit radiance is y(v)^T C T l.
//    Then X^b_p = albedo_c sum_k z_k r_k^T with the direct pass's z table (exit: (2 pi / S)
//    C y(s_k); incident: (2 pi / S) y(s_k)), and no light-side rotation: r_k is already global.
//    Kernel and twin: host/cl/transfer_kernels.h, glossy_gather.
//  - Memory: up to two bounces peak at twice the output (plus per-batch buffers: bounce
//    batches keep their closest hits below 2 MiB per worker); three or more hold three arrays.
//    Streamed to its file (bake_to_file), the last pass holds no array of its own: none
//    without bounces, one with one bounce, two with two, three with more. Beside the mesh and
//    these arrays: Embree's hierarchy (Embree reads the mesh's positions and triangles in
//    place) and the ray origins' error bounds, one float a vertex; the frames are made a
//    batch at a time, except the rotations of every frame that glossy bounces gather.
// Work is split into batches of vertices taken dynamically by one worker thread per device
// (and at least one per CPU core), so a slow device takes fewer batches; the result does not
// depend on the split (every per-vertex quantity depends only on the vertex and the seed), nor
// on how many processes share it (host/bake/bake_share.h: under MPI, host/dist/).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/core/brdf.h"
#include "host/mesh/mesh.h"
#include "host/cl/transfer_kernels.h"

namespace prt {

class BakeShare;  // host/bake/bake_share.h

struct BakeOptions {
  int order = 5;       // lighting order n_l: N_l = n_l^2
  int exit_order = 0;  // exit order n_r for exit matrices (0: same as order)
  int rays = 256;      // rays per vertex (S)
  int bounces = 0;     // interreflection bounces
  Material material;   // default Lambert, albedo 1
  TransferKind kind = TransferKind::Diffuse;
  bool shadows = true;  // false: V = 1 everywhere, no rays cast for direct transfer
  Projection projection = Projection::LeastSquares;
  std::size_t subdivide_to = 0;  // recorded in the header; the caller subdivides
  std::string device;            // host/cl/cl_runtime.h select_devices spec
  std::uint64_t seed = 1;
  std::size_t batch_vertices = 0;  // vertices per work item; 0 picks one
  // Adaptive sampling: empty, every vertex gets `rays`; else one ray count per mesh vertex
  // (`rays` is then not used), each in [1, 2^24], at most kMaxRayLevels distinct counts.
  // Vertex v's directions are the first vertex_rays[v] points of the bake's point set (a prefix
  // of the same sequence, host/core/sampling.h), so without bounces its transfer is bit for bit the
  // uniform bake's at that count; bounces cast vertex_rays[v] closest-hit rays at v too.
  std::vector<int> vertex_rays;
  Accumulation accumulate = Accumulation::Float;  // sums over samples (host/cl/transfer_kernels.h)
  // The scene's up axis, recorded in the header (BakeHeader::up); the transfer does not depend
  // on it, the lighting every later command applies does.
  char up = 'z';
  // Diffuse only: the direct term with unit albedo, so that the transfer is the irradiance over
  // pi (interreflected off surfaces of the material's albedo), the subsurface bake's first pass
  // (host/bake/subsurface.h). The albedo then scales the bounces only.
  bool irradiance = false;
  // Where the mesh's per-vertex albedo (Mesh::albedo) came from (host/io/vertex_albedo.h
  // VertexAlbedo::description), recorded in the header's options as "albedo_from" when not
  // empty; the bake itself reads only Mesh::albedo.
  std::string albedo_from;
};

// Most distinct per-vertex ray counts of one bake (each level has its own tables per worker:
// powers of two from 1 to 2^16 are 17).
inline constexpr std::size_t kMaxRayLevels = 32;

// Throws InputError::value("option", problem) for an impossible combination: order out of
// [1, 32] (vectors) or [1, 10] (matrices), exit order out of [1, 10], rays < 1, bounces < 0 or
// > 16, a glossy material with --kind diffuse, a non-finite or out-of-[0,1] albedo, an up axis
// other than x, y, z (InputError::value("up", ...)); for a subsurface material an invalid medium
// and a kind it does not allow (host/bake/subsurface.h).
void validate_bake_options(const BakeOptions& options);

struct BakeDeviceStats {
  std::string name;
  std::size_t batches = 0, vertices = 0;
  double integrate_seconds = 0;  // time inside this device's kernels, transfers included
};

struct BakeRayLevel {
  int rays = 0;              // rays per vertex of this level
  std::size_t vertices = 0;  // vertices baked with it
};

struct BakeStats {
  std::size_t vertices = 0;
  std::vector<BakeRayLevel> levels;  // one per distinct ray count, increasing
  std::uint64_t rays = 0;            // every ray cast, all bounces
  double seconds = 0;                // wall time of bake()
  double ray_seconds = 0;            // summed over worker threads: inside Embree
  double integrate_seconds = 0;      // summed over worker threads: inside OpenCL
  double setup_seconds = 0;          // BRDF operator, tables, BVH, kernel builds
  std::vector<BakeDeviceStats> devices;
};

// Called from worker threads (serialised by the bake) after each batch: vertices done out of
// total for the current pass (`pass` counts from 0 = direct, then one per bounce).
using BakeProgress = std::function<void(std::size_t done, std::size_t total, int pass, int passes,
                                        std::uint64_t rays_so_far)>;

// Bakes `mesh` (triangles, positions; frames are computed when absent; a per-vertex albedo when
// Mesh::albedo is set, stored in the file's mesh). Validates the options first (and vertex_rays
// against the mesh: one count per vertex, else InputError("--vertex-rays"); a per-vertex albedo
// against the options: InputError::value("albedo") for a material albedo other than 1,
// InputError::value("material") for a subsurface medium, InputError("mesh") for an albedo not
// of one entry per vertex in [0, 1])
// and the mesh's frames; throws InputError for bad options, ClError for device failures.
// Never returns a NaN or infinite transfer value: the output is checked, and a non-finite value
// (a bug: every input is validated) is an InternalError naming the first vertex.
// Scale-invariant: the ray origins' offset (a float error bound of the coordinates) and the
// frames' degeneracy rule are relative to the mesh's size (host/rays/ray_caster.h,
// host/mesh/mesh_validate.h); degenerate and sliver triangles are valid input
// (tests/bake/bake_test.cpp BakeExtremes).
// A material with a medium is baked by bake_subsurface (host/bake/subsurface.h).
// `share`: the processes that bake it together (host/bake/bake_share.h; null: this one alone).
// Every process passes the same mesh and options; each bakes the batches handed to it, and the
// returned transfer is complete on the share's root (rank 0 under MPI), which writes the file;
// the other processes' transfer holds only what they needed (their stats count their own work).
// A subsurface material with a share of several processes is InputError::value("material").
BakeFile bake(const Mesh& mesh, const BakeOptions& options, BakeStats* stats = nullptr,
              const BakeProgress& progress = {}, BakeShare* share = nullptr);
// The same, taking the mesh over as the file's mesh instead of copying it (a caller that has
// no further use for its mesh saves one copy of it at the bake's peak).
BakeFile bake(Mesh&& mesh, const BakeOptions& options, BakeStats* stats = nullptr,
              const BakeProgress& progress = {}, BakeShare* share = nullptr);

// The same bake, written to `path` as write_bake (host/io/bake_file.h) writes it, byte for
// byte; returns the file's header and mesh with an empty transfer. When bake_streams(options,
// share) the last pass goes to the file batch by batch as it is baked (BakeStreamWriter)
// instead of into an array: without bounces no transfer array is held at all, with one bounce
// one (the direct term the bounce gathers), with two two. Otherwise it is bake() then
// write_bake. The write is atomic: a bake that fails leaves nothing at `path`. Also
// write_bake's InputError for I/O failures.
BakeFile bake_to_file(Mesh&& mesh, const std::string& path, const BakeOptions& options,
                      BakeStats* stats = nullptr, const BakeProgress& progress = {},
                      BakeShare* share = nullptr);
// Whether bake_to_file streams: this process bakes alone (no share: the batches of a shared
// bake are spread over the processes), with one ray count (no vertex_rays: ray levels bake the
// vertices in a permuted order) and no subsurface material (baked in passes of its own).
bool bake_streams(const BakeOptions& options, const BakeShare* share);

// The channels (1 or 3) that bake() gives for these options and this mesh's albedo (a
// subsurface material: those of its irradiance pass).
int bake_channels(const BakeOptions& options, const Mesh& mesh);

// The bare Embree loop of the benchmark: the same occlusion rays as bake() casts for direct
// transfer with these options, on the same threads, doing nothing else. Returns wall seconds.
double bare_ray_loop(const Mesh& mesh, const BakeOptions& options, std::uint64_t* rays = nullptr);

}  // namespace prt
