// Display encoding and PNG input/output: see render/cpu/tonemap.h. PNG output goes through the
// one writer, host/io/image_io.h write_png_rgb8.
//
// stb_image is compiled once in the system's libstb (pkg-config stb), so this file includes
// only its declarations.
#include "render/cpu/tonemap.h"

#include <stb_image.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "host/io/image_io.h"
#include "host/core/error.h"

namespace prt::render {
namespace {

// IEC 61966-2-1 constants: the linear segment's end, its slope and the power segment.
constexpr float kLinearEnd = 0.0031308f;
constexpr float kLinearSlope = 12.92f;
constexpr float kEncodedLinearEnd = 0.04045f;  // 12.92 x 0.0031308, the standard's rounding
constexpr float kGamma = 2.4f;
constexpr float kScale = 1.055f, kOffset = 0.055f;

float clamp01(float x) { return std::isnan(x) ? 0.0f : std::clamp(x, 0.0f, 1.0f); }

}  // namespace

float srgb_encode(float linear) {
  const float u = clamp01(linear);
  if (u <= kLinearEnd) return kLinearSlope * u;
  return kScale * std::pow(u, 1.0f / kGamma) - kOffset;
}

float srgb_decode(float encoded) {
  const float e = clamp01(encoded);
  if (e <= kEncodedLinearEnd) return e / kLinearSlope;
  return std::pow((e + kOffset) / kScale, kGamma);
}

std::vector<std::uint8_t> to_srgb8(const std::vector<float>& rgb, float exposure_ev) {
  const float gain = std::exp2(exposure_ev);
  std::vector<std::uint8_t> out(rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i) {
    // NaN stays NaN through the product and clamp01 maps it to 0.
    const float display = srgb_encode(clamp01(rgb[i] * gain));
    out[i] = static_cast<std::uint8_t>(std::floor(255.0f * display + 0.5f));  // round half up
  }
  return out;
}

ToneCurve parse_tone_curve(const std::string& name) {
  if (name == "none") return ToneCurve::None;
  if (name == "filmic") return ToneCurve::Filmic;
  throw InputError::value("tonemap", "'" + name + "' is not one of none, filmic");
}

float filmic(float linear) {
  const float x = std::isnan(linear) ? 0.0f : std::max(linear, 0.0f);
  return clamp01(x * (2.51f * x + 0.03f) / (x * (2.43f * x + 0.59f) + 0.14f));
}

std::vector<std::uint8_t> to_srgb8(const std::vector<float>& rgb, float exposure_ev,
                                   ToneCurve curve) {
  if (curve == ToneCurve::None) return to_srgb8(rgb, exposure_ev);
  const float gain = std::exp2(exposure_ev);
  std::vector<std::uint8_t> out(rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i)
    out[i] = static_cast<std::uint8_t>(
        std::floor(255.0f * srgb_encode(filmic(rgb[i] * gain)) + 0.5f));
  return out;
}

Rgb8Image flip_rows(const Rgb8Image& image) {
  Rgb8Image out = image;
  const auto row = 3 * static_cast<std::size_t>(std::max(image.width, 0));
  const auto height = static_cast<std::size_t>(std::max(image.height, 0));
  if (row == 0 || image.rgb.size() != row * height) return out;
  for (std::size_t y = 0; y < height; ++y)
    std::copy_n(image.rgb.begin() + static_cast<std::ptrdiff_t>(y * row), row,
                out.rgb.begin() + static_cast<std::ptrdiff_t>((height - 1 - y) * row));
  return out;
}

void write_png(const std::string& path, const Rgb8Image& image) {
  write_png_rgb8(path, image.width, image.height, image.rgb);
}

Rgb8Image read_png(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  const std::vector<char> data((std::istreambuf_iterator<char>(in)),
                               std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, "cannot read");
  if (data.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw InputError(path, "PNG file larger than 2 GiB");
  // The 8-byte PNG signature (PNG specification, 5.2): stb_image would decode other formats too.
  constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (data.size() < sizeof kSignature || std::memcmp(data.data(), kSignature, sizeof kSignature))
    throw InputError(path, "not a PNG file (no PNG signature)");
  const auto* bytes = reinterpret_cast<const stbi_uc*>(data.data());
  const int size = static_cast<int>(data.size());
  int width = 0, height = 0, channels = 0;
  if (!stbi_info_from_memory(bytes, size, &width, &height, &channels))
    throw InputError(path, std::string("cannot decode PNG header: ") +
                               (stbi_failure_reason() ? stbi_failure_reason() : "unknown"));
  if (stbi_is_16_bit_from_memory(bytes, size))
    throw InputError(path, "16-bit PNG files are not supported (8-bit RGB or RGBA only)");
  std::unique_ptr<stbi_uc, void (*)(void*)> pixels(
      stbi_load_from_memory(bytes, size, &width, &height, &channels, 3), stbi_image_free);
  if (!pixels) {
    const char* reason = stbi_failure_reason();
    throw InputError(
        path, std::string("cannot decode PNG: ") + (reason ? reason : "unknown stb_image error"));
  }
  Rgb8Image image;
  image.width = width;
  image.height = height;
  image.rgb.assign(pixels.get(), pixels.get() + 3 * static_cast<std::size_t>(width) *
                                                    static_cast<std::size_t>(height));
  return image;
}

}  // namespace prt::render
