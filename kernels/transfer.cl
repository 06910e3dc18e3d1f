// The bake's integration kernels: visibility projection, per-vertex SH rotation, bounce gathers
// (diffuse and glossy).
//
// Contracts and layouts: host/cl/transfer_kernels.h. CPU twins: host/cl/transfer_twins.cpp and transfer_rotation.cpp, the same
// float operations in the same order; tests/cl/transfer_kernels_test.cpp compares the two.
//
// Reproducibility with the twins: FP_CONTRACT is off (no fused multiply-add), every sum runs in
// the same order as the twin's, and the only other operations (sqrt and division in rotate_sh)
// are correctly rounded when the host passes -cl-fp32-correctly-rounded-divide-sqrt (it does when
// the device supports it). No transcendental function is used: cos and sin of multiple angles
// are powers of unit complex numbers. On a conforming device kernels and twins then agree bit
// for bit.
//
// Compile-time configuration, passed by the host as -D options (host/cl/transfer_kernels.cpp).
// Each build compiles one kernel, selected by PRT_TK_PROJECT, PRT_TK_ROTATE, PRT_TK_GATHER or
// PRT_TK_GLOSSY, so a program holds only the kernel whose shape its options describe.
//   PRT_TK_LANES      4, 8 or 16: floats per explicit vector (project_visibility, gather_hits).
//                     Each work item keeps its running sums in floatN registers: PoCL's CPU
//                     compiler does not vectorise across work items when the kernel body is a
//                     loop, so the vectors are written out.
//   project_visibility (ProjectLayout in the host derives these from the table sizes):
//   PRT_TK_HAS_Z      1 for matrices (a z table), 0 for vectors
//   PRT_TK_SKIP       1: branch over invisible samples (see project_visibility)
//   PRT_TK_RB         output rows per work item (1 for vectors)
//   PRT_TK_NRB        row blocks per vertex; PRT_TK_RB * PRT_TK_NRB rows are computed, the z table
//                     is padded with zero rows to that count
//   PRT_TK_CC         lane blocks (PRT_TK_LANES columns each) per work item
//   PRT_TK_NCC        column chunks per row block; the y table and the output have
//                     PRT_TK_NCC * PRT_TK_CC * PRT_TK_LANES columns, zero-padded
//   PRT_TK_SUM_BLOCK  samples per partial sum (project_visibility, gather_hits, glossy_gather;
//                     host/cl/transfer_kernels.h kSumBlock): see "Blocked sums" below
//   PRT_TK_DOUBLE     0: the sums over samples accumulate in float; 1: in double (needs
//                     cl_khr_fp64; host/cl/transfer_kernels.h Accumulation): see "Blocked sums"
//   gather_hits:
//   PRT_TK_GC         lane blocks per work item
//   glossy_gather (GlossyLayout in the host):
//   PRT_TK_RB, PRT_TK_NRB   output rows per work item and row blocks (z table padded to
//                     PRT_TK_RB * PRT_TK_NRB rows, as for project_visibility)
//   PRT_TK_NCC        column chunks of one lane block each (output padded to
//                     PRT_TK_NCC * PRT_TK_LANES columns)
//   PRT_TK_COLS       N_l, the row length of the source and of the output
//   PRT_TK_SRC_ROWS   N_e, rows of one source matrix per channel
//   PRT_TK_CHANNELS   channels per vertex (1 or 3)
//   PRT_TK_VIEW_ORDER n_y, the SH order evaluated at the hit vertices (N_y = n_y^2)
//   PRT_TK_VIEW_OP    1: u = G^T y(v) with the view operator G (N_y x N_e); 0: u = y(v)
#include "prt_shared.h"

#pragma OPENCL FP_CONTRACT OFF

