// Tests for host/io/image_io.h: OpenEXR round trips for every compression, Radiance RGBE round trips,
// the channel layouts and file structures the reader accepts, and every kind of bad file
// (missing, empty, garbage, truncated, corrupted, non-finite) giving an InputError that names the
// file. Files are written under $PRT_TEST_TMP (set by ctest) or the system temporary directory.
#include "host/io/image_io.h"

#include <gtest/gtest.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <ImfTiledRgbaFile.h>
#include <half.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "tests/test_maps.h"
#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::ExrCompression;
using prt::Image;
using prt::test::read_bytes;
using prt::test::write_bytes;

// ---- Tolerances (each measured on the images below; see the comments) ----

// Lossy OpenEXR compressions on the smooth test image, relative to max(|value|, 1). Measured
// maxima: 7.9e-3 for B44 and B44A (4x4 blocks of half values, differences quantised to 6 bits
// in a log-like domain) and 7.9e-3 for DWAA and DWAB (8x8 DCT blocks at OpenEXR's default level
// 45). Bound: 2.5e-2, three times the worst measurement.
constexpr double kLossyExrRelTol = 2.5e-2;
// Mean relative error of the same compressions, a second, tighter check that the data did not
// degrade as a whole. Measured: 6.7e-4 (B44, B44A), 1.45e-3 (DWAA, DWAB). Bound: 5e-3.
constexpr double kLossyExrMeanRelTol = 5e-3;

// RGBE: three 8-bit mantissas share the exponent of the largest channel, and stb_image_write
// truncates, so each channel is within one mantissa step, 2^(e-8) with max(R, G, B) in
// [2^(e-1), 2^e): |decoded - value| < max(R, G, B) / 128.
constexpr double kRgbeRelTol = 1.0 / 128.0;

// Luminance/chroma (OpenEXR's WRITE_YC) on a constant colour: Y, (R-Y)/Y and (B-Y)/Y are stored
// as half, the chroma is subsampled 2x2 and reconstructed with OpenEXR's filters, so several half
// roundings (2^-11 relative each) compound. Measured 7.0e-3 relative; bound 2e-2.
constexpr double kYcRelTol = 2e-2;

// ---- Helpers ----

class ImageIoTest : public prt::test::TempDirTest {
 protected:
  ImageIoTest() : TempDirTest("image_io_test") {}
};

// Smooth HDR content in [0.05, ~5.3], distinct per channel and asymmetric in x and y (so a
// flipped or transposed read cannot pass). Sizes not multiples of 4, 8, 16 or 32 exercise the
// partial blocks and chunks of every compression.
Image smooth_image(int width = 67, int height = 45) {
  return prt::test::image_of(width, height, [](int x, int y, int c) {
    const float fx = float(x), fy = float(y), fc = float(c);
    return 0.05f +
           4.0f * (0.5f + 0.5f * std::sin(0.11f * fx + 0.7f * fc)) *
               (0.5f + 0.5f * std::cos(0.07f * fy)) +
           0.01f * fx + 0.02f * fy * (fc + 1) / 3.0f;
  });
}

// Values spread over the whole half range, signs and subnormals included: lossless paths must
// reproduce the half-rounded value of every one of them exactly.
Image wide_range_image(int width = 37, int height = 29, unsigned seed = 7) {
  Image image;
  image.width = width;
  image.height = height;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> exponent(-20.0f, 15.9f);  // 2^-20 .. 2^15.9 < 65504
  std::bernoulli_distribution negative(0.2);
  image.rgb.resize(3 * static_cast<std::size_t>(width) * height);
  for (float& v : image.rgb) v = (negative(rng) ? -1.0f : 1.0f) * std::exp2(exponent(rng));
  image.rgb[0] = 0.0f;
  image.rgb[1] = 65504.0f;  // the largest half
  image.rgb[2] = 0x1p-24f;  // the smallest half subnormal
  return image;
}

float to_half(float v) { return float(Imath::half(v)); }

