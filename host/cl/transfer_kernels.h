// The bake's integration kernels (kernels/transfer.cl) and their CPU twins.
//
// Every device function here has a *_twin with the same contract, running the same float
// algorithm on the CPU; tests/cl/transfer_kernels_test.cpp compares the two.
//
// Layouts (all row-major float32 unless said):
//  visible  V x S bytes, 1 where the ray escaped (host/rays/ray_caster.h)
//  hits     V x S RayHit (host/rays/ray_caster.h)
//  y table  S x N_l: y_j(s_k) * w_k, the SH basis at the shared local sample directions with
//           the estimator's weight folded in (host/core/sampling.h)
//  z table  S x N_r: row k is the exit-side vector paired with sample k (for exit matrices
//           (C y(s_k)) with C = host/core/brdf.h's local_operator; for incident matrices y(s_k))
//  vectors  V x N_l; matrices V x N_r x N_l
//  glossy source  V x channels x N_e x N_l: the previous bounce read by glossy_gather
//           (GlossySource below)
//
// Reproducibility: a kernel and its twin perform the same IEEE float operations in the same
// order (no fused multiply-add on either side: FP_CONTRACT off in transfer.cl, fp-contract=off
// in transfer_twins.cpp and transfer_rotation.cpp; sqrt and division correctly rounded on devices that support it), so
// on a conforming device (PoCL) they agree bit for bit. Each output element is a blocked sum
// over the samples on both sides (kSumBlock below): blocks of kSumBlock consecutive samples,
// each summed in increasing k from +0, their sums added in block order to a total from +0.
//
// Float error against exact arithmetic: project_visibility and gather_hits are blocked float
// sums, within Higham's bound gamma_{min(S, B) + ceil(S/B) + c} * sum |terms| (gamma_n =
// n u / (1 - n u), u = 2^-24, B = kSumBlock, c a few roundings per term; for S <= B that is the
// sequential sum's gamma_{S+c}; tests/cl/transfer_kernels_test.cpp checks the bound, the measured
// error is under 1% of it); rotate_sh is within 8 * order * u * |c|_2 of the exact rotation of
// the float input (measured: at most 1.6 * order * u * |c|_2 at orders 1..10); glossy_gather's
// bound is stated with it below.
//
// Double accumulation (Accumulation::Double, for the three sums over samples): each term is the
// same float expression as in float mode (its c roundings at u = 2^-24), converted to double
// exactly and summed in double in the same blocked order, and the result is rounded to float
// once. So |out - exact| <= u |exact| + (gamma_c + gamma'_{min(S, B) + ceil(S/B)}) sum |terms|
// (gamma' with u' = 2^-53): at S = 2^24 the sum's share is about 1.7e4 u' ~ 2e-12 of
// sum |terms|, far below the terms' own rounding (which for terms that are inputs or exact
// products, as in the bake's project_visibility vectors, is zero). Measured at S = 10^6
// near-constant terms (tests TransferKernelsDouble.MillionSamplesWithinAFloatRounding):
// relative error 1.1e-6 (18 u) in float mode, 4.0e-8 (0.67 u, the final rounding) in double.
// Kernel and twin agree bit for bit in this mode too (double + and * are correctly rounded in
// OpenCL; the final conversion rounds to nearest even on both sides).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "host/cl/cl_runtime.h"
#include "host/rays/ray_caster.h"