// Blocked sums: every sum over samples runs in blocks of PRT_TK_SUM_BLOCK consecutive samples k,
// each block summed from +0 in increasing k, and the block sums added in increasing block order
// to a total that starts at +0. A sequential float sum of S same-sign terms errs by up to
// gamma_S ~ S u relative (u = 2^-24), and for the bake's near-constant terms it does drift:
// measured 3.1e-3 at S = 1e6 (tests/bake/bake_test.cpp BakeExtremes); the blocked sum's bound is
// gamma_{B + S/B}, 2e3 u = 1.2e-4 at S = 1e6 for B = 1024. With S <= B there is one block and
// total = +0 + block = block: the same bits as the plain sum. Skipping a sample or a whole
// block adds +0, which changes no sum (they are never -0), so the skips below stay exact.
//
// Double accumulation (PRT_TK_DOUBLE = 1): every term is computed in float exactly as above,
// converted to double (exact), and the blocks and the total are double sums in the same order
// from +0; the total is rounded to float once (round to nearest even; gather_hits first
// multiplies it by (double)scale). Error about gamma_{B + S/B} with u = 2^-53 on the sum, so
// below the final float rounding for every S the bake allows. The skips stay exact for the same
// reason (a float +-0 converts to a double +-0).
#if (defined(PRT_TK_PROJECT) || defined(PRT_TK_GATHER) || defined(PRT_TK_GLOSSY)) && \
    (!defined(PRT_TK_SUM_BLOCK) || !defined(PRT_TK_DOUBLE))
#error "PRT_TK_SUM_BLOCK and PRT_TK_DOUBLE must be defined (host/cl/transfer_kernels.cpp)"
#endif

#if defined(PRT_TK_PROJECT) || defined(PRT_TK_GATHER) || defined(PRT_TK_GLOSSY)
#if PRT_TK_LANES == 4
typedef float4 lanes_t;
#define LOAD_LANES vload4
#define STORE_LANES vstore4
#elif PRT_TK_LANES == 8
typedef float8 lanes_t;
#define LOAD_LANES vload8
#define STORE_LANES vstore8
#elif PRT_TK_LANES == 16
typedef float16 lanes_t;
#define LOAD_LANES vload16
#define STORE_LANES vstore16
#else
#error "PRT_TK_LANES must be 4, 8 or 16"
#endif

// acc_t: the running sums over samples, lane for lane; TO_ACC converts a float term to it
// (exact), FROM_ACC rounds a sum to float lanes. In float mode both are the identity, so the
// float kernels are the same expressions as without the option.
#if PRT_TK_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#if PRT_TK_LANES == 4
typedef double4 acc_t;
#define TO_ACC convert_double4
#define FROM_ACC convert_float4_rte
#elif PRT_TK_LANES == 8
typedef double8 acc_t;
#define TO_ACC convert_double8
#define FROM_ACC convert_float8_rte
#else
typedef double16 acc_t;
#define TO_ACC convert_double16
#define FROM_ACC convert_float16_rte
#endif
#else
typedef lanes_t acc_t;
#define TO_ACC(x) (x)
#define FROM_ACC(x) (x)
#endif
#endif

#ifdef PRT_TK_PROJECT
#define PRT_TK_ROWS_PAD (PRT_TK_RB * PRT_TK_NRB)
#define PRT_TK_COLS_PAD (PRT_TK_NCC * PRT_TK_CC * PRT_TK_LANES)

