// Real spherical harmonics for a batch of directions, in float.
//
// Convention: host/core/sh.h (no Condon-Shortley phase; band 1 = sqrt(3/(4 pi)) (y, z, x); index
// l(l+1)+m). CPU twin: prt::evaluate_sh_twin in host/cl/sh_kernel.cpp, the same operations in the
// same order; tests/cl/sh_kernel_test.cpp compares the two.
//
// Method (no factorials, no trigonometry, regular at the poles). With P_l^m = sin^m(theta) Q_l^m
// (Q a polynomial in z = cos theta) and sin^m(theta) e^{i m phi} = (x + i y)^m,
//   y_l^m = sqrt(2) N_l^|m|(z) Re (x + i y)^m  (m > 0),  N_l^0(z)  (m = 0),
//           sqrt(2) N_l^|m|(z) Im (x + i y)^|m| (m < 0),
// where N_l^m = K_l^m Q_l^m carries the normalisation. N obeys the normalised recurrences
//   N_0^0 = 1/sqrt(4 pi),              N_m^m = sqrt((2m+1)/(2m)) N_{m-1}^{m-1},
//   N_{m+1}^m = sqrt(2m+3) z N_m^m,    N_l^m = a_l^m z N_{l-1}^m - b_l^m N_{l-2}^m,
//   a_l^m = sqrt((4l^2-1)/(l^2-m^2)),  b_l^m = sqrt((2l+1)((l-1)^2-m^2)/((2l-3)(l^2-m^2))),
// obtained by dividing the textbook Legendre recurrences by sin^m and multiplying by K_l^m; each
// factor is O(1)..O(sqrt(l)), so nothing overflows or cancels catastrophically up to band 31.
// (x + i y)^m is carried by complex multiplication.
//
// Reproducibility with the twin: the host adds -cl-fp32-correctly-rounded-divide-sqrt when the
// device supports it, FP_CONTRACT is off (no fused multiply-add), and every integer in the
// recurrence factors is exact in float (at most 63 * 900 < 2^24), so on a conforming device
// every operation rounds exactly as on the host.
#include "prt_shared.h"

#pragma OPENCL FP_CONTRACT OFF

// One work item per direction. count directions in, count rows of order^2 floats out
// (prt_shared.h). Precondition (checked by the host): 1 <= order <= PRT_MAX_SH_ORDER.
__kernel void sh_eval(__global const float* directions, const int count, const int order,
                      __global float* out) {
  const int d = (int)get_global_id(0);
  if (d >= count) return;  // the global size may be rounded up past count
  const float x = directions[PRT_DIRECTION_FLOATS * d + 0];
  const float y = directions[PRT_DIRECTION_FLOATS * d + 1];
  const float z = directions[PRT_DIRECTION_FLOATS * d + 2];
  __global float* row = out + (size_t)d * (size_t)PRT_SH_NUM_COEFFS(order);

#define PRT_SH_STORE_ROW(i, v) (row[(i)] = (v))
  PRT_SH_RECURRENCE(float, 0.0f, 1.0f, order, x, y, z, PRT_SH_NMM, PRT_SH_FA, PRT_SH_FB,
                    PRT_SH_STORE_ROW);
#undef PRT_SH_STORE_ROW
}
