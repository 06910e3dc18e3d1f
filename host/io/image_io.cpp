#include "host/io/image_io.h"

#include "host/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfIO.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <ImfStdIO.h>
#include <Iex.h>
#include <half.h>
#include <stb_image.h>
#include <stb_image_write.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>
#include <vector>

#include "host/core/error.h"

namespace prt {
namespace {

// Largest image accepted, in pixels: 2^28 is a 23170^2 image, or a 16K x 16K latitude-longitude
// map (3 GiB of floats), larger than any environment map this tool needs. It stops a corrupted
// header from requesting an absurd allocation.
constexpr std::int64_t kMaxPixels = std::int64_t{1} << 28;

// Largest finite half (IEEE 754 binary16), 65504: write_exr clamps to it.
constexpr float kHalfMax = 65504.0f;

// Largest value RGBE can hold: mantissa byte 255 with exponent byte 255, 255/256 * 2^127 (the
// stb_image decoder computes byte * 2^(exponent - 136)). Larger values would wrap the exponent.
constexpr float kRgbeMax = 255.0f * 0x1p-8f * 0x1p127f;

std::string errno_text(int err) { return std::strerror(err); }

// ---- Whole-file reading --------------------------------------------------------------------

std::vector<char> read_file(const std::string& path) {
  // Non-blocking, so that a FIFO is refused below instead of blocking the open.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw InputError(path, "cannot open: " + errno_text(errno));
  struct FdCloser {
    int fd;
    ~FdCloser() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw InputError(path, "cannot stat: " + errno_text(errno));
  if (S_ISDIR(st.st_mode)) throw InputError(path, "is a directory, not an image file");
  // A FIFO would block and a device (/dev/zero) never ends.
  if (!S_ISREG(st.st_mode))
    throw InputError(path, "is not a regular file (a FIFO, device or socket), not an image file");
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  std::vector<char> data;
  data.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(path, "cannot read: " + errno_text(errno));
    }
    if (n == 0) break;
    data.insert(data.end(), buffer, buffer + n);
  }
  return data;
}

std::string first_bytes_hex(const std::vector<char>& data) {
  std::string out;
  char byte[4];
  for (std::size_t i = 0; i < std::min<std::size_t>(data.size(), 8); ++i) {
    std::snprintf(byte, sizeof byte, i ? " %02x" : "%02x", static_cast<unsigned char>(data[i]));
    out += byte;
  }
  return out;
}

bool starts_with(const std::vector<char>& data, const char* prefix) {
  const std::size_t n = std::strlen(prefix);
  return data.size() >= n && std::memcmp(data.data(), prefix, n) == 0;
}

// Rejects NaN and infinite pixels: they would poison every SH projection of the map.
void check_finite(const std::string& path, const Image& image) {
  std::size_t bad = 0;
  std::size_t first = 0;
  const std::size_t pixels = static_cast<std::size_t>(image.width) * image.height;
  for (std::size_t p = 0; p < pixels; ++p) {
    const float* v = &image.rgb[3 * p];
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      if (bad == 0) first = p;
      ++bad;
    }
  }
  if (bad > 0) {
    std::ostringstream problem;
    problem << bad << " of " << pixels
            << " pixels are NaN or infinite (the first at x = " << first % image.width
            << ", y = " << first / image.width << ")";
    throw InputError(path, problem.str());
  }
}

void check_size(const std::string& path, std::int64_t width, std::int64_t height) {
  if (width <= 0 || height <= 0)
    throw InputError(
        path, "invalid image size " + std::to_string(width) + " x " + std::to_string(height));
  if (width > kMaxPixels || height > kMaxPixels || width * height > kMaxPixels)  // no overflow
    throw InputError(path, "image of " + std::to_string(width) + " x " + std::to_string(height) +
                               " pixels is larger than the supported 2^28 pixels");
}

// ---- OpenEXR -------------------------------------------------------------------------------

// An Imf::IStream over bytes already in memory: the file is read once (it was needed for the
// format check anyway), and a read past the end is OpenEXR's usual "unexpected end of file".
class MemoryIStream : public Imf::IStream {
 public:
  MemoryIStream(const std::string& name, std::vector<char>& data)
      : Imf::IStream(name.c_str()), data_(data) {}
  bool isMemoryMapped() const override { return true; }
  bool read(char c[], int n) override {
    std::memcpy(c, take(n), static_cast<std::size_t>(n));
    return pos_ < data_.size();
  }
  char* readMemoryMapped(int n) override { return take(n); }
  std::uint64_t tellg() override { return pos_; }
  void seekg(std::uint64_t pos) override { pos_ = pos; }