// ---- project_visibility ----
//
// One work item per (vertex, row block, column chunk): it keeps PRT_TK_RB x PRT_TK_CC lane
// vectors of running sums in registers and walks the vertex's S samples once:
//   vectors:  acc[j]    += vis_k * y[k][j]
//   matrices: acc[i][j] += (vis_k * z[k][i]) * y[k][j]
// with vis_k the visibility byte as a float, the product in float and the sum in acc_t (float,
// or double with PRT_TK_DOUBLE). Every output element is its own sum over k in increasing k
// (blocked), the order of the twin. Work items of one vertex are consecutive, so the vertex's
// visibility row is read from cache after the first.
//
// Invisible samples add (0 * z) * y, a signed zero; acc + (+-0) == acc for every acc that is
// not -0, which a sum started at +0 never is (x + (-x) rounds to +0). So multiplying by the
// visibility and skipping invisible samples give the same bits, and the kernel may do either:
// PRT_TK_SKIP = 1 branches over them. The branch mispredicts on irregular visibility, which
// costs more than the few vector operations of a vector's sample, but less than the N_r
// row updates of a matrix's (measurements: docs/bake.md, "Kernel and ray timings"), so the
// host sets it for matrices only. The twin always skips.
// Precondition (host-checked): tables finite (0 * inf would be NaN).
//
// visible: vertices x samples bytes. y: samples x PRT_TK_COLS_PAD. z: samples x PRT_TK_ROWS_PAD
// (unused for vectors). out: vertices x PRT_TK_ROWS_PAD x PRT_TK_COLS_PAD.
__kernel void project_visibility(__global const uchar* visible, const int vertices,
                                 const int samples, __global const float* y,
                                 __global const float* z, __global float* out) {
  const int item = (int)get_global_id(0);
  const int chunk = item % PRT_TK_NCC;
  const int rest = item / PRT_TK_NCC;
  const int rb = rest % PRT_TK_NRB;
  const int v = rest / PRT_TK_NRB;
  if (v >= vertices) return;  // the global size is rounded up to the work-group size

  acc_t acc[PRT_TK_RB][PRT_TK_CC], total[PRT_TK_RB][PRT_TK_CC];
#pragma unroll
  for (int r = 0; r < PRT_TK_RB; ++r) {
#pragma unroll
    for (int c = 0; c < PRT_TK_CC; ++c) total[r][c] = (acc_t)(0.0f);
  }

  __global const uchar* vis = visible + (size_t)v * (size_t)samples;
  __global const float* y0 = y + chunk * (PRT_TK_CC * PRT_TK_LANES);
#if PRT_TK_HAS_Z
  __global const float* z0 = z + rb * PRT_TK_RB;
#endif
  for (int kb = 0; kb < samples; kb += PRT_TK_SUM_BLOCK) {
    const int ke = min(samples, kb + PRT_TK_SUM_BLOCK);
#pragma unroll
    for (int r = 0; r < PRT_TK_RB; ++r) {
#pragma unroll
      for (int c = 0; c < PRT_TK_CC; ++c) acc[r][c] = (acc_t)(0.0f);
    }
    for (int k = kb; k < ke; ++k) {
#if PRT_TK_SKIP
      if (vis[k] == 0) continue;
#endif
      const float s = (float)vis[k];
      __global const float* yk = y0 + (size_t)k * PRT_TK_COLS_PAD;
      lanes_t yv[PRT_TK_CC];
#pragma unroll
      for (int c = 0; c < PRT_TK_CC; ++c) yv[c] = LOAD_LANES(0, yk + c * PRT_TK_LANES);
#if PRT_TK_HAS_Z
      __global const float* zk = z0 + (size_t)k * PRT_TK_ROWS_PAD;
#endif
#pragma unroll
      for (int r = 0; r < PRT_TK_RB; ++r) {
#if PRT_TK_HAS_Z
        const float vz = s * zk[r];
#else
        const float vz = s;
#endif
#pragma unroll
        for (int c = 0; c < PRT_TK_CC; ++c) acc[r][c] = acc[r][c] + TO_ACC(vz * yv[c]);
      }
    }
#pragma unroll
    for (int r = 0; r < PRT_TK_RB; ++r) {
#pragma unroll
      for (int c = 0; c < PRT_TK_CC; ++c) total[r][c] = total[r][c] + acc[r][c];
    }
  }

  __global float* o = out + ((size_t)v * PRT_TK_ROWS_PAD + (size_t)(rb * PRT_TK_RB)) *
                                PRT_TK_COLS_PAD +
                      (size_t)(chunk * PRT_TK_CC * PRT_TK_LANES);
#pragma unroll
  for (int r = 0; r < PRT_TK_RB; ++r) {
#pragma unroll
    for (int c = 0; c < PRT_TK_CC; ++c)
      STORE_LANES(FROM_ACC(total[r][c]), 0, o + r * PRT_TK_COLS_PAD + c * PRT_TK_LANES);
  }
}
#endif  // PRT_TK_PROJECT

