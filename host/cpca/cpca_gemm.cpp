// The GEMMs of CPCA (host/cpca/cpca_gemm.h): AVX-512 and AVX2 micro-kernels, chosen at run
// time by the CPU, with Eigen's GEMM as the fallback.
#include "host/cpca/cpca_gemm.h"

#include <algorithm>

#include "host/core/error.h"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define PRT_CPCA_X86_KERNELS 1
#else
#define PRT_CPCA_X86_KERNELS 0
#endif

namespace prt::cpca::detail {
namespace {

#if PRT_CPCA_X86_KERNELS
// 12 x 32: 24 zmm accumulators, 2 for B, 1 broadcast (of 32 registers). FMA latency 4 x 2
// pipes needs >= 8 independent accumulators.
__attribute__((target("avx512f"))) void micro_avx512(const float* a, const float* b, std::size_t d,
                                                     float* c, std::size_t ldc) {
  __m512 acc[12][2];
#pragma GCC unroll 12
  for (int r = 0; r < 12; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_ps();
  for (std::size_t t = 0; t < d; ++t, a += 12, b += 32) {
    const __m512 b0 = _mm512_loadu_ps(b), b1 = _mm512_loadu_ps(b + 16);
#pragma GCC unroll 12
    for (int r = 0; r < 12; ++r) {
      const __m512 av = _mm512_set1_ps(a[r]);
      acc[r][0] = _mm512_fmadd_ps(av, b0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_ps(av, b1, acc[r][1]);
    }
  }
#pragma GCC unroll 12
  for (int r = 0; r < 12; ++r) {
    _mm512_storeu_ps(c + static_cast<std::size_t>(r) * ldc, acc[r][0]);
    _mm512_storeu_ps(c + static_cast<std::size_t>(r) * ldc + 16, acc[r][1]);
  }
}

// 6 x 16: 12 ymm accumulators, 2 for B, 1 broadcast (of 16 registers).
__attribute__((target("avx2,fma"))) void micro_avx2(const float* a, const float* b, std::size_t d,
                                                    float* c, std::size_t ldc) {
  __m256 acc[6][2];
#pragma GCC unroll 6
  for (int r = 0; r < 6; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_ps();
  for (std::size_t t = 0; t < d; ++t, a += 6, b += 16) {
    const __m256 b0 = _mm256_loadu_ps(b), b1 = _mm256_loadu_ps(b + 8);
#pragma GCC unroll 6
    for (int r = 0; r < 6; ++r) {
      const __m256 av = _mm256_broadcast_ss(a + r);
      acc[r][0] = _mm256_fmadd_ps(av, b0, acc[r][0]);
      acc[r][1] = _mm256_fmadd_ps(av, b1, acc[r][1]);
    }
  }
#pragma GCC unroll 6
  for (int r = 0; r < 6; ++r) {
    _mm256_storeu_ps(c + static_cast<std::size_t>(r) * ldc, acc[r][0]);
    _mm256_storeu_ps(c + static_cast<std::size_t>(r) * ldc + 8, acc[r][1]);
  }
}

constexpr SimdKernel kAvx512Kernel{"avx512", 12, 32, micro_avx512};
constexpr SimdKernel kAvx2Kernel{"avx2", 6, 16, micro_avx2};

// The same in double, for the per-cluster Gram matrices (12 x 16 and 6 x 8 tiles).
__attribute__((target("avx512f"))) void micro_avx512_d(const double* a, const double* b,
                                                       std::size_t d, double* c, std::size_t ldc) {
  __m512d acc[12][2];
#pragma GCC unroll 12
  for (int r = 0; r < 12; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_pd();
  for (std::size_t t = 0; t < d; ++t, a += 12, b += 16) {
    const __m512d b0 = _mm512_loadu_pd(b), b1 = _mm512_loadu_pd(b + 8);
#pragma GCC unroll 12
    for (int r = 0; r < 12; ++r) {
      const __m512d av = _mm512_set1_pd(a[r]);
      acc[r][0] = _mm512_fmadd_pd(av, b0, acc[r][0]);
      acc[r][1] = _mm512_fmadd_pd(av, b1, acc[r][1]);
    }
  }
#pragma GCC unroll 12
  for (int r = 0; r < 12; ++r) {
    _mm512_storeu_pd(c + static_cast<std::size_t>(r) * ldc, acc[r][0]);
    _mm512_storeu_pd(c + static_cast<std::size_t>(r) * ldc + 8, acc[r][1]);
  }
}

__attribute__((target("avx2,fma"))) void micro_avx2_d(const double* a, const double* b,
                                                      std::size_t d, double* c, std::size_t ldc) {
  __m256d acc[6][2];
#pragma GCC unroll 6
  for (int r = 0; r < 6; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_pd();
  for (std::size_t t = 0; t < d; ++t, a += 6, b += 8) {
    const __m256d b0 = _mm256_loadu_pd(b), b1 = _mm256_loadu_pd(b + 4);
#pragma GCC unroll 6
    for (int r = 0; r < 6; ++r) {
      const __m256d av = _mm256_broadcast_sd(a + r);
      acc[r][0] = _mm256_fmadd_pd(av, b0, acc[r][0]);
      acc[r][1] = _mm256_fmadd_pd(av, b1, acc[r][1]);
    }
  }
#pragma GCC unroll 6
  for (int r = 0; r < 6; ++r) {
    _mm256_storeu_pd(c + static_cast<std::size_t>(r) * ldc, acc[r][0]);
    _mm256_storeu_pd(c + static_cast<std::size_t>(r) * ldc + 4, acc[r][1]);
  }
}
#endif

struct SimdKernelD {
  std::size_t mr, nr;
  void (*micro)(const double* a, const double* b, std::size_t d, double* c, std::size_t ldc);
};

#if PRT_CPCA_X86_KERNELS
constexpr SimdKernelD kAvx512KernelD{12, 16, micro_avx512_d};
constexpr SimdKernelD kAvx2KernelD{6, 8, micro_avx2_d};
#endif

}  // namespace

const SimdKernel* simd_kernel() {
#if PRT_CPCA_X86_KERNELS
  static const SimdKernel* const kernel = []() -> const SimdKernel* {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f")) return &kAvx512Kernel;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return &kAvx2Kernel;
    return nullptr;
  }();
  return kernel;
#else
  return nullptr;
#endif
}

namespace {

// The double kernel of the same instruction set as simd_kernel(), or null.
const SimdKernelD* simd_kernel_d() {
#if PRT_CPCA_X86_KERNELS
  const SimdKernel* k = simd_kernel();
  if (k == &kAvx512Kernel) return &kAvx512KernelD;
  if (k == &kAvx2Kernel) return &kAvx2KernelD;
#endif
  return nullptr;
}

}  // namespace

void gram(const RowMatD& y, Eigen::MatrixXd& g) {
  const std::size_t m = static_cast<std::size_t>(y.rows()), d = static_cast<std::size_t>(y.cols());
  const SimdKernelD* kernel = simd_kernel_d();
  if (!kernel || m == 0) {
    g = Eigen::MatrixXd::Zero(static_cast<Index>(m), static_cast<Index>(m));
    g.selfadjointView<Eigen::Lower>().rankUpdate(y);
    return;
  }
  auto pack = [&](std::size_t r, std::vector<double>& out) {
    const std::size_t panels = (m + r - 1) / r;
    out.assign(panels * r * d, 0.0);
    for (std::size_t i = 0; i < m; ++i) {
      double* dst = out.data() + (i / r) * r * d + (i % r);
      const double* src = y.data() + i * d;
      for (std::size_t t = 0; t < d; ++t) dst[t * r] = src[t];
    }
    return panels;
  };
  std::vector<double> a, b;
  const std::size_t a_panels = pack(kernel->mr, a), b_panels = pack(kernel->nr, b);
  const std::size_t ldc = b_panels * kernel->nr;
  std::vector<double> c(a_panels * kernel->mr * ldc);
  for (std::size_t j = 0; j < b_panels; ++j)
    for (std::size_t i = 0; i < a_panels; ++i)
      kernel->micro(a.data() + i * kernel->mr * d, b.data() + j * kernel->nr * d, d,
                    c.data() + i * kernel->mr * ldc + j * kernel->nr, ldc);
  g.resize(static_cast<Index>(m), static_cast<Index>(m));
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t j = 0; j < m; ++j)
      g(static_cast<Index>(i), static_cast<Index>(j)) = c[i * ldc + j];
}

GemmRows make_rows(const SimdKernel* kernel, bool left, const float* src, std::size_t rows,
                   std::size_t d, const float* subtract, double* norms, double scale) {
  GemmRows out;
  out.rows = rows;
  out.d = d;
  out.r = kernel ? (left ? kernel->mr : kernel->nr) : 1;
  const std::size_t r = out.r, panels = (rows + r - 1) / r;
  out.data.resize(panels * r * d);
  for (std::size_t panel = 0; panel < panels; ++panel) {
    const std::size_t i0 = panel * r, live = std::min(r, rows - i0);
    for (std::size_t i = 0; i < r; ++i) {
      float* dst = out.data.data() + panel * r * d + i;
      if (i >= live) {
        for (std::size_t t = 0; t < d; ++t) dst[t * r] = 0.0f;
        continue;
      }
      const float* row = src + (i0 + i) * d;
      if (!subtract && scale == 1.0 && !norms) {  // a plain copy: each value is its own float
        for (std::size_t t = 0; t < d; ++t) dst[t * r] = row[t];
        continue;
      }
      double norm = 0;
      for (std::size_t t = 0; t < d; ++t) {
        const double centred = subtract ? static_cast<double>(row[t]) - subtract[t] : row[t];
        const float v = static_cast<float>(centred * scale);
        dst[t * r] = v;
        norm += static_cast<double>(v) * v;
      }
      if (norms) norms[i0 + i] = norm;
    }
  }
  return out;
}

void unpack_row(const GemmRows& g, std::size_t i, float* out) {
  const float* src = g.data.data() + (i / g.r) * g.r * g.d + (i % g.r);
  for (std::size_t t = 0; t < g.d; ++t) out[t] = src[t * g.r];
}

std::size_t padded_cols(const GemmRows& b) { return (b.rows + b.r - 1) / b.r * b.r; }

void multiply(const SimdKernel* kernel, const GemmRows& a, std::size_t a0, std::size_t n,
              const GemmRows& b, float* c, std::size_t ldc) {
  multiply_rows(kernel, a, a0, n, b, 0, b.rows, c, ldc);
}

void multiply_rows(const SimdKernel* kernel, const GemmRows& a, std::size_t a0, std::size_t n,
                   const GemmRows& b, std::size_t b0, std::size_t m, float* c, std::size_t ldc) {
  if (n == 0 || m == 0) return;
  const std::size_t d = a.d;
  PRT_CHECK(b0 % b.r == 0 && b0 + m <= b.rows);
  if (kernel) {
    const std::size_t mr = kernel->mr, nr = kernel->nr;
    PRT_CHECK(a.r == mr && b.r == nr && a0 % mr == 0);
    const std::size_t first = a0 / mr, a_panels = (n + mr - 1) / mr;
    const std::size_t b_first = b0 / nr, b_panels = (m + nr - 1) / nr;
    for (std::size_t j = 0; j < b_panels; ++j)
      for (std::size_t i = 0; i < a_panels; ++i)
        kernel->micro(a.data.data() + (first + i) * mr * d, b.data.data() + (b_first + j) * nr * d,
                      d, c + i * mr * ldc + j * nr, ldc);
    return;
  }
  const Eigen::Map<const RowMatF> x(a.data.data() + a0 * d, static_cast<Index>(n),
                                    static_cast<Index>(d));
  const Eigen::Map<const RowMatF> y(b.data.data() + b0 * d, static_cast<Index>(m),
                                    static_cast<Index>(d));
  Eigen::Map<RowMatF, 0, Eigen::OuterStride<>> out(c, static_cast<Index>(n), static_cast<Index>(m),
                                                   Eigen::OuterStride<>(static_cast<Index>(ldc)));
  out.noalias() = x * y.transpose();
}

void gemm_abt(const float* a, std::size_t n, const float* b, std::size_t k, std::size_t d, float* c,
              bool portable) {
  if (n == 0 || k == 0) return;
  const SimdKernel* kernel = portable ? nullptr : simd_kernel();
  const GemmRows left = make_rows(kernel, true, a, n, d, nullptr, nullptr);
  const GemmRows right = make_rows(kernel, false, b, k, d, nullptr, nullptr);
  const std::size_t ldc = padded_cols(right);
  std::vector<float> out((n + left.r - 1) / left.r * left.r * ldc);
  multiply(kernel, left, 0, n, right, out.data(), ldc);
  for (std::size_t i = 0; i < n; ++i) std::copy_n(out.data() + i * ldc, k, c + i * k);
}

const char* gemm_kernel() {
  const SimdKernel* kernel = simd_kernel();
  return kernel ? kernel->name : "eigen";
}

}  // namespace prt::cpca::detail
