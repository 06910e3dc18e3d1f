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

/* ---- The SH recurrence (sh_eval.cl and transfer.cl sh_eval4, with their CPU twins) ---- */

/* The real SH basis y_0 .. y_{ORDER^2 - 1} (host/core/sh.h's convention) at the direction
 * (X, Y, Z), by the normalised associated-Legendre recurrence (sh_eval.cl's file comment derives
 * it): for each m, (re, im) = (x + i y)^m by complex products and N_m^m = NMM(m, N_{m-1}^{m-1}),
 * then for l > m
 *   N_l^m = (A z) N_{l-1}^m - B N_{l-2}^m,  A = FA(l, m), B = FB(l, m)  (N_{m-1}^m = 0),
 *   y_l^0 = N_l^0,  y_l^m = N_l^m (sqrt2 re),  y_l^-m = N_l^m (sqrt2 im)  (m > 0).
 * This is the one spelling of the recurrence for the kernels and their twins (sh_eval.cl and
 * host/cl/sh_kernel.cpp; transfer.cl sh_eval4 and host/cl/transfer_twins.cpp sh_eval_lane), so
 * that each pair performs the same float operations in the same order. T is the value type
 * (float, or float4 for four directions in lanes), ZERO and ONE its 0 and 1; NMM, FA and FB give
 * T or float values; STORE(i, v) writes y_i = v. One statement. */
#define PRT_SH_RECURRENCE(T, ZERO, ONE, ORDER, X, Y, Z, NMM, FA, FB, STORE)                     \
  do {                                                                                           \
    T prt_sh_re = ONE;                                                                           \
    T prt_sh_im = ZERO;                                                                          \
    T prt_sh_nmm = ZERO;                                                                         \
    for (int prt_sh_m = 0; prt_sh_m < (ORDER); ++prt_sh_m) {                                     \
      if (prt_sh_m > 0) {                                                                        \
        const T prt_sh_re_next = (X) * prt_sh_re - (Y) * prt_sh_im;                              \
        prt_sh_im = (X) * prt_sh_im + (Y) * prt_sh_re;                                           \
        prt_sh_re = prt_sh_re_next;                                                              \
      }                                                                                          \
      prt_sh_nmm = NMM(prt_sh_m, prt_sh_nmm);                                                    \
      const T prt_sh_cre = PRT_SQRT2 * prt_sh_re;                                                \
      const T prt_sh_cim = PRT_SQRT2 * prt_sh_im;                                                \
      T prt_sh_n2 = ZERO;                                                                        \
      T prt_sh_n1 = prt_sh_nmm;                                                                  \
      for (int prt_sh_l = prt_sh_m; prt_sh_l < (ORDER); ++prt_sh_l) {                            \
        T prt_sh_n = prt_sh_nmm;                                                                 \
        if (prt_sh_l > prt_sh_m) {                                                               \
          prt_sh_n = (FA(prt_sh_l, prt_sh_m) * (Z)) * prt_sh_n1 -                                \
                     FB(prt_sh_l, prt_sh_m) * prt_sh_n2;                                         \
          prt_sh_n2 = prt_sh_n1;                                                                 \
          prt_sh_n1 = prt_sh_n;                                                                  \
        }                                                                                        \
        if (prt_sh_m == 0) {                                                                     \
          STORE(PRT_SH_INDEX(prt_sh_l, 0), prt_sh_n);                                            \
        } else {                                                                                 \
          STORE(PRT_SH_INDEX(prt_sh_l, prt_sh_m), prt_sh_n * prt_sh_cre);                        \
          STORE(PRT_SH_INDEX(prt_sh_l, -prt_sh_m), prt_sh_n * prt_sh_cim);                       \
        }                                                                                        \
      }                                                                                          \
    }                                                                                            \
  } while (0)

/* sh_eval's factors, computed in float from exact integers (each integer below is exact in
 * float up to band 31), with PRT_SQRT the correctly rounded square root of the compiler at
 * hand: N_0^0 = 1/sqrt(4 pi); N_m^m = N_{m-1}^{m-1} sqrt((2m+1)/(2m)); at l = m + 1,
 * A = sqrt(2m+3) and B = 0; else A = sqrt((4l^2-1)/(l^2-m^2)) and
 * B = sqrt((2l+1)((l-1)^2-m^2)/((2l-3)(l^2-m^2))). */
#ifdef __OPENCL_VERSION__
#define PRT_SQRT(x) sqrt(x)
#define PRT_TO_FLOAT(i) ((float)(i))
#else
#define PRT_SQRT(x) std::sqrt(x)
#define PRT_TO_FLOAT(i) static_cast<float>(i)
#endif
#define PRT_SH_NMM(m, prev)                                                          \
  ((m) == 0 ? PRT_SH_Y00                                                            \
            : (prev) * PRT_SQRT(PRT_TO_FLOAT(2 * (m) + 1) / PRT_TO_FLOAT(2 * (m))))