#ifdef PRT_TK_ROTATE
// ---- rotate_sh ----
//
// R = Rz(a) Ry(b) Rz(c) (z-y-z Euler angles), and Ry(b) = Rx(-90) Rz(b) Rx(+90), so the SH
// rotation is D(R) = Z(a) X- Z(b) X+ Z(c): X+- = D(Rx(+-90 degrees)), fixed band matrices built
// once on the host by prt::sh::Rotation, and Z(t), which turns each (m, -m) pair by m t:
//   c'_m = c_m cos(m t) - c_-m sin(m t),   c'_-m = c_m sin(m t) + c_-m cos(m t).
// The angles come from the rotation's quaternion (w, x, y, z) (Shepperd's method), never as
// angles: with p = w + i z = cos(b/2) e^{i(a+c)/2} and q = y - i x = sin(b/2) e^{i(a-c)/2},
//   e^{ia} = (p/|p|)(q/|q|),  e^{ic} = (p/|p|) conj(q/|q|),
//   cos b = (|p|^2 - |q|^2) / (|p|^2 + |q|^2),  sin b = 2 |p| |q| / (|p|^2 + |q|^2).
// This stays accurate at the Euler singularities: at b = 0 (q = 0) or b = pi (p = 0) the
// undefined phase is replaced by 1, which is exact there because only a + c (or a - c) matters;
// near them the phase's error, ~eps / |q|, is multiplied by sin b ~ |q| in the result.
// cos(m t), sin(m t) are the powers e^{imt} = e^{i(m-1)t} e^{it} (no trigonometric calls),
// tabulated once per vertex.

// rotate_sh's steps: prt_shared.h PRT_QUATERNION_OF, PRT_EULER_FACTORS, PRT_MULTIPLE_ANGLES,
// PRT_ROTATE_Z and PRT_BAND_MULTIPLY (the twin expands the same macros).

// One work item per vertex: the Euler factors and their multiple angles are computed once and
// serve its `count` vectors. rotations: vertices x 9 (row-major). x_index, x_value: D(Rx(+90))
// and D(Rx(-90)), row-compressed (prt_shared.h, PRT_ROT_*). data: vertices x count x order^2,
// rotated in place. Precondition (host-checked): 1 <= order <= PRT_MAX_SH_ORDER, every matrix a
// rotation within float rounding.
__kernel void rotate_sh(__global const float* rotations, const int vertices, const int count,
                        const int order, __global const int* x_index,
                        __global const float* x_value, __global float* data) {
  const int v = (int)get_global_id(0);
  if (v >= vertices) return;
  float r[9];
  for (int i = 0; i < 9; ++i) r[i] = rotations[9 * (size_t)v + (size_t)i];
  float q[4];
  PRT_QUATERNION_OF(float, r, q);
  float e[6];  // e^{ia}, e^{ib}, e^{ic} as (re, im)
  PRT_EULER_FACTORS(float, q, e);
  float cos_a[PRT_MAX_SH_ORDER], sin_a[PRT_MAX_SH_ORDER];
  float cos_b[PRT_MAX_SH_ORDER], sin_b[PRT_MAX_SH_ORDER];
  float cos_c[PRT_MAX_SH_ORDER], sin_c[PRT_MAX_SH_ORDER];
  PRT_MULTIPLE_ANGLES(float, order, e[0], e[1], cos_a, sin_a);
  PRT_MULTIPLE_ANGLES(float, order, e[2], e[3], cos_b, sin_b);
  PRT_MULTIPLE_ANGLES(float, order, e[4], e[5], cos_c, sin_c);

  const int n2 = PRT_SH_NUM_COEFFS(order);
  float band[2 * PRT_MAX_SH_ORDER - 1];
  float tmp[2 * PRT_MAX_SH_ORDER - 1];
  for (int t = 0; t < count; ++t) {
    __global float* coeffs = data + ((size_t)v * (size_t)count + (size_t)t) * (size_t)n2;
    for (int l = 1; l < order; ++l) {  // band 0 is invariant
      const int size = 2 * l + 1;
      __global float* bl = coeffs + l * l;
      for (int i = 0; i < size; ++i) band[i] = bl[i];
      PRT_ROTATE_Z(float, band, l, cos_c, sin_c);
      PRT_BAND_MULTIPLY(float, x_index + PRT_ROT_PLUS_FIRST, x_index + PRT_ROT_COLUMNS, x_value, l,
                        band, tmp);
      PRT_ROTATE_Z(float, tmp, l, cos_b, sin_b);
      PRT_BAND_MULTIPLY(float, x_index + PRT_ROT_MINUS_FIRST, x_index + PRT_ROT_COLUMNS, x_value, l,
                        tmp, band);
      PRT_ROTATE_Z(float, band, l, cos_a, sin_a);
      for (int i = 0; i < size; ++i) bl[i] = band[i];
    }
  }
}