// load_image must throw InputError naming the file; returns the message.
std::string expect_input_error(const std::string& file) {
  try {
    prt::load_image(file);
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), file);
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << file << ": not an InputError: " << e.what();
    return "";
  }
  ADD_FAILURE() << file << " loaded without error";
  return "";
}

constexpr ExrCompression kLossless[] = {ExrCompression::None, ExrCompression::RLE,
                                        ExrCompression::ZIPS, ExrCompression::ZIP,
                                        ExrCompression::PIZ,  ExrCompression::PXR24};
constexpr ExrCompression kLossy[] = {ExrCompression::B44, ExrCompression::B44A,
                                     ExrCompression::DWAA, ExrCompression::DWAB};

Imf::Compression imf_compression_of(const std::string& file) {
  Imf::InputFile in(file.c_str());
  return in.header().compression();
}

// Writes an OpenEXR file with arbitrary FLOAT channels through the OpenEXR API (the project's
// writer only writes half RGB). values[c] holds channel c, width * height floats.
void write_float_exr(const std::string& file, int width, int height,
                     const std::vector<std::string>& names, std::vector<std::vector<float>>& values,
                     Imath::Box2i window = Imath::Box2i()) {
  if (window.isEmpty()) window = Imath::Box2i({0, 0}, {width - 1, height - 1});
  Imf::Header header(window, window);
  header.compression() = Imf::ZIP_COMPRESSION;
  Imf::FrameBuffer frame;
  for (std::size_t c = 0; c < names.size(); ++c) {
    header.channels().insert(names[c], Imf::Channel(Imf::FLOAT));
    frame.insert(names[c], Imf::Slice::Make(Imf::FLOAT, values[c].data(), window));
  }
  Imf::OutputFile out(file.c_str(), header);
  out.setFrameBuffer(frame);
  out.writePixels(height);
}

// ---- OpenEXR round trips ----

TEST_F(ImageIoTest, ExrLosslessCompressionsRoundTripExactlyAtHalfPrecision) {
  const Image image = wide_range_image();
  const Imf::Compression expected[] = {Imf::NO_COMPRESSION,   Imf::RLE_COMPRESSION,
                                       Imf::ZIPS_COMPRESSION, Imf::ZIP_COMPRESSION,
                                       Imf::PIZ_COMPRESSION,  Imf::PXR24_COMPRESSION};
  for (std::size_t k = 0; k < std::size(kLossless); ++k) {
    const ExrCompression c = kLossless[k];
    SCOPED_TRACE(prt::to_string(c));
    const std::string file = path(std::string("lossless_") + prt::to_string(c) + ".exr");
    prt::write_exr(file, image, c);
    EXPECT_EQ(imf_compression_of(file), expected[k]);  // the file really uses that method
    const Image back = prt::load_image(file);
    ASSERT_EQ(back.width, image.width);
    ASSERT_EQ(back.height, image.height);
    ASSERT_EQ(back.rgb.size(), image.rgb.size());
    for (std::size_t i = 0; i < image.rgb.size(); ++i)
      ASSERT_EQ(back.rgb[i], to_half(image.rgb[i])) << "value " << i << " = " << image.rgb[i];
  }
}

TEST_F(ImageIoTest, ExrLossyCompressionsRoundTripWithinTolerance) {
  const Image image = smooth_image();
  const Imf::Compression expected[] = {Imf::B44_COMPRESSION, Imf::B44A_COMPRESSION,
                                       Imf::DWAA_COMPRESSION, Imf::DWAB_COMPRESSION};
  for (std::size_t k = 0; k < std::size(kLossy); ++k) {
    const ExrCompression c = kLossy[k];
    SCOPED_TRACE(prt::to_string(c));
    const std::string file = path(std::string("lossy_") + prt::to_string(c) + ".exr");
    prt::write_exr(file, image, c);
    EXPECT_EQ(imf_compression_of(file), expected[k]);
    const Image back = prt::load_image(file);
    ASSERT_EQ(back.width, image.width);
    ASSERT_EQ(back.height, image.height);
    double worst = 0, sum = 0;
    for (std::size_t i = 0; i < image.rgb.size(); ++i) {
      const double rel =
          std::abs(back.rgb[i] - image.rgb[i]) / std::max(1.0f, std::abs(image.rgb[i]));
      worst = std::max(worst, rel);
      sum += rel;
    }
    const double mean = sum / double(image.rgb.size());
    EXPECT_LE(worst, kLossyExrRelTol);
    EXPECT_LE(mean, kLossyExrMeanRelTol);
    std::cout << "[ measure  ] " << prt::to_string(c) << ": max relative error " << worst
              << ", mean " << mean << "\n";
  }
}

