// Tests of host/core/colour.h: the sRGB decoding's published values, its ends and its inverse.
#include "host/core/colour.h"

#include <gtest/gtest.h>

#include <cmath>

namespace prt {
namespace {

// Rounding of the published 4-digit values.
constexpr double kPublishedDigits = 5e-5;
constexpr double kRoundTrip = 1e-12;

TEST(Colour, SrgbHalfIsPointTwoOneFourLinear) {
  EXPECT_NEAR(srgb_to_linear(0.5), 0.2140, kPublishedDigits);
  // 8-bit 188 is the encoded value closest to linear 0.5.
  EXPECT_NEAR(srgb_to_linear(188.0 / 255.0), 0.5029, kPublishedDigits);
}

TEST(Colour, SrgbEndsAndLinearSegment) {
  EXPECT_EQ(srgb_to_linear(0.0), 0.0);
  EXPECT_NEAR(srgb_to_linear(1.0), 1.0, kRoundTrip);
  EXPECT_DOUBLE_EQ(srgb_to_linear(0.02), 0.02 / 12.92);
  // The two pieces meet at the knee (continuity to 1e-7, the standard's rounding of 0.04045).
  EXPECT_NEAR(0.04045 / 12.92, std::pow((0.04045 + 0.055) / 1.055, 2.4), 1e-7);
}

TEST(Colour, LinearToSrgbInvertsIt) {
  for (int i = 0; i <= 100; ++i) {
    const double e = i / 100.0;
    EXPECT_NEAR(linear_to_srgb(srgb_to_linear(e)), e, kRoundTrip) << e;
  }
}

}  // namespace
}  // namespace prt