#endif  // PRT_TK_ROTATE

#ifdef PRT_TK_GATHER
// ---- gather_hits ----
//
// One work item per (vertex, chunk of PRT_TK_GC lane blocks of the row). For every sample k of
// the vertex that hit triangle t = (t0, t1, t2) at barycentrics (u, w):
//   acc += (((1 - u) - w) * prev[t0] + u * prev[t1]) + w * prev[t2]
// in increasing k (blocked); then out = scale * acc (double mode: the double sum times
// (double)scale, rounded to float once). hits: vertices x samples. triangles: 3 indices per
// triangle. prev: rows of `width` floats, read in place (the host's array); a chunk reads up to
// stride - width floats past a row's end (into the next rows; those lanes only reach padded
// output columns), so the rows from tail_first on, whose reads could pass the buffer's end, are
// read from prev_tail, a copy of them followed by stride - width zeros. out: rows of `stride`
// floats (stride = chunks * PRT_TK_GC * lanes, padding ignored). Preconditions (host-checked):
// every prim is PRT_NO_HIT or a valid triangle, every triangle index a valid row of prev.
// The start of row q of prev: in place, or in the padded tail copy.
static __global const float* prev_row(__global const float* prev, __global const float* prev_tail,
                                      const int tail_first, const int width, const uint q) {
  return q >= (uint)tail_first ? prev_tail + (size_t)(q - (uint)tail_first) * (size_t)width
                               : prev + (size_t)q * (size_t)width;
}

__kernel void gather_hits(__global const PrtRayHit* hits, const int vertices, const int samples,
                          __global const uint* triangles, __global const float* prev,
                          __global const float* prev_tail, const int tail_first, const int width,
                          const int stride, const float scale, __global float* out) {
  const int chunks = stride / (PRT_TK_GC * PRT_TK_LANES);
  const int item = (int)get_global_id(0);
  const int chunk = item % chunks;
  const int v = item / chunks;
  if (v >= vertices) return;
  const size_t first = (size_t)(chunk * PRT_TK_GC * PRT_TK_LANES);

  acc_t acc[PRT_TK_GC], total[PRT_TK_GC];
#pragma unroll
  for (int c = 0; c < PRT_TK_GC; ++c) total[c] = (acc_t)(0.0f);

  __global const PrtRayHit* h = hits + (size_t)v * (size_t)samples;
  for (int kb = 0; kb < samples; kb += PRT_TK_SUM_BLOCK) {
    const int ke = min(samples, kb + PRT_TK_SUM_BLOCK);
#pragma unroll
    for (int c = 0; c < PRT_TK_GC; ++c) acc[c] = (acc_t)(0.0f);
    for (int k = kb; k < ke; ++k) {
      const PrtRayHit hit = h[k];
      if (hit.prim == PRT_NO_HIT) continue;
      const float b0 = (1.0f - hit.u) - hit.v;
      __global const uint* t = triangles + 3 * (size_t)hit.prim;
      __global const float* p0 = prev_row(prev, prev_tail, tail_first, width, t[0]) + first;
      __global const float* p1 = prev_row(prev, prev_tail, tail_first, width, t[1]) + first;
      __global const float* p2 = prev_row(prev, prev_tail, tail_first, width, t[2]) + first;
#pragma unroll
      for (int c = 0; c < PRT_TK_GC; ++c) {
        const int o = c * PRT_TK_LANES;
        acc[c] = acc[c] + TO_ACC((b0 * LOAD_LANES(0, p0 + o) + hit.u * LOAD_LANES(0, p1 + o)) +
                                 hit.v * LOAD_LANES(0, p2 + o));
      }
    }
#pragma unroll
    for (int c = 0; c < PRT_TK_GC; ++c) total[c] = total[c] + acc[c];
  }
  __global float* dst = out + (size_t)v * (size_t)stride + first;
#pragma unroll
  for (int c = 0; c < PRT_TK_GC; ++c) {
#if PRT_TK_DOUBLE
    STORE_LANES(FROM_ACC((double)scale * total[c]), 0, dst + c * PRT_TK_LANES);
#else
    STORE_LANES(scale * total[c], 0, dst + c * PRT_TK_LANES);
#endif
  }
}
#endif  // PRT_TK_GATHER