TEST_F(ImageIoTest, ExrWriterClampsToTheHalfRange) {
  Image image = smooth_image(9, 4);
  image.rgb[0] = 1e6f;
  image.rgb[1] = -1e6f;
  const std::string file = path("clamped.exr");
  prt::write_exr(file, image, ExrCompression::ZIP);
  const Image back = prt::load_image(file);  // no infinity in the file, so it loads
  EXPECT_EQ(back.rgb[0], 65504.0f);
  EXPECT_EQ(back.rgb[1], -65504.0f);
}

TEST_F(ImageIoTest, ExrFloatChannelsLoadAtFullPrecision) {
  // A float file with values beyond the half range: the reader must not go through half.
  const int w = 5, h = 3;
  std::vector<std::vector<float>> v(3, std::vector<float>(w * h));
  for (int i = 0; i < w * h; ++i) {
    v[0][i] = 1.2345678f * float(i + 1);
    v[1][i] = 1e6f + float(i);
    v[2][i] = 1e-7f * float(i);
  }
  const std::string file = path("float.exr");
  write_float_exr(file, w, h, {"R", "G", "B"}, v);
  const Image back = prt::load_image(file);
  for (int i = 0; i < w * h; ++i)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(back.rgb[3 * i + c], v[c][i]) << i << " " << c;
}

TEST_F(ImageIoTest, ExrGreyRgbaYcTiledAndOffsetWindowsLoad) {
  const int w = 12, h = 10;
  // Y only: grey, copied to R, G, B.
  {
    std::vector<std::vector<float>> v(1, std::vector<float>(w * h));
    for (int i = 0; i < w * h; ++i) v[0][i] = 0.25f * float(i);
    write_float_exr(path("grey.exr"), w, h, {"Y"}, v);
    const Image back = prt::load_image(path("grey.exr"));
    ASSERT_EQ(back.width, w);
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 3; ++c) ASSERT_EQ(back.rgb[3 * i + c], v[0][i]);
  }
  // RGBA: alpha ignored.
  {
    std::vector<std::vector<float>> v(4, std::vector<float>(w * h));
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 4; ++c) v[c][i] = float(c + 1) + 0.5f * float(i);
    write_float_exr(path("rgba.exr"), w, h, {"R", "G", "B", "A"}, v);
    const Image back = prt::load_image(path("rgba.exr"));
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 3; ++c) ASSERT_EQ(back.rgb[3 * i + c], v[c][i]);
  }
  // Data window not at the origin: the image is the data window, row 0 its top row.
  {
    std::vector<std::vector<float>> v(3, std::vector<float>(w * h));
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 3; ++c) v[c][i] = float(i) + 0.25f * float(c);
    write_float_exr(path("offset.exr"), w, h, {"R", "G", "B"}, v,
                    Imath::Box2i({-3, 20}, {-3 + w - 1, 20 + h - 1}));
    const Image back = prt::load_image(path("offset.exr"));
    ASSERT_EQ(back.width, w);
    ASSERT_EQ(back.height, h);
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 3; ++c) ASSERT_EQ(back.rgb[3 * i + c], v[c][i]);
  }
  // Luminance/chroma (chroma subsampled 2x2), constant colour.
  {
    const Imf::Rgba colour(0.8f, 0.4f, 0.2f, 1.0f);
    std::vector<Imf::Rgba> pixels(w * h, colour);
    {
      Imf::RgbaOutputFile out(path("yc.exr").c_str(), w, h, Imf::WRITE_YC);
      out.setFrameBuffer(pixels.data(), 1, w);
      out.writePixels(h);
    }
    const Image back = prt::load_image(path("yc.exr"));
    const float expected[3] = {0.8f, 0.4f, 0.2f};
    for (int i = 0; i < w * h; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(back.rgb[3 * i + c], expected[c], kYcRelTol * expected[c]) << i << " " << c;
  }
  // Tiled: 16 x 16 tiles over 40 x 23 pixels, so the last tile column and row are partial.
  {
    const int tw = 40, th = 23;
    std::vector<Imf::Rgba> pixels(tw * th);
    for (int i = 0; i < tw * th; ++i) pixels[i] = Imf::Rgba(float(i), 1.0f, 0.5f * float(i % 7));
    {
      Imf::TiledRgbaOutputFile out(path("tiled.exr").c_str(), tw, th, 16, 16, Imf::ONE_LEVEL,
                                   Imf::ROUND_DOWN, Imf::WRITE_RGB);
      out.setFrameBuffer(pixels.data(), 1, tw);
      out.writeTiles(0, out.numXTiles() - 1, 0, out.numYTiles() - 1);
    }
    const Image back = prt::load_image(path("tiled.exr"));
    ASSERT_EQ(back.width, tw);
    ASSERT_EQ(back.height, th);
    for (int i = 0; i < tw * th; ++i) {
      ASSERT_EQ(back.rgb[3 * i + 0], float(pixels[i].r));
      ASSERT_EQ(back.rgb[3 * i + 2], float(pixels[i].b));
    }
  }
}

