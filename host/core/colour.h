// Colour encodings of asset albedo (docs/bake.md, "Per-vertex albedo"): the sRGB transfer
// function that 8-bit colours are stored with, decoded to the linear reflectance the bake and
// the renderer multiply by. Pure math.
#pragma once

namespace prt {

// The sRGB electro-optical transfer function (IEC 61966-2-1): an encoded value e in [0, 1] to
// linear, e / 12.92 for e <= 0.04045, else ((e + 0.055) / 1.055)^2.4. 0.5 -> 0.21404.
// Values outside [0, 1] are the caller's to refuse; this maps them by the same formula.
double srgb_to_linear(double encoded);

// Its inverse: linear 12.92 x for x <= 0.0031308, else 1.055 x^(1/2.4) - 0.055.
double linear_to_srgb(double linear);

}  // namespace prt
