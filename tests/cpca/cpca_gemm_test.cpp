// CPCA's GEMM (host/cpca/cpca_gemm.h): the SIMD kernel this CPU runs and Eigen's fallback both
// match a double-precision product within float summation's bound, at sizes that are and are
// not multiples of the panels.
#include "host/cpca/cpca_gemm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace prt::cpca;

TEST(CpcaGemm, KernelMatchesEigenAndDouble) {
  std::mt19937 rng(24);
  std::uniform_real_distribution<float> u(-1, 1);
  for (std::size_t n : {1u, 5u, 12u, 13u, 40u})
    for (std::size_t k : {1u, 7u, 32u, 33u, 70u})
      for (std::size_t d : {1u, 3u, 64u, 101u}) {
        std::vector<float> a(n * d), b(k * d), fast(n * k), portable(n * k);
        for (float& v : a) v = u(rng);
        for (float& v : b) v = u(rng);
        detail::gemm_abt(a.data(), n, b.data(), k, d, fast.data());
        detail::gemm_abt(a.data(), n, b.data(), k, d, portable.data(), true);
        for (std::size_t i = 0; i < n; ++i)
          for (std::size_t j = 0; j < k; ++j) {
            double exact = 0, bound = 0;
            for (std::size_t t = 0; t < d; ++t) {
              exact += static_cast<double>(a[i * d + t]) * b[j * d + t];
              bound += std::abs(static_cast<double>(a[i * d + t]) * b[j * d + t]);
            }
            // Float summation: |error| <= d * 2^-24 * sum |a b| (Higham, Accuracy and
            // Stability, 3.1), with room to spare.
            const double tol = static_cast<double>(d) * 6e-8 * bound + 1e-30;
            EXPECT_NEAR(fast[i * k + j], exact, tol) << detail::gemm_kernel();
            EXPECT_NEAR(portable[i * k + j], exact, tol);
          }
      }
  const std::string name = detail::gemm_kernel();
  EXPECT_TRUE(name == "avx512" || name == "avx2" || name == "eigen") << name;
}

}  // namespace