TEST_F(ImageIoTest, ExrWithoutColourChannelsIsInputError) {
  std::vector<std::vector<float>> v(2, std::vector<float>(6, 1.0f));
  write_float_exr(path("depth.exr"), 3, 2, {"Z", "R"}, v);
  const std::string what = expect_input_error(path("depth.exr"));
  EXPECT_NE(what.find("no R, G, B or Y"), std::string::npos) << what;
  EXPECT_NE(what.find("Z"), std::string::npos) << what;  // lists the channels it found
}

// ---- Radiance round trips ----

void expect_rgbe_close(const Image& back, const Image& image) {
  ASSERT_EQ(back.width, image.width);
  ASSERT_EQ(back.height, image.height);
  for (std::size_t p = 0; p < image.rgb.size(); p += 3) {
    const float* v = &image.rgb[p];
    const float largest = std::max({v[0], v[1], v[2], 0.0f});
    for (int c = 0; c < 3; ++c)
      ASSERT_LE(std::abs(back.rgb[p + c] - std::max(v[c], 0.0f)), kRgbeRelTol * largest)
          << "pixel " << p / 3 << " channel " << c << ": " << v[c] << " -> " << back.rgb[p + c];
  }
}

TEST_F(ImageIoTest, HdrRoundTripWithinRgbePrecision) {
  // Width 67 uses RLE scanlines, width 5 flat ones (stb_image_write: RLE only for 8..32767).
  for (const Image& image : {smooth_image(), smooth_image(5, 6), wide_range_image(64, 3)}) {
    SCOPED_TRACE(std::to_string(image.width) + " x " + std::to_string(image.height));
    Image positive = image;
    for (float& v : positive.rgb) v = std::abs(v);
    const std::string file = path("round_trip_" + std::to_string(image.width) + ".hdr");
    prt::write_hdr(file, positive);
    EXPECT_EQ(read_bytes(file).rfind("#?RADIANCE\n", 0), 0u);
    expect_rgbe_close(prt::load_image(file), positive);
  }
}

