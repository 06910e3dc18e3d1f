/* Constants and layouts shared by the host (C++20) and the OpenCL C kernels (OpenCL C 1.2).
 *
 * This header is compiled twice: by the host compiler (included from the host sources) and by the
 * device compiler (kernels/embed_kernels.cmake pastes it in place of `#include "prt_shared.h"`).
 * It therefore holds only what both languages accept: macros, and plain structs of fixed-size
 * scalars. Host-only or device-only parts are guarded with __OPENCL_VERSION__, which only the
 * device compiler defines. Every value used on both sides lives here, so the two can never drift.
 */
#ifndef PRT_KERNELS_PRT_SHARED_H
#define PRT_KERNELS_PRT_SHARED_H

/* Largest SH order (number of bands, bands 0..order-1) the kernels evaluate. The project's
 * accuracy target is 31 bands (host/core/sh.h); 32 keeps a margin and makes the
 * widest row of one direction 32^2 = 1024 floats (4 KiB). Must not exceed prt::sh::kMaxOrder
 * (host/core/sh.h, 64); host/cl/sh_kernel.cpp checks that at compile time. */
#define PRT_MAX_SH_ORDER 32

/* Index of the real SH y_l^m in a coefficient vector: i = l(l+1) + m (host/core/sh.h). */
#define PRT_SH_INDEX(l, m) ((l) * ((l) + 1) + (m))

/* Number of coefficients of an order: order^2. */
#define PRT_SH_NUM_COEFFS(order) ((order) * (order))

/* The two constants of the normalised associated-Legendre recurrence used by sh_eval.cl and its
 * CPU twin (host/cl/sh_kernel.cpp), as float literals so that host and device start from the same
 * bits: y_0^0 = 1/sqrt(4 pi) = 0.28209479177387814..., and sqrt(2), the factor of every m != 0
 * real harmonic. Digits from the closed forms (17 significant digits, more than float holds). */
#define PRT_SH_Y00 0.28209479177387814f
#define PRT_SQRT2 1.4142135623730951f

/* Layout of the sh_eval kernel's arguments (sh_eval.cl):
 *   directions: count unit vectors as packed float triples x, y, z (12 bytes each; this is the
 *               memory layout of std::vector<Eigen::Vector3f>, and deliberately not float3,
 *               whose 16-byte alignment would differ from the host array);
 *   out:        count rows of order^2 floats, row-major (row d = direction d).
 * Floats per direction in the input: */
#define PRT_DIRECTION_FLOATS 3

/* ---- Transfer kernels (kernels/transfer.cl, host/cl/transfer_kernels.h) ---- */

/* Closest-hit record, the device image of prt::RayHit (host/rays/ray_caster.h): triangle index and
 * Embree's barycentrics (u, v), p = (1 - u - v) p0 + u p1 + v p2. 12 bytes, 4-byte aligned, no
 * padding; host/cl/transfer_kernels.cpp static_asserts that it matches RayHit field by field. */
typedef struct PrtRayHit {
  unsigned int prim;
  float u;
  float v;
} PrtRayHit;

/* PrtRayHit.prim of a ray that escaped (prt::RayHit::kNoHit). */
#define PRT_NO_HIT 0xffffffffu

/* rotate_sh's fixed band matrices X+ = D(Rx(+90 degrees)) and X- = D(Rx(-90 degrees)) for bands
 * 0..PRT_MAX_SH_ORDER-1, row-compressed: about 3/4 of their entries are zero by symmetry (10934
 * of 43680 nonzero over 32 bands), and skipping them is exact (a sum started at +0 is unchanged
 * by adding +-0). Rows are numbered like coefficients, r = l^2 + i for row i (m = i - l) of band
 * l; an order n uses rows below n^2. Two arrays:
 *   int   index[]: index[PRT_ROT_PLUS_FIRST + r] .. index[PRT_ROT_PLUS_FIRST + r + 1] - 1 are
 *                  the entries of row r of X+, likewise from PRT_ROT_MINUS_FIRST for X-; entry t
 *                  has column index[PRT_ROT_COLUMNS + t] within its band (0..2l, m' = col - l)
 *   float value[]: value[t], the matrix element of entry t.
 * Entries of one row are in increasing column order. */
#define PRT_ROT_ROWS (PRT_MAX_SH_ORDER * PRT_MAX_SH_ORDER)
#define PRT_ROT_PLUS_FIRST 0
#define PRT_ROT_MINUS_FIRST (PRT_ROT_ROWS + 1)
#define PRT_ROT_COLUMNS (2 * (PRT_ROT_ROWS + 1))

#endif /* PRT_KERNELS_PRT_SHARED_H */