 private:
  char* take(int n) {
    if (n < 0 || pos_ > data_.size() || static_cast<std::uint64_t>(n) > data_.size() - pos_)
      throw Iex::InputExc("Unexpected end of file.");
    char* p = data_.data() + pos_;
    pos_ += static_cast<std::uint64_t>(n);
    return p;
  }
  std::vector<char>& data_;
  std::uint64_t pos_ = 0;
};

std::string channel_names(const Imf::ChannelList& channels) {
  std::string names;
  for (auto it = channels.begin(); it != channels.end(); ++it)
    names += (names.empty() ? "" : ", ") + std::string(it.name());
  return names.empty() ? "none" : names;
}

// Most uncompressed bytes a file may claim per byte it holds. Deflate (ZIP, ZIPS) expands at
// most about 1032:1, RLE 64:1; the other codecs less. A header claiming more than this (plus
// kExrSmallImageBytes) describes data the file cannot contain: a corrupted or truncated header.
constexpr std::int64_t kExrMaxExpansion = 2048;
// Images up to this many uncompressed bytes are allowed whatever the file's size (16 MiB).
constexpr std::int64_t kExrSmallImageBytes = std::int64_t{1} << 24;

// Refuses a header whose pixels, at the sizes its channels declare, could not be encoded in
// `file_bytes` by any OpenEXR codec, before anything that size is allocated.
void check_exr_payload(const std::string& path, const Imf::Header& header, std::int64_t width,
                       std::int64_t height, std::size_t file_bytes) {
  std::int64_t pixel_bytes = 0;
  for (auto c = header.channels().begin(); c != header.channels().end(); ++c)
    pixel_bytes += c.channel().type == Imf::HALF ? 2 : 4;
  pixel_bytes = std::max<std::int64_t>(pixel_bytes, 2);
  const std::int64_t claimed = width * height * pixel_bytes;  // <= 2^28 * 4 * channels
  const std::int64_t limit =
      kExrSmallImageBytes + kExrMaxExpansion * static_cast<std::int64_t>(file_bytes);
  if (claimed > limit)
    throw InputError(path, "header claims " + std::to_string(width) + " x " +
                               std::to_string(height) + " pixels (" + std::to_string(claimed) +
                               " bytes uncompressed), more than a file of " +
                               std::to_string(file_bytes) +
                               " bytes can hold: the file is truncated or corrupted");
}

Image load_exr(const std::string& path, std::vector<char>& data) {
  MemoryIStream stream(path, data);
  Imf::InputFile file(stream);
  const Imf::Header& header = file.header();
  const Imath::Box2i window = header.dataWindow();
  const std::int64_t width = std::int64_t{window.max.x} - window.min.x + 1;
  const std::int64_t height = std::int64_t{window.max.y} - window.min.y + 1;
  check_size(path, width, height);
  check_exr_payload(path, header, width, height, data.size());

  Image image;
  image.width = static_cast<int>(width);
  image.height = static_cast<int>(height);
  image.rgb.assign(static_cast<std::size_t>(3 * width * height), 0.0f);

  const Imf::ChannelList& channels = header.channels();
  auto full_resolution = [&](const char* name) {
    const Imf::Channel* c = channels.findChannel(name);
    if (c && (c->xSampling != 1 || c->ySampling != 1))
      throw InputError(path, std::string("channel ") + name +
                                 " is subsampled; only luminance/"
                                 "chroma (Y, RY, BY) images may subsample");
    return c != nullptr;
  };
  const std::size_t pixel_stride = 3 * sizeof(float);
  const std::size_t row_stride = pixel_stride * static_cast<std::size_t>(width);

  if (channels.findChannel("R") && channels.findChannel("G") && channels.findChannel("B")) {
    Imf::FrameBuffer frame;
    const char* names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c) {
      full_resolution(names[c]);
      frame.insert(names[c], Imf::Slice::Make(Imf::FLOAT, image.rgb.data() + c, window,
                                              pixel_stride, row_stride));
    }
    file.setFrameBuffer(frame);
    file.readPixels(window.min.y, window.max.y);
  } else if (channels.findChannel("Y") && channels.findChannel("RY") &&
             channels.findChannel("BY")) {
    // Luminance/chroma with subsampled chroma: OpenEXR's RGBA interface reconstructs RGB (these
    // files store half data, so reading through half loses nothing).
    stream.seekg(0);
    Imf::RgbaInputFile rgba(stream);
    std::vector<Imf::Rgba> pixels(static_cast<std::size_t>(width * height));
    rgba.setFrameBuffer(pixels.data() - window.min.x - std::int64_t{window.min.y} * width, 1,
                        static_cast<std::size_t>(width));
    rgba.readPixels(window.min.y, window.max.y);
    for (std::size_t p = 0; p < pixels.size(); ++p) {
      image.rgb[3 * p + 0] = pixels[p].r;
      image.rgb[3 * p + 1] = pixels[p].g;
      image.rgb[3 * p + 2] = pixels[p].b;
    }
  } else if (full_resolution("Y")) {
    // Grey: one luminance channel, copied to R, G and B.
    std::vector<float> grey(static_cast<std::size_t>(width * height));
    Imf::FrameBuffer frame;
    frame.insert("Y", Imf::Slice::Make(Imf::FLOAT, grey.data(), window, sizeof(float),
                                       sizeof(float) * static_cast<std::size_t>(width)));
    file.setFrameBuffer(frame);
    file.readPixels(window.min.y, window.max.y);
    for (std::size_t p = 0; p < grey.size(); ++p)
      image.rgb[3 * p + 0] = image.rgb[3 * p + 1] = image.rgb[3 * p + 2] = grey[p];
  } else {
    throw InputError(path, "OpenEXR file has no R, G, B or Y channels (channels: " +
                               channel_names(channels) + ")");
  }
  return image;
}