#ifdef PRT_TK_GLOSSY
// ---- glossy_gather ----
//
// The glossy bounce (host/cl/transfer_kernels.h, glossy_gather_twin, for the contract; host/bake/bake.h
// for the mathematics). One work item per (vertex, channel, row block, column chunk); work items
// of one vertex are consecutive. For every sample k of vertex p that hit triangle (q0, q1, q2)
// at barycentrics (u, w):
//   d   = F_p s_k,  e = -d                        (each component ((F0 s0 + F1 s1) + F2 s2))
//   v_i = F_qi^T e                                (((F0i e0 + F1i e1) + F2i e2), i = 0, 1, 2)
//   vertex i counts only when v_i.z > 0 (q_i's normal faces the ray); none: the sample is
//   skipped
//   y_i = the SH basis at v_i up to PRT_TK_VIEW_ORDER (sh_eval4, not renormalised)
//   u_i = y_i, or G^T y_i (u_ij = sum_a y_ia G_aj in increasing a, from +0)
//   g_i = sum_a u_ia src[q_i][c][a][.]            (increasing a, from +0; +0 when not counted)
//   r   = (w0 g0 + w1 g1) + w2 g2,  (w0, w1, w2) = ((1 - u) - w, u, w), 0 where not counted
//   acc[o] += z[k][o] r                           (blocked over k, from +0; in double with
//                                                  PRT_TK_DOUBLE, rounded to float at the end)
// The three triangle vertices ride in lanes 0..2 of float4 values (lane 3 is zero and never
// counts), which is lane for lane the scalar arithmetic of the twin.
//
// The source is read unpadded (the host's array in place): the last chunk of a row reads up to
// COLS_PAD - COLS floats past the row (into the next rows; those lanes only reach padded output
// columns). Past the end of the buffer that would be out of bounds, so the vertices from
// tail_first on (those whose reads could pass the end) are read from src_tail, a padded copy of
// them.
//
// hits: vertices x samples. frames: every vertex's F, row-major (9 floats; d = F s). triangles:
// 3 per triangle. dirs: samples x 3. sh_ab: the recurrence factors (2 x N_y: A then B, see
// sh_eval4). view_op: N_y x PRT_TK_GP (unused without PRT_TK_VIEW_OP). z: samples x ROWS_PAD.
// src: vertex_count x PRT_TK_VSTRIDE; src_tail: the vertices from tail_first on, then
// COLS_PAD - COLS zero floats. out: vertices x channels x ROWS_PAD x COLS_PAD.
// Preconditions (host-checked): prims kNoHit or valid triangles, triangle indices valid
// vertices, first + vertices <= vertex_count, finite inputs.
#define PRT_TK_NY (PRT_TK_VIEW_ORDER * PRT_TK_VIEW_ORDER)
#define PRT_TK_ROWS_PAD (PRT_TK_RB * PRT_TK_NRB)
#define PRT_TK_COLS_PAD (PRT_TK_NCC * PRT_TK_LANES)
#define PRT_TK_VSTRIDE (PRT_TK_CHANNELS * PRT_TK_SRC_ROWS * PRT_TK_COLS)
#define PRT_TK_GP (((PRT_TK_SRC_ROWS + PRT_TK_LANES - 1) / PRT_TK_LANES) * PRT_TK_LANES)

