// Reading and writing HDR images: OpenEXR (through the OpenEXR 3.1 library) and Radiance RGBE
// .hdr (through stb_image / stb_image_write).
//
// Errors: every problem with a file (missing, unreadable, empty, truncated, corrupted,
// unsupported, non-finite pixels, cannot be written) is a prt::InputError whose subject is the
// path, so the command line prints "<path>: <problem>".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/core/image.h"

namespace prt {

// Loads an OpenEXR or Radiance .hdr file into linear RGB floats, row 0 at the top.
// The format is recognised by its first bytes (OpenEXR magic 76 2f 31 01; Radiance "#?RADIANCE"
// or "#?RGBE"), never by the extension.
//  - OpenEXR: scanline or tiled (level 0), part 0 of a multi-part file, every compression of
//    OpenEXR 3.1 (none, RLE, ZIPS, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB), channels of type
//    half, float or uint read at full precision. Channels R, G, B (A and others ignored), or Y
//    alone (grey: R = G = B = Y), or luminance/chroma Y, RY, BY (converted by OpenEXR, half
//    precision). The image is the data window; the display window is ignored.
//  - Radiance: "FORMAT=32-bit_rle_rgbe", orientation "-Y <height> +X <width>", flat or RLE
//    scanlines. The data are validated before decoding, so a truncated file is an error rather
//    than silently zero-filled (stb_image alone would fill, or for RLE data loop forever).
// Throws InputError(path, problem) for a missing or unreadable file, an empty file, an unknown
// format, a truncated or corrupted file, unsupported content (deep data, no RGB or Y channels,
// other Radiance formats or orientations), an image of more than 2^28 pixels, and for pixels that
// are NaN or infinite (the message gives how many and where the first one is). Corruption is
// found where the format allows: structure, sizes and offsets always, and the payload of zlib-
// compressed OpenEXR (ZIP, ZIPS) through zlib's checks; OpenEXR has no checksums, so flipped bytes
// inside uncompressed, RLE, PIZ, PXR24, B44 or DWA data decode to wrong pixels undetected (unless
// they become NaN or infinite). Negative pixel values are kept (lossy compressors produce small
// ones; callers decide).
Image load_image(const std::string& path);

// A colour texture (an asset's base-colour map, host/io/vertex_albedo.h), recognised by its first
// bytes: PNG (8 or 16 bits a channel) and JPEG through stb_image, OpenEXR as load_image reads
// it. Grey and grey-alpha images give R = G = B; alpha is ignored. `srgb` says how the values
// are encoded: true for PNG and JPEG (the sRGB transfer function, their convention; the values
// are the stored ones scaled to [0, 1], not yet decoded), false for OpenEXR (linear, as stored).
// Throws InputError(path, problem) for a missing, unreadable, empty, truncated or corrupted
// file, an unsupported format (the message names the formats read), more than 2^28 pixels, and
// NaN or infinite pixels.
struct ColourTexture {
  Image image;
  bool srgb = false;
};
ColourTexture load_colour_texture(const std::string& path);

// OpenEXR compression methods (OpenEXR 3.1). Lossless on half data: None, RLE, ZIPS, ZIP, PIZ,
// PXR24 (PXR24 rounds only 32-bit float channels). Lossy: B44, B44A, DWAA, DWAB.
enum class ExrCompression { None, RLE, ZIPS, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB };

// Lower-case name ("none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab").
const char* to_string(ExrCompression compression);
// Inverse of to_string, case-insensitive. Throws InputError(option, ...) listing the names; option
// is the command-line option being parsed (for the message), e.g. "--compression".
ExrCompression parse_exr_compression(const std::string& name, const std::string& option);

// Writes `image` as an OpenEXR file with half-float R, G, B channels (a scanline image, data
// window = display window = the image). Values beyond the half range (|v| > 65504) are clamped
// to +-65504, so that the file holds no infinities; values below the smallest half subnormal (2^-24 = 6e-8) round to 0 or to it.
// Writers are atomic: the file is encoded in memory, written to a temporary file in the same
// directory and renamed over `path`; on any failure no partial file and no temporary remains,
// and an existing file at `path` is left untouched.
// Throws InputError(path, ...) for an image that is empty, inconsistent (rgb.size() !=
// 3 * width * height) or holds NaN or infinite values, and when the file cannot be written.
void write_exr(const std::string& path, const Image& image,
               ExrCompression compression = ExrCompression::ZIP);

// Writes `image` as a Radiance RGBE .hdr file (stb_image_write: RLE scanlines for widths 8 to
// 32767, flat otherwise). RGBE keeps 8 mantissa bits shared by the three channels: each channel
// is within max(R, G, B) / 128 of its value (truncation). RGBE has no sign: negative values are
// written as 0. Atomic, and the same errors, as write_exr.
void write_hdr(const std::string& path, const Image& image);

// Writes 8-bit RGB pixels (row-major, row 0 at the top, 3 bytes a pixel, width x height of
// them) as a PNG file (stb_image_write), atomically: the project's one PNG writer.
// InputError(path, ...) for an empty or oversized image (3 width and width x height must fit
// an int), a pixel count that is not 3 x width x height, or a failed encode or write.
void write_png_rgb8(const std::string& path, int width, int height,
                    const std::vector<std::uint8_t>& rgb);

}  // namespace prt