#define PRT_SH_FA(l, m)                                                                    \
  ((l) == (m) + 1 ? PRT_SQRT(PRT_TO_FLOAT(2 * (m) + 3))                                   \
                  : PRT_SQRT(PRT_TO_FLOAT(4 * (l) * (l) - 1) /                            \
                              PRT_TO_FLOAT((l) * (l) - (m) * (m))))
#define PRT_SH_FB(l, m)                                                                   \
  ((l) == (m) + 1 ? 0.0f                                                                  \
                  : PRT_SQRT(PRT_TO_FLOAT((2 * (l) + 1) * (((l) - 1) * ((l) - 1) - (m) * (m))) / \
                              PRT_TO_FLOAT((2 * (l) - 3) * ((l) * (l) - (m) * (m)))))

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

/* ---- rotate_sh's factors (transfer.cl rotate_sh and host/cl/transfer_rotation.cpp) ---- */

/* The one spelling of rotate_sh's steps for the kernel and its twin (float on the device; float
 * or double on the host), each a statement on arrays of the value type T.
 *
 * PRT_QUATERNION_OF: Q[4] = (w, x, y, z) of the row-major rotation matrix R[9], Shepperd's choice
 * of the largest of 4w^2, 4x^2, 4y^2, 4z^2 (S. W. Shepperd, "Quaternion from rotation matrix",
 * J. Guidance and Control 1 (1978) 223), which sum to 4, so the divisor s = 4 |component| is at
 * least 2 and no component is found by cancellation. */
#define PRT_QUATERNION_OF(T, R, Q)                                           \
  do {                                                                       \
    const T prt_q_tr = ((R)[0] + (R)[4]) + (R)[8];                           \
    const T prt_q_d0 = (T)(1) + prt_q_tr;                        /* 4 w^2 */ \
    const T prt_q_d1 = (((T)(1) + (R)[0]) - (R)[4]) - (R)[8];   /* 4 x^2 */ \
    const T prt_q_d2 = (((T)(1) + (R)[4]) - (R)[0]) - (R)[8];   /* 4 y^2 */ \
    const T prt_q_d3 = (((T)(1) + (R)[8]) - (R)[0]) - (R)[4];   /* 4 z^2 */ \
    if (prt_q_d0 >= prt_q_d1 && prt_q_d0 >= prt_q_d2 && prt_q_d0 >= prt_q_d3) { \
      const T prt_q_s = (T)(2) * PRT_SQRT(prt_q_d0); /* 4 w */               \
      (Q)[0] = (T)(0.25) * prt_q_s;                                          \
      (Q)[1] = ((R)[7] - (R)[5]) / prt_q_s;                                  \
      (Q)[2] = ((R)[2] - (R)[6]) / prt_q_s;                                  \
      (Q)[3] = ((R)[3] - (R)[1]) / prt_q_s;                                  \
    } else if (prt_q_d1 >= prt_q_d2 && prt_q_d1 >= prt_q_d3) {               \
      const T prt_q_s = (T)(2) * PRT_SQRT(prt_q_d1); /* 4 x */               \
      (Q)[0] = ((R)[7] - (R)[5]) / prt_q_s;                                  \
      (Q)[1] = (T)(0.25) * prt_q_s;                                          \
      (Q)[2] = ((R)[1] + (R)[3]) / prt_q_s;                                  \
      (Q)[3] = ((R)[2] + (R)[6]) / prt_q_s;                                  \
    } else if (prt_q_d2 >= prt_q_d3) {                                       \
      const T prt_q_s = (T)(2) * PRT_SQRT(prt_q_d2); /* 4 y */               \
      (Q)[0] = ((R)[2] - (R)[6]) / prt_q_s;                                  \
      (Q)[1] = ((R)[1] + (R)[3]) / prt_q_s;                                  \
      (Q)[2] = (T)(0.25) * prt_q_s;                                          \
      (Q)[3] = ((R)[5] + (R)[7]) / prt_q_s;                                  \
    } else {                                                                 \
      const T prt_q_s = (T)(2) * PRT_SQRT(prt_q_d3); /* 4 z */               \
      (Q)[0] = ((R)[3] - (R)[1]) / prt_q_s;                                  \
      (Q)[1] = ((R)[2] + (R)[6]) / prt_q_s;                                  \
      (Q)[2] = ((R)[5] + (R)[7]) / prt_q_s;                                  \
      (Q)[3] = (T)(0.25) * prt_q_s;                                          \
    }                                                                        \
  } while (0)