namespace prt {

// Samples per partial sum of every sum over samples (project_visibility, gather_hits,
// glossy_gather; kernels/transfer.cl "Blocked sums"). A sequential float sum of S same-sign terms
// drifts by up to S u relative: measured 3.1e-3 at S = 10^6 rays for the bake's near-constant
// terms (tests/bake/bake_test.cpp BakeExtremes.MillionRaysPerVertexKeepFloatAccuracy), where blocks
// bound it by (B + S/B) u, 1.2e-4 at S = 10^6 (minimal near B = sqrt(S)). 1024: every bake up to
// 1024 rays per vertex (the defaults and the documented sweeps) has one block, the same bits as
// the sequential sum, and S up to the bake's limit of 2^24 rays stays within (1024 + 16384) u.
// Accumulation::Double keeps the blocks (so the two modes share one order of operations and the
// kernels one loop nest), with u = 2^-53 in that bound: its sum error is then far below the
// final float rounding for every S <= 2^24.
inline constexpr int kSumBlock = 1024;

// Accumulator precision of the sums over samples (project_visibility, gather_hits,
// glossy_gather): Float (the default; blocked float sums, error bound above) or Double (the same
// float terms, in the same blocked order, summed in double and rounded to float once at the end;
// needs a device with cl_khr_fp64; docs/stability.md compares the two).
enum class Accumulation { Float, Double };
const char* to_string(Accumulation a);                     // "float", "double"
Accumulation parse_accumulation(const std::string& name);  // InputError::value("accumulate", ...)
// Whether the device can run the Double kernels (cl_khr_fp64 / a non-zero double FP config).
bool supports_double(cl::Device& device);

struct ProjectionTables {
  int samples = 0;       // S
  int cols = 0;          // N_l
  int rows = 0;          // N_r; 0 means vectors (no z table)
  std::vector<float> y;  // S x N_l
  std::vector<float> z;  // S x N_r (empty for vectors)
};

// Vectors:  out[v][j]    = sum_k visible[v][k] * y[k][j]
// Matrices: out[v][i][j] = sum_k visible[v][k] * z[k][i] * y[k][j]
// with visible[v][k] read as a float (0 or 1; another byte value b weighs its sample by b), the
// products taken in the order written ((vis * z) * y) and the sum blocked (kSumBlock: blocks of
// increasing k from +0, block sums in order from +0).
// out holds V x N_l (vectors) or V x N_r x N_l (matrices) floats, all written; V = 0 and S = 0
// are valid (S = 0 writes zeros). Preconditions, else std::invalid_argument: samples >= 0,
// cols >= 1, rows >= 0, y.size() == S * N_l, z.size() == S * N_r, every table entry finite
// (a skipped invisible sample must equal adding 0 * entry).
// acc = Double: the same float products, summed in double in the same blocked order, each output
// rounded to float once (error bound: the file comment, "Double accumulation").
// Single-threaded; cost V x S' x max(N_r, 1) x N_l multiply-adds for S' visible samples.
void project_visibility_twin(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out,
                             Accumulation acc = Accumulation::Float);

// For each vertex v, rotates `count` consecutive SH vectors of `order` (order^2 floats each)
// in place by the SH rotation of the 3x3 matrix rotations[v] (row-major, 9 floats), with the
// meaning of host/core/sh_rotation.h: coefficients of f become those of f(R^T s).
// data holds V x count x order^2 floats. Method (kernels/transfer.cl): z-y-z Euler factors
// from the rotation's quaternion, D(R) = Z(a) D(Rx(-90)) Z(b) D(Rx(+90)) Z(c), the two fixed
// band matrices from prt::sh::Rotation; no trigonometric calls, no loss of accuracy at the
// Euler singularities (b = 0, pi). Preconditions, else std::invalid_argument (naming the
// vertex): 1 <= order <= PRT_MAX_SH_ORDER (32, kernels/prt_shared.h), count >= 0, every
// rotations[v] finite, orthonormal with det +1 within kRotationInputTolerance. V = 0 or
// count = 0 do nothing. Error against prt::sh::Rotation(order, R) in double, per coefficient:
// <= 8 order u |c|_2 (u = 2^-24; measured <= 1.6 order u |c|_2, tests/cl/transfer_kernels_test.cpp).
void rotate_sh_twin(int order, const float* rotations, std::size_t vertices, int count,
                    float* data);

// Largest max |R^T R - I| and |det R - 1| that rotate_sh accepts. Float rotations built from
// unit vectors (host/mesh/mesh_frames.h) deviate by a few float ulp (~1e-7); 1e-5 leaves a 100x
// margin while still rejecting matrices that are not rotations (a scale, shear or reflection).
inline constexpr double kRotationInputTolerance = 1e-5;

// The algorithm of rotate_sh (quaternion -> Euler factors -> Z X- Z X+ Z per band) in double,
// with double band matrices, for one vector: exposed so tests can check the decomposition
// against prt::sh::Rotation apart from float rounding. Same preconditions as rotate_sh_twin
// (rotation row-major, order^2 values in data, rotated in place).
void rotate_sh_euler_double(int order, const double* rotation, double* data);

// Diffuse bounce gather. prev: per-vertex rows of `width` floats (the previous bounce, in the
// global frame). out[v][c] = scale * sum over samples k of vertex v that hit a triangle of
// the barycentric interpolation of prev at the hit, component c:
//   with t = triangles[3 prim .. 3 prim + 2] and (u, w) = the hit's (u, v),
//   term = (((1 - u) - w) * prev[t0][c] + u * prev[t1][c]) + w * prev[t2][c],
// summed over k as a blocked sum (kSumBlock), then multiplied by scale. out holds V x width
// floats, all written; V = 0 and samples = 0 are valid. Preconditions: width >= 1 and
// samples >= 0 (else std::invalid_argument); every prim is RayHit::kNoHit or a triangle of
// `triangles`, and every triangle index a row of prev (not checked here: this overload does not
// know the counts).
// acc = Double: the same float terms summed in double (blocked as above), then
// out = float((double)scale * sum): the scale multiplies the double sum and the product is
// rounded to float once (the kernel does the same), so the scale adds no rounding of its own
// (error bound: the file comment, "Double accumulation").
void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out, Accumulation acc = Accumulation::Float);

