// Display encoding of linear radiance: exposure, then sRGB (IEC 61966-2-1), then 8 bits. The
// GPU applies the same formulas in render/gl/display.h's present pass; this CPU version is the
// reference the tests compare against and what PNG output goes through when read back as floats.
//
//   display(x) = srgb_encode(clamp(x * 2^exposure_ev, 0, 1))
//   srgb_encode(u) = 12.92 u                      for u <= 0.0031308
//                    1.055 u^(1/2.4) - 0.055      otherwise
//   8 bits: round(255 display(x)) (round half up).
// NaN input maps to 0.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace prt::render {

float srgb_encode(float linear);   // u in [0, 1] -> [0, 1]; values outside are clamped first
float srgb_decode(float encoded);  // the inverse, [0, 1] -> [0, 1]

// rgb: width x height x 3 linear floats; returns the same layout as bytes.
std::vector<std::uint8_t> to_srgb8(const std::vector<float>& rgb, float exposure_ev);

// The tone curve applied before the sRGB encoding: None clamps at 1 (the renderer's own present
// pass), Filmic compresses highlights with the fit of the ACES reference rendering transform by
// Narkowicz (2015, "ACES Filmic Tone Mapping Curve"),
//   filmic(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14),  clamped to [0, 1],
// which rises with slope 0.21 at 0, gives 0.80 at x = 1 and reaches 1 at x = 7.24: a bright sky
// keeps its gradation up to 7x the white point instead of clipping at 1.
enum class ToneCurve { None, Filmic };
ToneCurve parse_tone_curve(const std::string& name);  // "none", "filmic"; InputError::value("tonemap")
float filmic(float linear);
// As to_srgb8, with the curve applied after the exposure.
std::vector<std::uint8_t> to_srgb8(const std::vector<float>& rgb, float exposure_ev,
                                   ToneCurve curve);

// An 8-bit RGB image, row 0 at the top (PNG order).
struct Rgb8Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // 3 * width * height
};

// Flips rows (GL readback is bottom to top): returns a copy with row order reversed.
Rgb8Image flip_rows(const Rgb8Image& image);

// Writes a PNG (stb_image_write), atomically (host/io/atomic_file.h). InputError(path, ...) when
// the image is empty or inconsistent, or the file cannot be written; no partial file is left.
void write_png(const std::string& path, const Rgb8Image& image);

// Reads a PNG written by write_png (or any 8-bit RGB/RGBA PNG; alpha dropped), for tests and
// tools. InputError(path, ...) when it cannot be read or decoded.
Rgb8Image read_png(const std::string& path);

}  // namespace prt::render