// ---- Radiance RGBE -------------------------------------------------------------------------

// Checks that the Radiance data are complete and well formed in exactly the way stb_image's
// decoder will walk them (stb_image.h, stbi__hdr_load), before it runs: stb_image reads zeros
// past the end of its buffer, so a truncated file decodes silently as black, and a truncated RLE
// scanline makes it loop forever (a zero run length never advances). Returns nothing; throws
// InputError(path, ...) describing the first problem.
void validate_radiance(const std::string& path, const std::vector<char>& data) {
  std::size_t pos = 0;
  auto line = [&](const char* what) {
    const auto begin = data.begin() + static_cast<std::ptrdiff_t>(pos);
    const auto end = std::find(begin, data.end(), '\n');
    if (end == data.end())
      throw InputError(path,
                       std::string("truncated Radiance header (") + what + " has no end of line)");
    pos = static_cast<std::size_t>(end - data.begin()) + 1;
    return std::string(begin, end);
  };
  const std::string magic = line("the first line");
  if (magic != "#?RADIANCE" && magic != "#?RGBE")
    throw InputError(path, "not a Radiance HDR file (first line '" + magic + "')");
  bool rgbe = false;
  std::string format;
  for (std::string l = line("a header line"); !l.empty(); l = line("a header line")) {
    if (l.rfind("FORMAT=", 0) == 0) format = l.substr(7);
    rgbe |= l == "FORMAT=32-bit_rle_rgbe";
  }
  if (!rgbe)
    throw InputError(path, "unsupported Radiance format '" + (format.empty() ? "none" : format) +
                               "' (only FORMAT=32-bit_rle_rgbe)");
  const std::string resolution = line("the resolution line");
  long height = 0, width = 0;
  char tail = 0;
  if (std::sscanf(resolution.c_str(), "-Y %ld +X %ld%c", &height, &width, &tail) != 2)
    throw InputError(path, "unsupported Radiance resolution line '" + resolution +
                               "' (only the standard orientation '-Y <height> +X <width>')");
  check_size(path, width, height);
  // stb_image's own limit (STBI_MAX_DIMENSIONS, 2^24 by default).
  if (width > (1 << 24) || height > (1 << 24))
    throw InputError(path, "Radiance image dimension above 2^24");

  const std::size_t w = static_cast<std::size_t>(width);
  const std::size_t h = static_cast<std::size_t>(height);
  const std::size_t data_start = pos;
  auto truncated = [&](std::size_t row) {
    throw InputError(path, "truncated Radiance file: pixel data end in scanline " +
                               std::to_string(row) + " of " + std::to_string(h) + " (" +
                               std::to_string(data.size()) + " bytes)");
  };
  auto byte = [&](std::size_t at) { return static_cast<unsigned char>(data[at]); };
  auto flat_image = [&] {
    // stb_image decodes the whole image flat from the first scanline: 4 bytes a pixel.
    if ((data.size() - data_start) / 4 < w * h) truncated((data.size() - data_start) / 4 / w);
  };
  // stb_image's rule (and Radiance's): RLE only for widths 8 to 32767.
  if (w < 8 || w >= 32768) return flat_image();
  for (std::size_t row = 0; row < h; ++row) {
    if (data.size() - pos < 4) truncated(row);
    if (byte(pos) != 2 || byte(pos + 1) != 2 || (byte(pos + 2) & 0x80)) {
      if (row == 0) return flat_image();
      throw InputError(path, "corrupted Radiance file: scanline " + std::to_string(row) +
                                 " is not run-length encoded although scanline 0 is");
    }
    const std::size_t length = (std::size_t{byte(pos + 2)} << 8) | byte(pos + 3);
    if (length != w)
      throw InputError(path, "corrupted Radiance file: scanline " + std::to_string(row) +
                                 " has length " + std::to_string(length) + ", not " +
                                 std::to_string(w));
    pos += 4;
    for (int component = 0; component < 4; ++component) {
      for (std::size_t x = 0; x < w;) {
        if (pos >= data.size()) truncated(row);
        const unsigned count = byte(pos++);
        if (count > 128) {  // a run: one value repeated count - 128 times
          if (count - 128 > w - x)
            throw InputError(path,
                             "corrupted Radiance RLE data (run past "
                             "the end of scanline " +
                                 std::to_string(row) + ")");
          if (pos >= data.size()) truncated(row);
          pos += 1;
          x += count - 128;
        } else {  // a dump: count literal values; a count of 0 would never advance
          if (count == 0 || count > w - x)
            throw InputError(path,
                             "corrupted Radiance RLE data in scanline " + std::to_string(row));
          if (data.size() - pos < count) truncated(row);
          pos += count;
          x += count;
        }
      }
    }
  }
}