// The same, checking the indices first: std::invalid_argument (naming the vertex and sample, or
// the triangle) unless every prim is kNoHit or < triangle_count and every triangle index is
// < vertex_count (the rows of prev).
void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, std::size_t triangle_count, const float* prev,
                      std::size_t vertex_count, int width, float scale, float* out,
                      Accumulation acc = Accumulation::Float);

// ---- Glossy bounce gather (exit and incident matrices with interreflection, host/bake/bake.h) ----
//
// Everything the glossy gather reads besides the z table and the hits. Pointers are borrowed:
// they must stay valid and unchanged while a TransferKernels holds them (set_glossy_source until
// the next set_glossy_source, clear_glossy_source or destruction).
struct GlossySource {
  const float* frames = nullptr;             // vertex_count x 9: every vertex's frame F (columns
                                             // tangent, bitangent, normal; row-major; d = F s)
  const std::uint32_t* triangles = nullptr;  // triangle_count x 3 vertex indices
  std::size_t triangle_count = 0;
  const float* directions = nullptr;  // samples x 3: the local sample directions s_k
  const float* source = nullptr;      // vertex_count x channels x source_rows x N_l: the
                                      // previous bounce (exit side local at its vertex, light
                                      // side global)
  std::size_t vertex_count = 0;
  int channels = 1;
  int source_rows = 0;  // N_e
  int view_order = 0;   // n_y: the SH order evaluated at the hit vertices, N_y = n_y^2
  // Null: u = y(v) (needs N_y == N_e: exit matrices). Otherwise N_y x N_e row-major G and
  // u = G^T y(v) (incident matrices: G = C, the local BRDF operator at N_l x N_l).
  const float* view_operator = nullptr;
};

// Largest view order of the glossy gather (N_y <= 100, the matrices' limit in host/bake/bake.h).
inline constexpr int kMaxGlossyViewOrder = 10;