TEST_F(ImageIoTest, HdrWriterClampsNegativeValuesToZero) {
  Image image = smooth_image(10, 2);
  image.rgb[0] = -3.0f;
  prt::write_hdr(path("negative.hdr"), image);
  const Image back = prt::load_image(path("negative.hdr"));
  EXPECT_EQ(back.rgb[0], 0.0f);
  expect_rgbe_close(back, image);
}

TEST_F(ImageIoTest, FormatIsDetectedByContentNotExtension) {
  const Image image = smooth_image(16, 8);
  prt::write_exr(path("really_exr.hdr"), image, ExrCompression::PIZ);
  prt::write_hdr(path("really_hdr.exr"), image);
  const Image a = prt::load_image(path("really_exr.hdr"));
  for (std::size_t i = 0; i < image.rgb.size(); ++i) ASSERT_EQ(a.rgb[i], to_half(image.rgb[i]));
  expect_rgbe_close(prt::load_image(path("really_hdr.exr")), image);
}

// ---- Bad files ----

TEST_F(ImageIoTest, MissingFileIsInputError) {
  const std::string what = expect_input_error(path("does_not_exist.exr"));
  EXPECT_NE(what.find("No such file"), std::string::npos) << what;
}

TEST_F(ImageIoTest, DirectoryIsInputError) { expect_input_error(dir_.string()); }

TEST_F(ImageIoTest, ZeroLengthFileIsInputError) {
  write_bytes(path("empty.exr"), "");
  const std::string what = expect_input_error(path("empty.exr"));
  EXPECT_NE(what.find("empty"), std::string::npos) << what;
}

TEST_F(ImageIoTest, GarbageIsInputError) {
  std::mt19937 rng(3);
  std::string garbage(4096, '\0');
  for (char& c : garbage) c = static_cast<char>(rng());
  garbage[0] = 'G';  // not either magic number
  write_bytes(path("garbage.exr"), garbage);
  EXPECT_NE(expect_input_error(path("garbage.exr")).find("not an OpenEXR or Radiance"),
            std::string::npos);
  // Valid magic numbers followed by garbage.
  garbage[0] = 0x76, garbage[1] = 0x2f, garbage[2] = 0x31, garbage[3] = 0x01;
  write_bytes(path("garbage_after_exr_magic.exr"), garbage);
  expect_input_error(path("garbage_after_exr_magic.exr"));
  write_bytes(path("garbage_after_hdr_magic.hdr"), "#?RADIANCE\n" + garbage.substr(4));
  expect_input_error(path("garbage_after_hdr_magic.hdr"));
  // A PNG signature: not an HDR format.
  write_bytes(path("picture.png"), std::string("\x89PNG\r\n\x1a\n", 8) + garbage);
  expect_input_error(path("picture.png"));
}

TEST_F(ImageIoTest, TruncatedExrIsInputError) {
  for (ExrCompression c :
       {ExrCompression::None, ExrCompression::ZIP, ExrCompression::PIZ, ExrCompression::DWAB}) {
    SCOPED_TRACE(prt::to_string(c));
    const std::string whole = path("whole.exr");
    prt::write_exr(whole, smooth_image(), c);
    const std::string bytes = read_bytes(whole);
    // Inside the magic number, inside the header, inside the line offset table, halfway through
    // the pixel data, and one byte short of the end.
    for (std::size_t size : {std::size_t{3}, std::size_t{40}, bytes.size() / 2, bytes.size() - 1}) {
      SCOPED_TRACE(size);
      const std::string cut = path("truncated_" + std::to_string(size) + ".exr");
      write_bytes(cut, bytes.substr(0, size));
      expect_input_error(cut);
    }
  }
}

