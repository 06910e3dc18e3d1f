// Tests for render/cpu/tonemap.h: the sRGB curve against IEC 61966-2-1 evaluated here in double,
// its inverse, the 8-bit encoding (rounding, exposure, NaN), row flipping, and PNG output and
// input (round trip, refusals that leave no file behind, errors that name the path).
#include "render/cpu/tonemap.h"

#include <gtest/gtest.h>
#include <stb/stb_image_write.h>  // an RGBA file for read_png; libstb comes with prt_render_cpu
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/core/error.h"

namespace {

namespace fs = std::filesystem;
using prt::render::Rgb8Image;

// |float srgb_encode - the double formula|: a float pow is within a few ulp of 1 (6e-8) and
// the result is at most 1, so 1e-6 leaves a margin of about 16 ulp.
constexpr double kEncodeTolerance = 1e-6;

// |srgb_decode(srgb_encode(x)) - x| <= kRoundTripRelTolerance x + kRoundTripAbsTolerance: the
// encoded value carries a float rounding (6e-8 relative) which decode's power 2.4 amplifies
// about 2.4 times, plus decode's own few ulp; the absolute part covers the linear segment.
constexpr double kRoundTripRelTolerance = 2e-6;
constexpr double kRoundTripAbsTolerance = 1e-9;

// A double reference value 255 display(x) this close to a half-integer may round either way
// in float arithmetic; elsewhere to_srgb8 must agree with the reference exactly.
constexpr double kRoundingAmbiguity = 1e-4;

double encode_reference(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u <= 0.0031308 ? 12.92 * u : 1.055 * std::pow(u, 1.0 / 2.4) - 0.055;
}

// A fresh, empty directory for one test, removed with everything in it at the end.
class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(fs::temp_directory_path() /
              ("prt_tonemap_test_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::size_t entries() const {
    return static_cast<std::size_t>(
        std::distance(fs::directory_iterator(path_), fs::directory_iterator()));
  }

 private:
  fs::path path_;
};

Rgb8Image random_image(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  Rgb8Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(3 * static_cast<std::size_t>(width * height));
  for (auto& b : image.rgb) b = static_cast<std::uint8_t>(rng() & 0xff);
  return image;
}

TEST(Tonemap, EncodeKnownValues) {
  EXPECT_EQ(prt::render::srgb_encode(0.0f), 0.0f);
  EXPECT_NEAR(prt::render::srgb_encode(1.0f), 1.0, kEncodeTolerance);
  EXPECT_NEAR(prt::render::srgb_encode(0.5f), 0.735357,
              kEncodeTolerance);  // 1.055 / 2^(1/2.4) - .055
  EXPECT_NEAR(prt::render::srgb_encode(0.18f), 0.461356, kEncodeTolerance);  // mid grey
  // The breakpoint belongs to the linear segment: 12.92 x 0.0031308.
  EXPECT_NEAR(prt::render::srgb_encode(0.0031308f), 12.92 * 0.0031308, kEncodeTolerance);
  EXPECT_NEAR(prt::render::srgb_encode(0.001f), 0.01292, kEncodeTolerance);
  // Just above the breakpoint: the power segment, continuous with the linear one to 4e-8.
  EXPECT_NEAR(prt::render::srgb_encode(0.0031309f), encode_reference(0.0031309), kEncodeTolerance);
  // Outside [0, 1] and NaN.
  EXPECT_EQ(prt::render::srgb_encode(-0.5f), 0.0f);
  EXPECT_NEAR(prt::render::srgb_encode(7.0f), 1.0, kEncodeTolerance);
  EXPECT_EQ(prt::render::srgb_encode(std::numeric_limits<float>::quiet_NaN()), 0.0f);
  EXPECT_NEAR(prt::render::srgb_encode(std::numeric_limits<float>::infinity()), 1.0,
              kEncodeTolerance);
}

TEST(Tonemap, EncodeMatchesDoubleFormulaAndIsMonotone) {
  float previous = -1.0f;
  for (int i = 0; i <= 100000; ++i) {
    const float u = static_cast<float>(i) / 100000.0f;
    const float e = prt::render::srgb_encode(u);
    ASSERT_NEAR(e, encode_reference(u), kEncodeTolerance) << "u = " << u;
    ASSERT_GE(e, previous) << "u = " << u;
    previous = e;
  }
}

TEST(Tonemap, DecodeKnownValuesAndInverse) {
  EXPECT_EQ(prt::render::srgb_decode(0.0f), 0.0f);
  EXPECT_NEAR(prt::render::srgb_decode(1.0f), 1.0, kEncodeTolerance);
  EXPECT_NEAR(prt::render::srgb_decode(0.735357f), 0.5, 1e-6);
  EXPECT_NEAR(prt::render::srgb_decode(0.04045f), 0.0031308, 1e-8);
  EXPECT_EQ(prt::render::srgb_decode(-1.0f), 0.0f);
  EXPECT_NEAR(prt::render::srgb_decode(2.0f), 1.0, kEncodeTolerance);
  std::vector<float> xs;
  for (int i = 0; i <= 20000; ++i) xs.push_back(static_cast<float>(i) / 20000.0f);
  for (float x : {1e-7f, 1e-5f, 0.0031307f, 0.0031308f, 0.0031309f, 0.04045f, 0.9999999f})
    xs.push_back(x);
  for (float x : xs) {
    const float back = prt::render::srgb_decode(prt::render::srgb_encode(x));
    ASSERT_NEAR(back, x, kRoundTripRelTolerance * x + kRoundTripAbsTolerance) << "x = " << x;
  }
}

TEST(Tonemap, To8BitKnownValues) {
  const std::vector<float> rgb = {0.0f,
                                  1.0f,
                                  0.5f,
                                  0.18f,
                                  2.0f,
                                  -1.0f,
                                  std::numeric_limits<float>::quiet_NaN(),
                                  std::numeric_limits<float>::infinity(),
                                  -std::numeric_limits<float>::infinity()};
  const std::vector<std::uint8_t> out = prt::render::to_srgb8(rgb, 0.0f);
  // 255 x 0.735357 = 187.516 -> 188; 255 x 0.461356 = 117.646 -> 118.
  const std::vector<std::uint8_t> expected = {0, 255, 188, 118, 255, 0, 0, 255, 0};
  EXPECT_EQ(out, expected);
  EXPECT_TRUE(prt::render::to_srgb8({}, 1.0f).empty());
}

TEST(Tonemap, To8BitRoundsHalfUp) {
  // In the linear segment 255 x 12.92 u crosses k + 1/2 at u = (k + 1/2) / 3294.6.
  for (int k = 0; k < 10; ++k) {
    const double u = (k + 0.5) / (255.0 * 12.92);
    const auto below = prt::render::to_srgb8({static_cast<float>(u * (1 - 1e-4))}, 0.0f);
    const auto above = prt::render::to_srgb8({static_cast<float>(u * (1 + 1e-4))}, 0.0f);
    EXPECT_EQ(below[0], k) << k;
    EXPECT_EQ(above[0], k + 1) << k;
  }
  // Every code is the round trip of its own decoded value.
  for (int k = 0; k < 256; ++k) {
    const float x = prt::render::srgb_decode(static_cast<float>(k) / 255.0f);
    EXPECT_EQ(prt::render::to_srgb8({x}, 0.0f)[0], k) << k;
  }
  // A sweep against the double reference, away from ambiguous half-integers.
  std::size_t compared = 0;
  for (int i = 0; i <= 50000; ++i) {
    const double x = i / 40000.0;  // to 1.25: the clamp too
    const double ref = 255.0 * encode_reference(x);
    if (std::abs(ref - std::floor(ref) - 0.5) < kRoundingAmbiguity) continue;
    ASSERT_EQ(prt::render::to_srgb8({static_cast<float>(x)}, 0.0f)[0],
              static_cast<int>(std::floor(ref + 0.5)))
        << "x = " << x;
    ++compared;
  }
  EXPECT_GT(compared, 49000u);
}

TEST(Tonemap, ExposureScalesByPowersOfTwo) {
  std::vector<float> half, quarter, one;
  for (int i = 0; i <= 1000; ++i) {
    const float x = static_cast<float>(i) / 1000.0f;
    one.push_back(x);
    half.push_back(x / 2);  // exact in float
    quarter.push_back(x / 4);
  }
  EXPECT_EQ(prt::render::to_srgb8(half, 1.0f), prt::render::to_srgb8(one, 0.0f));
  EXPECT_EQ(prt::render::to_srgb8(quarter, 2.0f), prt::render::to_srgb8(one, 0.0f));
  EXPECT_EQ(prt::render::to_srgb8(one, -1.0f), prt::render::to_srgb8(half, 0.0f));
  EXPECT_NE(prt::render::to_srgb8(one, 1.0f), prt::render::to_srgb8(one, 0.0f));
}

TEST(Tonemap, FlipRowsReversesRows) {
  Rgb8Image image;
  image.width = 2;
  image.height = 3;
  for (std::uint8_t i = 0; i < 18; ++i) image.rgb.push_back(i);
  const Rgb8Image flipped = prt::render::flip_rows(image);
  ASSERT_EQ(flipped.width, 2);
  ASSERT_EQ(flipped.height, 3);
  const std::vector<std::uint8_t> expected = {12, 13, 14, 15, 16, 17, 6, 7, 8,
                                              9,  10, 11, 0,  1,  2,  3, 4, 5};
  EXPECT_EQ(flipped.rgb, expected);
  EXPECT_EQ(prt::render::flip_rows(flipped).rgb, image.rgb);
  EXPECT_TRUE(prt::render::flip_rows(Rgb8Image{}).rgb.empty());
}

TEST(Tonemap, PngRoundTrip) {
  TempDir dir("round_trip");
  for (auto [w, h] : {std::pair{7, 5}, std::pair{1, 1}, std::pair{33, 2}}) {
    const Rgb8Image image = random_image(w, h, static_cast<unsigned>(w * 100 + h));
    const std::string path = dir.file("image.png");
    prt::render::write_png(path, image);
    const Rgb8Image back = prt::render::read_png(path);
    EXPECT_EQ(back.width, w);
    EXPECT_EQ(back.height, h);
    EXPECT_EQ(back.rgb, image.rgb);
    EXPECT_EQ(dir.entries(), 1u) << "a temporary file was left behind";
  }
}

TEST(Tonemap, ReadPngDropsAlpha) {
  TempDir dir("rgba");
  const std::string path = dir.file("rgba.png");
  const std::vector<std::uint8_t> rgba = {10, 20, 30, 40, 50, 60, 70, 80};  // 2 x 1
  ASSERT_NE(stbi_write_png(path.c_str(), 2, 1, 4, rgba.data(), 8), 0);
  const Rgb8Image image = prt::render::read_png(path);
  EXPECT_EQ(image.width, 2);
  EXPECT_EQ(image.height, 1);
  EXPECT_EQ(image.rgb, (std::vector<std::uint8_t>{10, 20, 30, 50, 60, 70}));
}

TEST(Tonemap, WritePngRefusesUnwritablePaths) {
  TempDir dir("unwritable");
  const Rgb8Image image = random_image(4, 4, 1);
  // A missing directory.
  const std::string missing = dir.file("no_such_dir/out.png");
  try {
    prt::render::write_png(missing, image);
    FAIL() << "writing into a missing directory did not throw";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), missing);
  }
  EXPECT_FALSE(fs::exists(missing));
  // The target is a directory: rename() fails after the data went to the temporary file.
  const std::string directory = dir.file("a_directory");
  fs::create_directory(directory);
  try {
    prt::render::write_png(directory, image);
    FAIL() << "writing over a directory did not throw";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), directory);
  }
  EXPECT_TRUE(fs::is_directory(directory));
  EXPECT_EQ(dir.entries(), 1u) << "a temporary file was left behind";
}