// Glossy bounce gather. For each of `vertices` vertices p = first + v (v from 0; hits row v, the
// closest hits along the local directions of the z table's samples) and channel c:
//   out[v][c][o][j] = sum over samples k (blocked, kSumBlock) of z[k][o] * r_k[j]
// with, for a sample that hit triangle (q0, q1, q2) at barycentrics (u, w):
//   d = F_p s_k (each component ((F_r0 s0 + F_r1 s1) + F_r2 s2)), e = -d,
//   v_i = F_qi^T e (((F_0i e0 + F_1i e1) + F_2i e2)),
//   vertex i counts when v_i.z > 0 (the ray arrives on the front of q_i's tangent plane),
//   y_i = the real SH basis (host/core/sh.h) at v_i up to view_order, by the recurrence of
//         kernels/transfer.cl sh_eval4 (factors tabulated in double, rounded to float; v_i is
//         not renormalised: |v_i| = 1 within ~1e-6),
//   u_i = y_i, or G^T y_i (u_ij = sum_a y_ia G_aj, increasing a, from +0),
//   g_i[j] = sum_a u_ia source[q_i][c][a][j] (increasing a, from +0; 0 when i does not count),
//   r_k[j] = (w0 g0[j] + w1 g1[j]) + w2 g2[j], (w0, w1, w2) = ((1 - u) - w, u, w), 0 where
//         vertex i does not count;
// samples that escaped, or where no vertex counts, add nothing. So r_k is the previous bounce's
// exit radiance at the hit point towards p, as a row on the global lighting, with back faces and
// the below-horizon extrapolation of the hit vertices' SH contributing nothing.
// out holds vertices x channels x N_r x N_l floats (N_r = tables.rows, N_l = tables.cols), all
// written; vertices = 0 and samples = 0 are valid (S = 0 writes zeros).
// Preconditions, else std::invalid_argument: the tables as for project_visibility with
// tables.rows >= 1; channels >= 1, source_rows >= 1, 1 <= view_order <= kMaxGlossyViewOrder,
// N_y == source_rows without a view operator; first + vertices <= vertex_count; every
// triangle index < vertex_count; every prim kNoHit or < triangle_count; frames, directions
// and view operator finite. The source is not checked (it is the largest input): a non-finite
// entry spoils only the outputs it reaches, as in exact arithmetic, and lanes past a row's end
// never reach a written output.
// Error against exact arithmetic on the same float inputs (tests/cl/transfer_kernels_test.cpp):
// |out - exact| <= (S + N_e + N_y + 4 n_y + 16) u sum_k |z_ko| sum_i |w_i| sum_a U_ia
// |source_i[a][j]|, with u = 2^-24 and U_ia = Ybar_a (no view operator) or sum_b |G_ba| Ybar_b,
// Ybar_b = sqrt((2l+1) / (4 pi)) for coefficient b of band l (the bound of band l's basis
// functions); measured at most 1.5e-3 of it (printed by the test). With S > kSumBlock the blocked
// sum allows B + ceil(S/B) in place of S.
// acc = Double: the terms z[k][o] * r_k[j] as above in float, summed over k in double (blocked),
// each output rounded to float once: in the bound, S becomes (min(S, B) + ceil(S/B)) 2^-29
// (the double sum's share, < 1 for every S <= 2^24), and u |out| is added for the rounding.
// Single-threaded; cost per hit about 3 N_e N_l + N_r N_l multiply-adds per channel (plus
// 3 N_y N_e with a view operator).
void glossy_gather_twin(const GlossySource& source, const ProjectionTables& tables,
                        const RayHit* hits, std::size_t first, std::size_t vertices, float* out,
                        Accumulation acc = Accumulation::Float);

// The SH recurrence factors of glossy_gather (2 x order^2 floats: A then B, indexed by
// sh::index(l, m), m >= 0; see kernels/transfer.cl sh_eval4), for tests.
std::vector<float> glossy_sh_factors(int order);