// Real SH (host/core/sh.h's convention) at 4 directions (lanes), y[4 a + lane] for coefficient a,
// with the recurrence of sh_eval.cl (prt_shared.h PRT_SH_RECURRENCE) and its factors tabulated (sh_ab, computed in double and
// rounded to float on the host): for each m, with (re, im) = (x + i y)^m by complex products,
//   N_m^m = A[m,m],  N_l^m = (A[l,m] z) N_{l-1}^m - B[l,m] N_{l-2}^m  (l > m; N_{m-1}^m = 0),
//   y_l^0 = N_l^0,  y_l^m = N_l^m (sqrt2 re),  y_l^-m = N_l^m (sqrt2 im)  (m > 0),
// with A[l,m] = sh_ab[index(l, m)] and B[l,m] = sh_ab[N_y + index(l, m)].
static void sh_eval4(__global const float* sh_ab, const float4 x, const float4 y, const float4 z,
                     float* out) {
#define PRT_TK_NMM(m, prev) ((float4)(sh_ab[PRT_SH_INDEX(m, m)]))
#define PRT_TK_FA(l, m) (sh_ab[PRT_SH_INDEX(l, m)])
#define PRT_TK_FB(l, m) (sh_ab[PRT_TK_NY + PRT_SH_INDEX(l, m)])
#define PRT_TK_STORE(i, v) vstore4((v), (i), out)
  PRT_SH_RECURRENCE(float4, (float4)(0.0f), (float4)(1.0f), PRT_TK_VIEW_ORDER, x, y, z,
                    PRT_TK_NMM, PRT_TK_FA, PRT_TK_FB, PRT_TK_STORE);
#undef PRT_TK_NMM
#undef PRT_TK_FA
#undef PRT_TK_FB
#undef PRT_TK_STORE
}

// g = sum_a u_a src_row_a (one lane block of the source rows of one vertex and channel), where
// u_a = ys[4 a + lane] (no view operator) or the view operator's product.
static lanes_t gather_vertex(__global const float* src, const float* ys, const int lane,
                             __global const float* view_op) {
  lanes_t g = (lanes_t)(0.0f);
#if PRT_TK_VIEW_OP
  float u[PRT_TK_GP];
  for (int jb = 0; jb < PRT_TK_GP; jb += PRT_TK_LANES) {
    lanes_t uu = (lanes_t)(0.0f);
    for (int a = 0; a < PRT_TK_NY; ++a)
      uu = uu + ys[4 * a + lane] * LOAD_LANES(0, view_op + a * PRT_TK_GP + jb);
    STORE_LANES(uu, 0, u + jb);
  }
  for (int j = 0; j < PRT_TK_SRC_ROWS; ++j) g = g + u[j] * LOAD_LANES(0, src + j * PRT_TK_COLS);
#else
  for (int a = 0; a < PRT_TK_SRC_ROWS; ++a)
    g = g + ys[4 * a + lane] * LOAD_LANES(0, src + a * PRT_TK_COLS);
#endif
  return g;
}

// The start of source vertex q's block: in place, or in the padded tail copy.
static __global const float* source_row(__global const float* src, __global const float* src_tail,
                                        const int tail_first, const uint q) {
  return q >= (uint)tail_first ? src_tail + (size_t)(q - (uint)tail_first) * PRT_TK_VSTRIDE
                               : src + (size_t)q * PRT_TK_VSTRIDE;
}

