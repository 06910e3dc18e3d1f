// Tests of host/core/random.h: SplitMix64's published stream, the uniform's range and mean.
#include "host/core/random.h"

#include <gtest/gtest.h>

namespace prt {
namespace {

TEST(Random, SplitMix64MatchesTheReferenceStream) {
  // The first outputs of the reference implementation (Vigna's splitmix64.c) seeded with 0.
  SplitMix64 r(0);
  EXPECT_EQ(r.next(), 0xe220a8397b1dcdafull);
  EXPECT_EQ(r.next(), 0x6e789e6aa1b965f4ull);
  EXPECT_EQ(r.next(), 0x06c45d188009454full);
}

TEST(Random, UniformIsInTheUnitIntervalWithMeanOneHalf) {
  SplitMix64 r(42);
  constexpr int kDraws = 1000000;
  double sum = 0;
  for (int i = 0; i < kDraws; ++i) {
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  // Standard error of the mean of U(0, 1): sqrt(1/12 / n) = 2.9e-4; five of them.
  EXPECT_NEAR(sum / kDraws, 0.5, 5 * 2.9e-4);
}

TEST(Random, Mix64IsABijectionOnSmallInputs) {
  // Distinct inputs give distinct outputs (it is invertible); check a run of consecutive ones.
  std::uint64_t prev = mix64(0);
  EXPECT_EQ(prev, 0u);  // 0 is its fixed point
  for (std::uint64_t z = 1; z < 1000; ++z) EXPECT_NE(mix64(z), mix64(z - 1));
}

}  // namespace
}  // namespace prt