Image load_radiance(const std::string& path, const std::vector<char>& data) {
  if (data.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw InputError(path, "Radiance file larger than 2 GiB");
  validate_radiance(path, data);
  int width = 0, height = 0, channels = 0;
  std::unique_ptr<float, void (*)(void*)> pixels(
      stbi_loadf_from_memory(reinterpret_cast<const stbi_uc*>(data.data()),
                             static_cast<int>(data.size()), &width, &height, &channels, 3),
      stbi_image_free);
  if (!pixels) {
    const char* reason = stbi_failure_reason();
    throw InputError(path, std::string("cannot decode Radiance file: ") +
                               (reason ? reason : "unknown stb_image error"));
  }
  Image image;
  image.width = width;
  image.height = height;
  image.rgb.assign(pixels.get(), pixels.get() + 3 * static_cast<std::size_t>(width) * height);
  return image;
}

// ---- Writing -------------------------------------------------------------------------------

void check_writable_image(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0)
    throw InputError(path, "cannot write an empty image (" + std::to_string(image.width) + " x " +
                               std::to_string(image.height) + ")");
  if (image.rgb.size() != 3 * static_cast<std::size_t>(image.width) * image.height)
    throw InputError(path, "inconsistent image: " + std::to_string(image.rgb.size()) +
                               " floats for " + std::to_string(image.width) + " x " +
                               std::to_string(image.height) + " RGB pixels");
  std::size_t bad = 0;
  for (float v : image.rgb) bad += !std::isfinite(v);
  if (bad > 0)
    throw InputError(
        path, "refusing to write an image with " + std::to_string(bad) + " NaN or infinite values");
}

Imf::Compression to_imf(ExrCompression compression) {
  switch (compression) {
    case ExrCompression::None: return Imf::NO_COMPRESSION;
    case ExrCompression::RLE: return Imf::RLE_COMPRESSION;
    case ExrCompression::ZIPS: return Imf::ZIPS_COMPRESSION;
    case ExrCompression::ZIP: return Imf::ZIP_COMPRESSION;
    case ExrCompression::PIZ: return Imf::PIZ_COMPRESSION;
    case ExrCompression::PXR24: return Imf::PXR24_COMPRESSION;
    case ExrCompression::B44: return Imf::B44_COMPRESSION;
    case ExrCompression::B44A: return Imf::B44A_COMPRESSION;
    case ExrCompression::DWAA: return Imf::DWAA_COMPRESSION;
    case ExrCompression::DWAB: return Imf::DWAB_COMPRESSION;
  }
  throw InternalError("unknown ExrCompression " + std::to_string(static_cast<int>(compression)));
}