// A header whose data window claims far more pixels than the file could encode (here 2^27
// pixels in a file of a few hundred bytes) is refused before the pixels are allocated.
TEST_F(ImageIoTest, ExrHeaderClaimingMorePixelsThanTheFileHoldsIsInputError) {
  const std::string whole = path("small.exr");
  prt::write_exr(whole, smooth_image(4, 4), ExrCompression::ZIPS);
  std::string bytes = read_bytes(whole);
  const std::string key("dataWindow\0box2i\0", 17);
  const std::size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  // box2i: the attribute size (4 bytes), then min.x, min.y, max.x, max.y (little-endian int32).
  // ZIPS stores one row per chunk, so the line offset table stays 4 entries long.
  const std::int32_t max_x = (1 << 25) - 1;
  std::memcpy(bytes.data() + at + key.size() + 4 + 8, &max_x, sizeof max_x);
  write_bytes(path("huge_window.exr"), bytes);
  const std::string message = expect_input_error(path("huge_window.exr"));
  EXPECT_NE(message.find("33554432 x 4 pixels"), std::string::npos) << message;
  EXPECT_NE(message.find("truncated or corrupted"), std::string::npos) << message;
}

TEST_F(ImageIoTest, TruncatedHdrIsInputError) {
  for (int width : {67, 5}) {  // RLE and flat scanlines
    SCOPED_TRACE(width);
    const std::string whole = path("whole.hdr");
    prt::write_hdr(whole, smooth_image(width, 9));
    const std::string bytes = read_bytes(whole);
    const std::size_t data_start = bytes.find("+X") + bytes.substr(bytes.find("+X")).find('\n') + 1;
    // Inside the magic line, inside the header, right after the resolution line, halfway, one
    // byte short.
    for (std::size_t size :
         {std::size_t{5}, std::size_t{30}, data_start, bytes.size() / 2, bytes.size() - 1}) {
      SCOPED_TRACE(size);
      const std::string cut = path("truncated_" + std::to_string(size) + ".hdr");
      write_bytes(cut, bytes.substr(0, size));
      expect_input_error(cut);
    }
  }
}