TEST(Tonemap, WritePngRejectsInconsistentImages) {
  TempDir dir("inconsistent");
  const std::string path = dir.file("bad.png");
  EXPECT_THROW(prt::render::write_png(path, Rgb8Image{}), prt::InputError);
  Rgb8Image short_data = random_image(3, 3, 2);
  short_data.rgb.pop_back();
  EXPECT_THROW(prt::render::write_png(path, short_data), prt::InputError);
  Rgb8Image negative = random_image(3, 3, 3);
  negative.width = -3;
  EXPECT_THROW(prt::render::write_png(path, negative), prt::InputError);
  EXPECT_EQ(dir.entries(), 0u);
}

TEST(Tonemap, ReadPngErrorsNameThePath) {
  TempDir dir("read_errors");
  const auto expect_input_error = [](const std::string& path, const std::string& what) {
    try {
      prt::render::read_png(path);
      ADD_FAILURE() << what << ": read_png did not throw";
    } catch (const prt::InputError& e) {
      EXPECT_EQ(e.subject(), path) << what;
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << what << ": " << e.what();
    }
  };
  expect_input_error(dir.file("missing.png"), "missing file");

  const std::string full = dir.file("full.png");
  prt::render::write_png(full, random_image(40, 30, 4));  // random bytes: incompressible
  const auto size = fs::file_size(full);
  ASSERT_GT(size, 1000u);
  const std::string truncated = dir.file("truncated.png");
  fs::copy_file(full, truncated);
  fs::resize_file(truncated, size / 2);
  expect_input_error(truncated, "truncated file");

  const std::string header_only = dir.file("header_only.png");
  fs::copy_file(full, header_only);
  fs::resize_file(header_only, 8);  // the signature alone
  expect_input_error(header_only, "signature only");

  const std::string empty = dir.file("empty.png");
  std::ofstream(empty).close();
  expect_input_error(empty, "empty file");

  const std::string text = dir.file("text.png");
  std::ofstream(text) << "not an image at all\n";
  expect_input_error(text, "not a PNG");
}