// The same operations on one OpenCL device. Tables are uploaded once; per-call buffers are
// reused while the batch size does not grow. Not thread-safe: one instance per device thread.
// Every OpenCL failure is a cl::ClError naming the call and what was being done; precondition
// failures are the twins' std::invalid_argument. Calls block until the results are on the host.
// A batch larger than the device's largest buffer (or 256 MiB) is split into several launches;
// results do not depend on the split.
// Timings: docs/bake.md, "Kernel and ray timings".
class TransferKernels {
 public:
  // Builds kernels/transfer.cl for this table shape (compiled once per shape and device, cached
  // by the Device) and uploads the tables. The Device must outlive this object. `acc` selects
  // the accumulator of project_visibility, gather_hits and glossy_gather for this object's
  // lifetime (as the twins' acc; rotate_sh is unaffected). Double on a device without it
  // (supports_double false) throws prt::InputError::value("accumulate", "device <name> has no double
  // precision (cl_khr_fp64); use --accumulate float"), after the tables' std::invalid_argument.
  TransferKernels(cl::Device& device, const ProjectionTables& tables,
                  Accumulation acc = Accumulation::Float);
  ~TransferKernels();
  TransferKernels(const TransferKernels&) = delete;
  TransferKernels& operator=(const TransferKernels&) = delete;

  void project_visibility(const std::uint8_t* visible, std::size_t vertices, float* out);
  void rotate_sh(int order, const float* rotations, std::size_t vertices, int count, float* data);
  // set_gather_source sets triangles and prev (once per bounce), then gather_hits gathers per
  // batch. Both are borrowed, like the hits of each call: where the device shares host memory
  // they are read in place (CL_MEM_USE_HOST_PTR buffers; on PoCL's CPU devices no copy, so
  // several workers on one device hold no copy of the previous bounce), so they must stay valid
  // and unchanged until the next set_gather_source or the end of this object; the last rows of
  // prev are copied, padded (the kernel's reads past a row's end). set_gather_source checks
  // every triangle index < vertex_count and width >= 1, gather_hits every prim (kNoHit or
  // < triangle_count), both with std::invalid_argument: the kernel would otherwise read out of
  // bounds. Same result as the checking gather_hits_twin.
  void set_gather_source(const std::uint32_t* triangles, std::size_t triangle_count,
                         const float* prev, std::size_t vertex_count, int width);
  // Throws std::logic_error when no gather source was set.
  void gather_hits(const RayHit* hits, std::size_t vertices, int samples, float scale, float* out);

  // Glossy gather: set_glossy_source checks the source (as glossy_gather_twin: shape, indices,
  // finite values; tables.rows >= 1 at construction), builds the kernel for its shape and
  // uploads frames, triangles, directions and the padded z table; glossy_gather checks first,
  // vertices and the prims and runs one batch. Same result as glossy_gather_twin, bit for bit on
  // a conforming device. The source matrices, frames, triangles, directions and each call's hits
  // are not copied where the device shares host memory: the buffers wrap the caller's arrays
  // (CL_MEM_USE_HOST_PTR; on PoCL's CPU devices no copy is made, so several workers on one
  // device hold no extra copy of the previous bounce), and the last source vertex (or the last
  // few, for blocks shorter than a lane block) is copied into a small padded buffer (the
  // kernel's lane loads read past a row's end).
  // glossy_gather throws std::logic_error when no glossy source is set.
  void set_glossy_source(const GlossySource& source);
  void glossy_gather(const RayHit* hits, std::size_t first, std::size_t vertices, float* out);
  // Releases the glossy source's buffers (the borrowed pointers may then change).
  void clear_glossy_source();

  // Releases the per-call buffers of every operation (visibility, outputs, hits, staging): they
  // grow again on the next call. Tables, kernels and the gather sources stay. The bake calls it
  // between passes so one pass's batch buffers do not add to the next pass's peak memory.
  void release_buffers();

  // Tests only: caps the vertices of one launch (0 = no cap beyond the memory limits), to
  // cover the split of large batches.
  void set_max_vertices_per_launch(std::size_t vertices);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace prt