// Resolutions whose product overflows 64 bits (found by fuzz_environment_hdr: the size check
// multiplied them, undefined behaviour) are refused as too large, as are ones just past 2^28.
TEST_F(ImageIoTest, HugeHdrResolutionsAreRefusedWithoutOverflow) {
  for (const std::string& res :
       {std::string("-Y 4 +X 899999999999999999999999999"), std::string("-Y 16385 +X 16385"),
        std::string("-Y 9223372036854775807 +X 4")}) {
    SCOPED_TRACE(res);
    write_bytes(path("huge.hdr"), "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + res + "\n");
    EXPECT_NE(expect_input_error(path("huge.hdr")).find(path("huge.hdr")), std::string::npos);
  }
}

TEST_F(ImageIoTest, CorruptedHdrIsInputError) {
  prt::write_hdr(path("whole.hdr"), smooth_image(67, 4));
  const std::string bytes = read_bytes(path("whole.hdr"));
  const std::size_t data_start = bytes.find("+X") + bytes.substr(bytes.find("+X")).find('\n') + 1;
  // A zero run length right after the first scanline header (stb_image alone would loop forever).
  std::string zero_run = bytes;
  zero_run[data_start + 4] = 0;
  write_bytes(path("zero_run.hdr"), zero_run);
  expect_input_error(path("zero_run.hdr"));
  // A scanline length that disagrees with the width.
  std::string bad_length = bytes;
  bad_length[data_start + 3] = static_cast<char>(66);
  write_bytes(path("bad_length.hdr"), bad_length);
  expect_input_error(path("bad_length.hdr"));
  // Other Radiance formats and orientations are unsupported.
  std::string xyze = bytes;
  xyze.replace(xyze.find("32-bit_rle_rgbe"), 15, "32-bit_rle_xyze");
  write_bytes(path("xyze.hdr"), xyze);
  EXPECT_NE(expect_input_error(path("xyze.hdr")).find("xyze"), std::string::npos);
  std::string flipped = bytes;
  flipped.replace(flipped.find("-Y"), 2, "+Y");
  write_bytes(path("flipped.hdr"), flipped);
  expect_input_error(path("flipped.hdr"));
}

TEST_F(ImageIoTest, NonFinitePixelsAreCounted) {
  const int w = 6, h = 4;
  std::vector<std::vector<float>> v(3, std::vector<float>(w * h, 0.5f));
  v[0][2 * w + 3] = std::numeric_limits<float>::quiet_NaN();  // pixel (3, 2): the first bad one
  v[2][2 * w + 3] = std::numeric_limits<float>::infinity();   // same pixel, counted once
  v[1][3 * w + 0] = -std::numeric_limits<float>::infinity();  // pixel (0, 3)
  v[2][3 * w + 5] = std::numeric_limits<float>::quiet_NaN();  // pixel (5, 3)
  write_float_exr(path("nan.exr"), w, h, {"R", "G", "B"}, v);
  const std::string what = expect_input_error(path("nan.exr"));
  EXPECT_NE(what.find("3 of 24 pixels are NaN or infinite"), std::string::npos) << what;
  EXPECT_NE(what.find("x = 3, y = 2"), std::string::npos) << what;
}

// ---- Writers: atomicity and bad images ----

TEST_F(ImageIoTest, WritersAreAtomic) {
  const Image image = smooth_image(8, 8);
  const std::string target = path("target.exr");
  prt::write_exr(target, image);
  const std::string before = read_bytes(target);
  // Overwriting works and leaves no temporary behind.
  prt::write_exr(target, smooth_image(9, 9), ExrCompression::PIZ);
  EXPECT_EQ(prt::load_image(target).width, 9);
  prt::write_exr(target, image);
  EXPECT_EQ(read_bytes(target), before);
  EXPECT_EQ(files(), std::vector<std::string>{"target.exr"});

  // A failing write (an image the writer refuses) leaves the old file as it was.
  Image bad = image;
  bad.rgb[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(prt::write_exr(target, bad), prt::InputError);
  EXPECT_THROW(prt::write_hdr(target, bad), prt::InputError);
  EXPECT_EQ(read_bytes(target), before);

  // A target that cannot be created: a missing directory, and a directory in the way of rename.
  EXPECT_THROW(prt::write_exr(path("no_such_dir/x.exr"), image), prt::InputError);
  EXPECT_THROW(prt::write_hdr(path("no_such_dir/x.hdr"), image), prt::InputError);
  fs::create_directory(dir_ / "in_the_way");
  EXPECT_THROW(prt::write_exr(path("in_the_way"), image), prt::InputError);
  EXPECT_THROW(prt::write_hdr(path("in_the_way"), image), prt::InputError);

  auto names = files();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"in_the_way", "target.exr"}));
}

TEST_F(ImageIoTest, WritersRejectEmptyAndInconsistentImages) {
  Image empty;
  EXPECT_THROW(prt::write_exr(path("empty.exr"), empty), prt::InputError);
  EXPECT_THROW(prt::write_hdr(path("empty.hdr"), empty), prt::InputError);
  Image inconsistent = smooth_image(4, 4);
  inconsistent.rgb.pop_back();
  EXPECT_THROW(prt::write_exr(path("bad.exr"), inconsistent), prt::InputError);
  EXPECT_THROW(prt::write_hdr(path("bad.hdr"), inconsistent), prt::InputError);
  EXPECT_TRUE(files().empty());
}

TEST(ExrCompressionNames, RoundTripAndBadName) {
  for (ExrCompression c : kLossless)
    EXPECT_EQ(prt::parse_exr_compression(prt::to_string(c), "--compression"), c);
  for (ExrCompression c : kLossy)
    EXPECT_EQ(prt::parse_exr_compression(prt::to_string(c), "--compression"), c);
  EXPECT_EQ(prt::parse_exr_compression("DWAB", "--compression"), ExrCompression::DWAB);
  try {
    prt::parse_exr_compression("zstd", "--compression");
    ADD_FAILURE() << "zstd accepted";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), "--compression");
    EXPECT_NE(std::string(e.what()).find("dwab"), std::string::npos) << e.what();
  }
}

}  // namespace