constexpr ExrCompression kAllCompressions[] = {
    ExrCompression::None, ExrCompression::RLE,   ExrCompression::ZIPS, ExrCompression::ZIP,
    ExrCompression::PIZ,  ExrCompression::PXR24, ExrCompression::B44,  ExrCompression::B44A,
    ExrCompression::DWAA, ExrCompression::DWAB};

// stbi_write_hdr_to_func's sink: appends to a std::string.
void append_to_string(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<std::size_t>(size));
}

}  // namespace

Image load_image(const std::string& path) {
  std::vector<char> data = read_file(path);
  if (data.empty()) throw InputError(path, "empty file (0 bytes)");
  Image image;
  // OpenEXR magic number 20000630, little-endian (OpenEXR file layout specification).
  const unsigned char exr_magic[4] = {0x76, 0x2f, 0x31, 0x01};
  if (data.size() >= 4 && std::memcmp(data.data(), exr_magic, 4) == 0) {
    try {
      image = load_exr(path, data);
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      // Iex::BaseExc (every OpenEXR error) derives from std::exception.
      throw InputError(path, std::string("corrupted or truncated OpenEXR file: ") + e.what());
    }
  } else if (starts_with(data, "#?RADIANCE\n") || starts_with(data, "#?RGBE\n")) {
    image = load_radiance(path, data);
  } else {
    throw InputError(path, "not an OpenEXR or Radiance HDR file (" + std::to_string(data.size()) +
                               " bytes, starting " + first_bytes_hex(data) + ")");
  }
  check_finite(path, image);
  return image;
}

ColourTexture load_colour_texture(const std::string& path) {
  std::vector<char> data = read_file(path);
  if (data.empty()) throw InputError(path, "empty file (0 bytes)");
  const bool png = starts_with(data, "\x89PNG\r\n\x1a\n");
  const bool jpeg = data.size() >= 3 && static_cast<unsigned char>(data[0]) == 0xff &&
                    static_cast<unsigned char>(data[1]) == 0xd8 &&
                    static_cast<unsigned char>(data[2]) == 0xff;
  ColourTexture t;
  if (!png && !jpeg) {
    const unsigned char exr_magic[4] = {0x76, 0x2f, 0x31, 0x01};
    if (data.size() < 4 || std::memcmp(data.data(), exr_magic, 4) != 0)
      throw InputError(path, "not a PNG, JPEG or OpenEXR texture (" + std::to_string(data.size()) +
                                 " bytes, starting " + first_bytes_hex(data) + ")");
    t.image = load_image(path);
    return t;
  }
  const auto* bytes = reinterpret_cast<const stbi_uc*>(data.data());
  const int size = static_cast<int>(std::min<std::size_t>(data.size(), INT_MAX));
  int w = 0, h = 0, n = 0;
  if (!stbi_info_from_memory(bytes, size, &w, &h, &n)) {
    const char* reason = stbi_failure_reason();
    throw InputError(path, std::string("corrupted or unsupported ") + (png ? "PNG" : "JPEG") +
                               " file (" + (reason ? reason : "unknown stb_image error") + ")");
  }
  check_size(path, w, h);
  const bool wide = stbi_is_16_bit_from_memory(bytes, size) != 0;
  const double scale = wide ? 1.0 / 65535.0 : 1.0 / 255.0;
  void* raw = wide ? static_cast<void*>(stbi_load_16_from_memory(bytes, size, &w, &h, &n, 3))
                   : static_cast<void*>(stbi_load_from_memory(bytes, size, &w, &h, &n, 3));
  const std::unique_ptr<void, void (*)(void*)> pixels(raw, stbi_image_free);
  if (!pixels) {
    const char* reason = stbi_failure_reason();
    throw InputError(path, std::string("corrupted or truncated ") + (png ? "PNG" : "JPEG") +
                               " file (" + (reason ? reason : "unknown stb_image error") + ")");
  }
  t.srgb = true;
  t.image.width = w;
  t.image.height = h;
  const std::size_t values = 3 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  t.image.rgb.resize(values);
  for (std::size_t i = 0; i < values; ++i)
    t.image.rgb[i] = static_cast<float>(
        scale * (wide ? static_cast<const std::uint16_t*>(pixels.get())[i]
                      : static_cast<const stbi_uc*>(pixels.get())[i]));
  return t;
}