/* PRT_EULER_FACTORS: E[6] = (e^{ia}, e^{ib}, e^{ic}) as (re, im) pairs, R = Rz(a) Ry(b) Rz(c),
 * from R's quaternion Q = (w, x, y, z) (transfer.cl's rotate_sh comment derives it): with
 * p = w + i z, q = y - i x, u = p / |p| and v = q / |q| (each 1 when its norm is 0),
 * e^{ia} = u v, e^{ic} = u conj(v), e^{ib} = (|p|^2 - |q|^2 + 2i |p| |q|) / (|p|^2 + |q|^2). */
#define PRT_EULER_FACTORS(T, Q, E)                                                     \
  do {                                                                                 \
    const T prt_e_pp = (Q)[0] * (Q)[0] + (Q)[3] * (Q)[3]; /* |p|^2 = cos^2(b/2) */     \
    const T prt_e_qq = (Q)[1] * (Q)[1] + (Q)[2] * (Q)[2]; /* |q|^2 = sin^2(b/2) */     \
    const T prt_e_np = PRT_SQRT(prt_e_pp);                                             \
    const T prt_e_nq = PRT_SQRT(prt_e_qq);                                             \
    const T prt_e_u_re = prt_e_np > (T)(0) ? (Q)[0] / prt_e_np : (T)(1);               \
    const T prt_e_u_im = prt_e_np > (T)(0) ? (Q)[3] / prt_e_np : (T)(0);               \
    const T prt_e_w_re = prt_e_nq > (T)(0) ? (Q)[2] / prt_e_nq : (T)(1);               \
    const T prt_e_w_im = prt_e_nq > (T)(0) ? -(Q)[1] / prt_e_nq : (T)(0);              \
    const T prt_e_norm = prt_e_pp + prt_e_qq;                                          \
    (E)[0] = prt_e_u_re * prt_e_w_re - prt_e_u_im * prt_e_w_im;                        \
    (E)[1] = prt_e_u_re * prt_e_w_im + prt_e_u_im * prt_e_w_re;                        \
    (E)[2] = (prt_e_pp - prt_e_qq) / prt_e_norm;                                       \
    (E)[3] = ((T)(2) * (prt_e_np * prt_e_nq)) / prt_e_norm;                            \
    (E)[4] = prt_e_u_re * prt_e_w_re + prt_e_u_im * prt_e_w_im;                        \
    (E)[5] = prt_e_u_im * prt_e_w_re - prt_e_u_re * prt_e_w_im;                        \
  } while (0)

/* PRT_MULTIPLE_ANGLES: C[m] = cos(m t), S[m] = sin(m t) for m = 0..ORDER-1, from
 * (E_RE, E_IM) = (cos t, sin t) by complex powers. */
#define PRT_MULTIPLE_ANGLES(T, ORDER, E_RE, E_IM, C, S)                       \
  do {                                                                        \
    (C)[0] = (T)(1);                                                          \
    (S)[0] = (T)(0);                                                          \
    for (int prt_a_m = 1; prt_a_m < (ORDER); ++prt_a_m) {                     \
      (C)[prt_a_m] = (C)[prt_a_m - 1] * (E_RE) - (S)[prt_a_m - 1] * (E_IM);   \
      (S)[prt_a_m] = (C)[prt_a_m - 1] * (E_IM) + (S)[prt_a_m - 1] * (E_RE);   \
    }                                                                         \
  } while (0)

/* PRT_ROTATE_Z: turns each (m, -m) pair of band L (B[L + m], m = -L..L) by m t, with C, S from
 * PRT_MULTIPLE_ANGLES. */
#define PRT_ROTATE_Z(T, B, L, C, S)                                            \
  do {                                                                         \
    for (int prt_z_m = 1; prt_z_m <= (L); ++prt_z_m) {                         \
      const T prt_z_p = (B)[(L) + prt_z_m];                                    \
      const T prt_z_n = (B)[(L) - prt_z_m];                                    \
      (B)[(L) + prt_z_m] = prt_z_p * (C)[prt_z_m] - prt_z_n * (S)[prt_z_m];     \
      (B)[(L) - prt_z_m] = prt_z_p * (S)[prt_z_m] + prt_z_n * (C)[prt_z_m];     \
    }                                                                          \
  } while (0)

/* PRT_BAND_MULTIPLY: OUT = X IN for band L of a row-compressed X (PRT_ROT_* below): FIRST is X's
 * row-start array, COLUMN and VALUE its entries; each row summed in increasing column order
 * from +0. */