__kernel void glossy_gather(__global const PrtRayHit* hits, const int vertices, const int samples,
                            const int first, __global const float* frames,
                            __global const uint* triangles, __global const float* dirs,
                            __global const float* sh_ab, __global const float* view_op,
                            __global const float* z, __global const float* src,
                            __global const float* src_tail, const int tail_first,
                            __global float* out) {
  const int item = (int)get_global_id(0);
  const int chunk = item % PRT_TK_NCC;
  int rest = item / PRT_TK_NCC;
  const int rb = rest % PRT_TK_NRB;
  rest /= PRT_TK_NRB;
  const int c = rest % PRT_TK_CHANNELS;
  const int v = rest / PRT_TK_CHANNELS;
  if (v >= vertices) return;  // the global size is rounded up to the work-group size

  __global const float* fp = frames + 9 * ((size_t)first + (size_t)v);
  float f[9];
  for (int i = 0; i < 9; ++i) f[i] = fp[i];
  // This work item's part of a source row: channel c, columns from chunk * lanes.
  const size_t part = (size_t)(c * PRT_TK_SRC_ROWS * PRT_TK_COLS + chunk * PRT_TK_LANES);

  acc_t acc[PRT_TK_RB], total[PRT_TK_RB];
#pragma unroll
  for (int r = 0; r < PRT_TK_RB; ++r) total[r] = (acc_t)(0.0f);

  float ys[4 * PRT_TK_NY];
  __global const PrtRayHit* h = hits + (size_t)v * (size_t)samples;
  for (int kb = 0; kb < samples; kb += PRT_TK_SUM_BLOCK) {
    const int ke = min(samples, kb + PRT_TK_SUM_BLOCK);
#pragma unroll
    for (int r = 0; r < PRT_TK_RB; ++r) acc[r] = (acc_t)(0.0f);
    for (int k = kb; k < ke; ++k) {
      const PrtRayHit hit = h[k];
      if (hit.prim == PRT_NO_HIT) continue;
      const float s0 = dirs[3 * k], s1 = dirs[3 * k + 1], s2 = dirs[3 * k + 2];
      const float e0 = -((f[0] * s0 + f[1] * s1) + f[2] * s2);
      const float e1 = -((f[3] * s0 + f[4] * s1) + f[5] * s2);
      const float e2 = -((f[6] * s0 + f[7] * s1) + f[8] * s2);
      __global const uint* t = triangles + 3 * (size_t)hit.prim;
      const uint q0 = t[0], q1 = t[1], q2 = t[2];
      __global const float* f0 = frames + 9 * (size_t)q0;
      __global const float* f1 = frames + 9 * (size_t)q1;
      __global const float* f2 = frames + 9 * (size_t)q2;
      float4 fc[9];
      for (int i = 0; i < 9; ++i) fc[i] = (float4)(f0[i], f1[i], f2[i], 0.0f);
      // v = F^T e: component j is column j of F, row-major entries j, 3 + j, 6 + j.
      const float4 vx = (fc[0] * e0 + fc[3] * e1) + fc[6] * e2;
      const float4 vy = (fc[1] * e0 + fc[4] * e1) + fc[7] * e2;
      const float4 vz = (fc[2] * e0 + fc[5] * e1) + fc[8] * e2;
      const bool c0 = vz.s0 > 0.0f, c1 = vz.s1 > 0.0f, c2 = vz.s2 > 0.0f;
      if (!(c0 || c1 || c2)) continue;
      sh_eval4(sh_ab, vx, vy, vz, ys);
      const float w0 = c0 ? (1.0f - hit.u) - hit.v : 0.0f;
      const float w1 = c1 ? hit.u : 0.0f;
      const float w2 = c2 ? hit.v : 0.0f;
      lanes_t g0 = (lanes_t)(0.0f), g1 = (lanes_t)(0.0f), g2 = (lanes_t)(0.0f);
      if (c0)
        g0 = gather_vertex(source_row(src, src_tail, tail_first, q0) + part, ys, 0, view_op);
      if (c1)
        g1 = gather_vertex(source_row(src, src_tail, tail_first, q1) + part, ys, 1, view_op);
      if (c2)
        g2 = gather_vertex(source_row(src, src_tail, tail_first, q2) + part, ys, 2, view_op);
      const lanes_t r = (w0 * g0 + w1 * g1) + w2 * g2;
      __global const float* zk = z + (size_t)k * PRT_TK_ROWS_PAD + rb * PRT_TK_RB;
#pragma unroll
      for (int o = 0; o < PRT_TK_RB; ++o) acc[o] = acc[o] + TO_ACC(zk[o] * r);
    }
#pragma unroll
    for (int o = 0; o < PRT_TK_RB; ++o) total[o] = total[o] + acc[o];
  }

  __global float* dst = out + (((size_t)v * PRT_TK_CHANNELS + (size_t)c) * PRT_TK_ROWS_PAD +
                               (size_t)(rb * PRT_TK_RB)) *
                                  PRT_TK_COLS_PAD +
                        (size_t)(chunk * PRT_TK_LANES);
#pragma unroll
  for (int o = 0; o < PRT_TK_RB; ++o)
    STORE_LANES(FROM_ACC(total[o]), 0, dst + o * PRT_TK_COLS_PAD);
}
#endif  // PRT_TK_GLOSSY