const char* to_string(ExrCompression compression) {
  switch (compression) {
    case ExrCompression::None: return "none";
    case ExrCompression::RLE: return "rle";
    case ExrCompression::ZIPS: return "zips";
    case ExrCompression::ZIP: return "zip";
    case ExrCompression::PIZ: return "piz";
    case ExrCompression::PXR24: return "pxr24";
    case ExrCompression::B44: return "b44";
    case ExrCompression::B44A: return "b44a";
    case ExrCompression::DWAA: return "dwaa";
    case ExrCompression::DWAB: return "dwab";
  }
  throw InternalError("unknown ExrCompression " + std::to_string(static_cast<int>(compression)));
}

ExrCompression parse_exr_compression(const std::string& name, const std::string& option) {
  std::string lower = name;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::string names;
  for (ExrCompression c : kAllCompressions) {
    if (lower == to_string(c)) return c;
    names += (names.empty() ? "" : ", ") + std::string(to_string(c));
  }
  throw InputError(option, "unknown OpenEXR compression '" + name + "' (one of " + names + ")");
}

void write_exr(const std::string& path, const Image& image, ExrCompression compression) {
  check_writable_image(path, image);
  const std::size_t pixels = static_cast<std::size_t>(image.width) * image.height;
  std::vector<Imath::half> halves(3 * pixels);
  for (std::size_t i = 0; i < halves.size(); ++i)
    halves[i] = Imath::half(std::clamp(image.rgb[i], -kHalfMax, kHalfMax));

  std::string bytes;
  try {
    Imf::Header header(image.width, image.height);
    header.compression() = to_imf(compression);
    const char* names[3] = {"R", "G", "B"};
    Imf::FrameBuffer frame;
    for (int c = 0; c < 3; ++c) {
      header.channels().insert(names[c], Imf::Channel(Imf::HALF));
      frame.insert(
          names[c],
          Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.data() + c), 3 * sizeof(Imath::half),
                     3 * sizeof(Imath::half) * static_cast<std::size_t>(image.width)));
    }
    Imf::StdOSStream stream;
    {
      // The file is complete (line offset table written) when OutputFile is destroyed.
      Imf::OutputFile file(stream, header);
      file.setFrameBuffer(frame);
      file.writePixels(image.height);
    }
    bytes = stream.str();
  } catch (const std::exception& e) {
    throw InputError(path, std::string("cannot encode OpenEXR: ") + e.what());
  }
  write_file_atomically(path, bytes.data(), bytes.size());
}

void write_hdr(const std::string& path, const Image& image) {
  check_writable_image(path, image);
  // RGBE has no sign and an exponent byte: clamp into [0, kRgbeMax] (stb_image_write would turn a
  // negative value into an undefined char conversion and wrap a too large exponent).
  std::vector<float> clamped(image.rgb.size());
  for (std::size_t i = 0; i < clamped.size(); ++i)
    clamped[i] = std::clamp(image.rgb[i], 0.0f, kRgbeMax);
  std::string bytes;
  if (!stbi_write_hdr_to_func(append_to_string, &bytes, image.width, image.height, 3,
                              clamped.data()))
    throw InputError(path, "cannot encode Radiance HDR (stb_image_write failed)");
  write_file_atomically(path, bytes.data(), bytes.size());
}

void write_png_rgb8(const std::string& path, int width, int height,
                    const std::vector<std::uint8_t>& rgb) {
  if (width <= 0 || height <= 0)
    throw InputError(path, "cannot write an empty image (" + std::to_string(width) + " x " +
                               std::to_string(height) + ")");
  // stb_image_write takes int strides: keep 3 W and W H within int.
  constexpr auto kMaxInt = static_cast<std::size_t>(std::numeric_limits<int>::max());
  const auto w = static_cast<std::size_t>(width), h = static_cast<std::size_t>(height);
  if (3 * w > kMaxInt || w * h > kMaxInt / 3)
    throw InputError(path, "image too large for PNG output");
  if (rgb.size() != 3 * w * h)
    throw InputError(path, "image data has " + std::to_string(rgb.size()) +
                               " bytes, expected 3 x " + std::to_string(width) + " x " +
                               std::to_string(height));
  std::string bytes;
  if (!stbi_write_png_to_func(append_to_string, &bytes, width, height, 3, rgb.data(), width * 3))
    throw InputError(path, "cannot encode PNG (stb_image_write failed)");
  write_file_atomically(path, bytes.data(), bytes.size());
}

}  // namespace prt