TEST(Tonemap, FilmicCurveKnownValuesMonotoneAndBounded) {
  // Narkowicz's fit at a few points, by hand: x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14).
  EXPECT_EQ(prt::render::filmic(0.0f), 0.0f);
  EXPECT_NEAR(prt::render::filmic(1.0f), 2.54 / 3.16, 1e-6);
  EXPECT_NEAR(prt::render::filmic(0.1f), 0.1 * 0.281 / (0.1 * 0.833 + 0.14), 1e-6);
  EXPECT_EQ(prt::render::filmic(8.0f), 1.0f);  // past 7.24 it is clamped
  EXPECT_EQ(prt::render::filmic(-1.0f), 0.0f);
  EXPECT_EQ(prt::render::filmic(std::nanf("")), 0.0f);
  float previous = 0;
  for (int i = 1; i <= 1000; ++i) {
    const float y = prt::render::filmic(0.01f * static_cast<float>(i));
    EXPECT_GE(y, previous) << i;
    EXPECT_LE(y, 1.0f);
    previous = y;
  }
  // With the curve, a value of 4 (two stops over white) is not white; without it, it is.
  const std::vector<std::uint8_t> curved = prt::render::to_srgb8({4.0f, 0.5f, 0.0f}, 0.0f, prt::render::ToneCurve::Filmic);
  EXPECT_LT(curved[0], 255);
  EXPECT_EQ(prt::render::to_srgb8({4.0f, 0.5f, 0.0f}, 0.0f, prt::render::ToneCurve::None)[0], 255);
  EXPECT_EQ(prt::render::to_srgb8({4.0f, 0.5f, 0.0f}, 0.0f, prt::render::ToneCurve::None), prt::render::to_srgb8({4.0f, 0.5f, 0.0f}, 0.0f));
  EXPECT_EQ(prt::render::parse_tone_curve("filmic"), prt::render::ToneCurve::Filmic);
  EXPECT_THROW(prt::render::parse_tone_curve("reinhard"), prt::InputError);
}

}  // namespace
