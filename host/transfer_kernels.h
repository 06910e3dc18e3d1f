// The bake's integration kernels (kernels/transfer.cl) and their CPU twins.
//
// Every device function here has a *_twin with the same contract, running the same float
// algorithm on the CPU; tests/transfer_kernels_test.cpp compares the two.
//
// Layouts (all row-major float32 unless said):
//  visible  V x S bytes, 1 where the ray escaped (host/ray_caster.h)
//  hits     V x S RayHit (host/ray_caster.h)
//  y table  S x N_l: y_j(s_k) * w_k, the SH basis at the shared local sample directions with
//           the estimator's weight folded in (host/sampling.h)
//  z table  S x N_r: row k is the exit-side vector paired with sample k (for exit matrices
//           (C y(s_k)) with C = host/brdf.h's local_operator; for incident matrices y(s_k))
//  vectors  V x N_l; matrices V x N_r x N_l
//
// Reproducibility: a kernel and its twin perform the same IEEE float operations in the same
// order (no fused multiply-add on either side: FP_CONTRACT off in transfer.cl, fp-contract=off
// in transfer_kernels.cpp; sqrt and division correctly rounded on devices that support it), so
// on a conforming device (PoCL) they agree bit for bit. Each output element is summed in
// increasing sample order k on both sides.
//
// Float error against exact arithmetic: project_visibility and gather_hits are sequential float
// sums, within Higham's bound gamma_{S+c} * sum |terms| (gamma_n = n u / (1 - n u), u = 2^-24,
// c a few roundings per term; tests/transfer_kernels_test.cpp checks the bound, the measured
// error is under 1% of it); rotate_sh is within 8 * order * u * |c|_2 of the exact rotation of
// the float input (measured: at most 1.6 * order * u * |c|_2 at orders 1..10).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "host/cl_runtime.h"
#include "host/ray_caster.h"

namespace prt {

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
// products taken in the order written ((vis * z) * y) and the sum in increasing k, from +0.
// out holds V x N_l (vectors) or V x N_r x N_l (matrices) floats, all written; V = 0 and S = 0
// are valid (S = 0 writes zeros). Preconditions, else std::invalid_argument: samples >= 0,
// cols >= 1, rows >= 0, y.size() == S * N_l, z.size() == S * N_r, every table entry finite
// (a skipped invisible sample must equal adding 0 * entry).
// Single-threaded; cost V x S' x max(N_r, 1) x N_l multiply-adds for S' visible samples.
void project_visibility_twin(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out);

// For each vertex v, rotates `count` consecutive SH vectors of `order` (order^2 floats each)
// in place by the SH rotation of the 3x3 matrix rotations[v] (row-major, 9 floats), with the
// meaning of host/sh_rotation.h: coefficients of f become those of f(R^T s).
// data holds V x count x order^2 floats. Method (kernels/transfer.cl): z-y-z Euler factors
// from the rotation's quaternion, D(R) = Z(a) D(Rx(-90)) Z(b) D(Rx(+90)) Z(c), the two fixed
// band matrices from prt::sh::Rotation; no trigonometric calls, no loss of accuracy at the
// Euler singularities (b = 0, pi). Preconditions, else std::invalid_argument (naming the
// vertex): 1 <= order <= PRT_MAX_SH_ORDER (32, kernels/prt_shared.h), count >= 0, every
// rotations[v] finite, orthonormal with det +1 within kRotationInputTolerance. V = 0 or
// count = 0 do nothing. Error against prt::sh::Rotation(order, R) in double, per coefficient:
// <= 8 order u |c|_2 (u = 2^-24; measured <= 1.6 order u |c|_2, tests/transfer_kernels_test.cpp).
void rotate_sh_twin(int order, const float* rotations, std::size_t vertices, int count,
                    float* data);

// Largest max |R^T R - I| and |det R - 1| that rotate_sh accepts. Float rotations built from
// unit vectors (host/mesh_frames.h) deviate by a few float ulp (~1e-7); 1e-5 leaves a 100x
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
// summed in increasing k from +0, then multiplied by scale. out holds V x width floats, all
// written; V = 0 and samples = 0 are valid. Preconditions: width >= 1 and samples >= 0 (else
// std::invalid_argument); every prim is RayHit::kNoHit or a triangle of `triangles`, and every
// triangle index a row of prev (not checked here: this overload does not know the counts).
void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out);

// The same, checking the indices first: std::invalid_argument (naming the vertex and sample, or
// the triangle) unless every prim is kNoHit or < triangle_count and every triangle index is
// < vertex_count (the rows of prev).
void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, std::size_t triangle_count, const float* prev,
                      std::size_t vertex_count, int width, float scale, float* out);

// The same operations on one OpenCL device. Tables are uploaded once; per-call buffers are
// reused while the batch size does not grow. Not thread-safe: one instance per device thread.
// Every OpenCL failure is a cl::ClError naming the call and what was being done; precondition
// failures are the twins' std::invalid_argument. Calls block until the results are on the host.
// A batch larger than the device's largest buffer (or 256 MiB) is split into several launches;
// results do not depend on the split.
// Measured whole calls, 4096 vertices x 1024 samples, PoCL 3.1 "pthread" on 2 AVX-512 cores
// (tests/transfer_kernels_test.cpp Timings; the twin single-threaded): project vectors N_l = 25
// 3 ms (twin 35 ms), N_l = 100 7 ms (60 ms), 25x25 matrices 28 ms (380 ms); rotate 25 vectors
// of order 5 per vertex 7 ms (11 ms); gather width 300 at 40% hits 44 ms (120 ms).
class TransferKernels {
 public:
  // Builds kernels/transfer.cl for this table shape (compiled once per shape and device, cached
  // by the Device) and uploads the tables. The Device must outlive this object.
  TransferKernels(cl::Device& device, const ProjectionTables& tables);
  ~TransferKernels();
  TransferKernels(const TransferKernels&) = delete;
  TransferKernels& operator=(const TransferKernels&) = delete;

  void project_visibility(const std::uint8_t* visible, std::size_t vertices, float* out);
  void rotate_sh(int order, const float* rotations, std::size_t vertices, int count, float* data);
  // triangles and prev are uploaded by set_gather_source (once per bounce), then gathered
  // per batch. set_gather_source checks every triangle index < vertex_count and width >= 1,
  // gather_hits every prim (kNoHit or < triangle_count), both with std::invalid_argument: the
  // kernel would otherwise read out of bounds. Same result as the checking gather_hits_twin.
  void set_gather_source(const std::uint32_t* triangles, std::size_t triangle_count,
                         const float* prev, std::size_t vertex_count, int width);
  // Throws std::logic_error when no gather source was set.
  void gather_hits(const RayHit* hits, std::size_t vertices, int samples, float scale, float* out);

  // Tests only: caps the vertices of one launch (0 = no cap beyond the memory limits), to
  // cover the split of large batches.
  void set_max_vertices_per_launch(std::size_t vertices);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace prt