#define PRT_BAND_MULTIPLY(T, FIRST, COLUMN, VALUE, L, IN, OUT)                          \
  do {                                                                                  \
    for (int prt_b_i = 0; prt_b_i < 2 * (L) + 1; ++prt_b_i) {                           \
      const int prt_b_r = (L) * (L) + prt_b_i;                                          \
      T prt_b_sum = (T)(0);                                                             \
      for (int prt_b_t = (FIRST)[prt_b_r]; prt_b_t < (FIRST)[prt_b_r + 1]; ++prt_b_t)   \
        prt_b_sum = prt_b_sum + (VALUE)[prt_b_t] * (IN)[(COLUMN)[prt_b_t]];             \
      (OUT)[prt_b_i] = prt_b_sum;                                                       \
    }                                                                                   \
  } while (0)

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

/* ---- The dipole gather (dipole.cl and its twin, host/cl/dipole_kernel.cpp) ---- */

/* OUT = e^X in float without a library exp (whose rounding differs between the host's libm and
 * a device compiler's builtins): Cody-Waite reduction X = k ln2 + r with |r| <= ln2 / 2 (ln2
 * split into 0.693359375, exact in 9 bits, and the rest), the degree-7 Taylor polynomial of e^r
 * in Horner form (truncation r^8 / 8! < 6e-9, below float rounding), then LDEXP(p, k), exact.
 * RINT and LDEXP are the language's round-half-even and ldexp (rint, ldexp in OpenCL C;
 * std::rint, std::ldexp on the host). X below -87 gives 0 (e^-87 is near float's smallest
 * normal); X must be below 88. Measured against std::exp in tests/cl/dipole_kernel_test.cpp. */
#define PRT_EXP(X, OUT, RINT, LDEXP)                                                        \
  do {                                                                                      \
    const float prt_ex = (X);                                                               \
    if (prt_ex < -87.0f) {                                                                  \
      (OUT) = 0.0f;                                                                         \
    } else {                                                                                \
      const float prt_ek = RINT(prt_ex * 1.44269504088896341f);                             \
      const float prt_er = (prt_ex - prt_ek * 0.693359375f) - prt_ek * -2.12194440e-4f;     \
      float prt_ep = 1.98412698e-4f;                                                        \
      prt_ep = prt_ep * prt_er + 1.38888889e-3f;                                            \
      prt_ep = prt_ep * prt_er + 8.33333333e-3f;                                            \
      prt_ep = prt_ep * prt_er + 4.16666667e-2f;                                            \
      prt_ep = prt_ep * prt_er + 1.66666667e-1f;                                            \
      prt_ep = prt_ep * prt_er + 0.5f;                                                      \
      prt_ep = prt_ep * prt_er + 1.0f;                                                      \
      prt_ep = prt_ep * prt_er + 1.0f;                                                      \
      (OUT) = LDEXP(prt_ep, (int)prt_ek);                                                   \
    }                                                                                       \
  } while (0)

/* The dipole profile of one channel at squared distance R2 (host/core/dipole.h, R_d(r)):
 * OUT = A [ ZR (S dr + 1) e^(-S dr) / dr^3 + ZV (S dv + 1) e^(-S dv) / dv^3 ],
 * dr = sqrt(R2 + ZR^2), dv = sqrt(R2 + ZV^2), A = alpha' / (4 pi), S = sigma_tr. */
#define PRT_DIPOLE_PROFILE(R2, A, S, ZR, ZV, OUT, SQRT, RINT, LDEXP)                        \
  do {                                                                                      \
    const float prt_dr = SQRT((R2) + (ZR) * (ZR));                                          \
    const float prt_dv = SQRT((R2) + (ZV) * (ZV));                                          \
    float prt_er_, prt_ev_;                                                                 \
    PRT_EXP(-(S) * prt_dr, prt_er_, RINT, LDEXP);                                           \
    PRT_EXP(-(S) * prt_dv, prt_ev_, RINT, LDEXP);                                           \
    (OUT) = (A) * ((ZR) * ((S) * prt_dr + 1.0f) * prt_er_ / (prt_dr * prt_dr * prt_dr) +    \
                   (ZV) * ((S) * prt_dv + 1.0f) * prt_ev_ / (prt_dv * prt_dv * prt_dv));    \
  } while (0)

/* The gather's per-channel constants: float [PRT_DIPOLE_CHANNEL_FLOATS * 3], channel c at
 * 4c: alpha' / (4 pi), sigma_tr, z_r, z_v. */
#define PRT_DIPOLE_CHANNEL_FLOATS 4

#endif /* PRT_KERNELS_PRT_SHARED_H */
