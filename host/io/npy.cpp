#include "host/io/npy.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include "host/io/atomic_file.h"
#include "host/core/error.h"

namespace prt::npy {

// The data are written and read as the host's bytes; '<f4' and '<u4' are little-endian.
static_assert(std::endian::native == std::endian::little,
              "npy.cpp stores host floats as '<f4': a big-endian host needs byte swaps here");

namespace {

// "\x93NUMPY" (numpy.lib.format.MAGIC_PREFIX).
constexpr unsigned char kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
constexpr unsigned char kMajor = 1, kMinor = 0;
// Format 1.0 stores HEADER_LEN as uint16.
constexpr std::size_t kMaxHeaderLen = std::numeric_limits<std::uint16_t>::max();

std::string errno_text(int err) { return std::strerror(err); }

bool supported_dtype(const std::string& dtype) { return item_bytes(dtype) != 0; }

// Python's repr of a shape tuple: "()", "(3,)", "(2, 3)".
std::string shape_repr(const std::vector<std::size_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

// Product of the shape times the item size; false when it overflows size_t.
bool byte_size(const std::string& dtype, const std::vector<std::size_t>& shape,
               std::size_t& bytes) {
  std::size_t n = item_bytes(dtype);
  for (std::size_t extent : shape) {
    if (extent != 0 && n > std::numeric_limits<std::size_t>::max() / extent) return false;
    n *= extent;
  }
  bytes = n;
  return true;
}


// A recursive-descent parser for the header dict, a Python literal of the restricted form
// NumPy writes: {'descr': <str>, 'fortran_order': <bool>, 'shape': <tuple of ints>}.
class DictParser {
 public:
  DictParser(const std::string& subject, const std::string& text)
      : subject_(subject), text_(text) {}

  Header parse() {
    Header h;
    bool have_descr = false, have_order = false, have_shape = false, fortran = false;
    skip_space();
    expect('{', "the header dict to start with '{'");
    skip_space();
    while (!peek('}')) {
      const std::string key = string_literal("a key");
      skip_space();
      expect(':', "':' after key '" + key + "'");
      skip_space();
      if (key == "descr") {
        if (have_descr) fail("duplicate key 'descr'");
        h.dtype = string_literal("the 'descr' value");
        have_descr = true;
      } else if (key == "fortran_order") {
        if (have_order) fail("duplicate key 'fortran_order'");
        fortran = boolean_literal();
        have_order = true;
      } else if (key == "shape") {
        if (have_shape) fail("duplicate key 'shape'");
        h.shape = tuple_literal();
        have_shape = true;
      } else {
        fail("unexpected key '" + key + "' (only descr, fortran_order, shape)");
      }
      skip_space();
      if (!peek('}')) {
        expect(',', "',' or '}' after a value");
        skip_space();
      }
    }
    ++pos_;  // '}'
    // What follows the dict is padding: spaces and the terminating newline.
    for (; pos_ < text_.size(); ++pos_)
      if (text_[pos_] != ' ' && text_[pos_] != '\n' && text_[pos_] != '\t' && text_[pos_] != '\r')
        fail("unexpected characters after the header dict");
    if (!have_descr || !have_order || !have_shape)
      fail(std::string("missing key ") + (!have_descr   ? "'descr'"
                                          : !have_order ? "'fortran_order'"
                                                        : "'shape'"));
    if (fortran)
      throw InputError(subject_, "unsupported .npy layout: Fortran order (only C order)");
    if (!supported_dtype(h.dtype))
      throw InputError(subject_, "unsupported .npy dtype '" + h.dtype + "' (only '" + kFloat32 +
                                     "', '" + kUint32 + "', '" + kFloat64 + "', '" + kInt64 +
                                     "' and '" + kUint8 + "')");
    return h;
  }

 private:
  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(subject_, "malformed .npy header: " + problem + " (at character " +
                                   std::to_string(pos_) + " of '" + printable() + "')");
  }
  std::string printable() const {
    std::string s;
    for (char c : text_) s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
    while (!s.empty() && (s.back() == ' ' || s.back() == '?')) s.pop_back();
    return s;
  }
  bool peek(char c) const { return pos_ < text_.size() && text_[pos_] == c; }
  void expect(char c, const std::string& what) {
    if (!peek(c)) fail("expected " + what);
    ++pos_;
  }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t')) ++pos_;
  }
  std::string string_literal(const std::string& what) {
    if (!peek('\'') && !peek('"')) fail("expected " + what + " (a quoted string)");
    const char quote = text_[pos_++];
    const std::size_t end = text_.find(quote, pos_);
    if (end == std::string::npos) fail("unterminated string");
    std::string s = text_.substr(pos_, end - pos_);
    if (s.find('\\') != std::string::npos) fail("escape sequences are not supported");
    pos_ = end + 1;
    return s;
  }
  bool boolean_literal() {
    if (text_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (text_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    fail("expected True or False for 'fortran_order'");
  }
  std::size_t integer() {
    if (pos_ >= text_.size() || !std::isdigit(static_cast<unsigned char>(text_[pos_])))
      fail("expected a non-negative integer in 'shape'");
    std::size_t v = 0;
    for (; pos_ < text_.size() && std::isdigit(static_cast<unsigned char>(text_[pos_])); ++pos_) {
      const auto digit = static_cast<std::size_t>(text_[pos_] - '0');
      if (v > (std::numeric_limits<std::size_t>::max() - digit) / 10)
        fail("shape extent overflows size_t");
      v = v * 10 + digit;
    }
    return v;
  }
  // "()", "(n,)", "(n, m)", "(n, m,)"; "(n)" is an integer in Python, not a tuple.
  std::vector<std::size_t> tuple_literal() {
    std::vector<std::size_t> shape;
    expect('(', "a tuple for 'shape'");
    skip_space();
    bool trailing_comma = false;
    while (!peek(')')) {
      shape.push_back(integer());
      skip_space();
      trailing_comma = false;
      if (peek(',')) {
        ++pos_;
        trailing_comma = true;
        skip_space();
      } else if (!peek(')')) {
        fail("expected ',' or ')' in 'shape'");
      }
    }
    if (shape.size() == 1 && !trailing_comma) fail("'shape' (n) is not a tuple; write (n,)");
    ++pos_;  // ')'
    return shape;
  }

  const std::string& subject_;
  const std::string& text_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string format_header(const std::string& dtype, const std::vector<std::size_t>& shape) {
  if (!supported_dtype(dtype)) throw InternalError("npy: unsupported dtype '" + dtype + "'");
  std::string dict =
      "{'descr': '" + dtype + "', 'fortran_order': False, 'shape': " + shape_repr(shape) + ", }";
  // Spaces, then '\n', so that the whole block is a multiple of kHeaderAlign.
  const std::size_t unpadded = kPreambleBytes + dict.size() + 1;
  dict.append((kHeaderAlign - unpadded % kHeaderAlign) % kHeaderAlign, ' ');
  dict += '\n';
  PRT_CHECK(dict.size() <= kMaxHeaderLen);
  std::string block(reinterpret_cast<const char*>(kMagic), sizeof kMagic);
  block += static_cast<char>(kMajor);
  block += static_cast<char>(kMinor);
  block += static_cast<char>(dict.size() & 0xff);
  block += static_cast<char>(dict.size() >> 8);
  block += dict;
  PRT_CHECK(block.size() % kHeaderAlign == 0);
  return block;
}

Header parse_header(const std::string& subject, const unsigned char* bytes, std::size_t size) {
  const std::size_t magic_seen = std::min(size, sizeof kMagic);
  if (std::memcmp(bytes, kMagic, magic_seen) != 0)
    throw InputError(subject, "not a NumPy .npy file (wrong magic)");
  if (size < kPreambleBytes)
    throw InputError(subject, "truncated .npy file: " + std::to_string(size) +
                                  " bytes, shorter than the " + std::to_string(kPreambleBytes) +
                                  "-byte preamble");
  if (bytes[6] != kMajor || bytes[7] != kMinor)
    throw InputError(subject, "unsupported .npy format version " + std::to_string(bytes[6]) + "." +
                                  std::to_string(bytes[7]) + " (only 1.0)");
  const std::size_t header_len = std::size_t{bytes[8]} | (std::size_t{bytes[9]} << 8);
  if (size < kPreambleBytes + header_len)
    throw InputError(subject, "truncated .npy header: expected " +
                                  std::to_string(kPreambleBytes + header_len) +
                                  " bytes of header, file has " + std::to_string(size));
  const std::string text(reinterpret_cast<const char*>(bytes) + kPreambleBytes, header_len);
  if (text.empty() || text.back() != '\n')
    throw InputError(subject, "malformed .npy header: it does not end with a newline");
  Header h = DictParser(subject, text).parse();
  std::size_t data_bytes = 0;
  if (!byte_size(h.dtype, h.shape, data_bytes))
    throw InputError(subject,
                     "corrupted .npy header: shape " + shape_repr(h.shape) + " is too large");
  h.data_offset = kPreambleBytes + header_len;
  return h;
}

std::size_t item_bytes(const std::string& dtype) {
  if (dtype == kFloat32 || dtype == kUint32) return 4;
  if (dtype == kFloat64 || dtype == kInt64) return 8;
  if (dtype == kUint8) return 1;
  return 0;
}

void write(const std::string& path, const std::string& dtype, const void* data,
           const std::vector<std::size_t>& shape) {
  const std::string bytes = encode(dtype, data, shape);
  write_file_atomically(path, bytes.data(), bytes.size());
}

std::string encode(const std::string& dtype, const void* data,
                   const std::vector<std::size_t>& shape) {
  if (!supported_dtype(dtype)) throw InternalError("npy: unsupported dtype '" + dtype + "'");
  std::size_t bytes = 0;
  if (!byte_size(dtype, shape, bytes))
    throw InternalError("npy: shape " + shape_repr(shape) + " overflows size_t bytes");
  PRT_CHECK(bytes == 0 || data != nullptr);
  std::string out = format_header(dtype, shape);
  out.append(static_cast<const char*>(data), bytes);
  return out;
}

void write_f64(const std::string& path, const double* data, const std::vector<std::size_t>& shape) {
  write(path, kFloat64, data, shape);
}

void write_i64(const std::string& path, const std::int64_t* data,
               const std::vector<std::size_t>& shape) {
  write(path, kInt64, data, shape);
}

void write_f32(const std::string& path, const float* data, const std::vector<std::size_t>& shape) {
  write(path, kFloat32, data, shape);
}

void write_u32(const std::string& path, const std::uint32_t* data,
               const std::vector<std::size_t>& shape) {
  write(path, kUint32, data, shape);
}

std::size_t Array::elements() const {
  std::size_t n = 1;
  for (std::size_t extent : shape) n *= extent;
  return n;
}

namespace {

// The data of `a` as values of T, after checking that its dtype is `dtype` (`who` names the
// accessor in the InternalError otherwise).
template <class T>
std::vector<T> values_of(const Array& a, const char* dtype, const char* who) {
  if (a.dtype != dtype) throw InternalError(std::string("npy::Array::") + who + " on dtype '" +
                                            a.dtype + "'");
  PRT_CHECK(a.bytes.size() == a.elements() * sizeof(T));
  std::vector<T> v(a.elements());
  if (!v.empty()) std::memcpy(v.data(), a.bytes.data(), a.bytes.size());
  return v;
}

}  // namespace

std::vector<float> Array::f32() const { return values_of<float>(*this, kFloat32, "f32"); }
std::vector<std::uint32_t> Array::u32() const {
  return values_of<std::uint32_t>(*this, kUint32, "u32");
}
std::vector<double> Array::f64() const { return values_of<double>(*this, kFloat64, "f64"); }
std::vector<std::int64_t> Array::i64() const {
  return values_of<std::int64_t>(*this, kInt64, "i64");
}

Array read(const std::string& path) {
  ReadOnlyFd fd(path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) throw InputError(path, "cannot stat: " + errno_text(errno));
  if (!S_ISREG(st.st_mode)) throw InputError(path, "not a regular file");
  const auto file_size = static_cast<std::size_t>(st.st_size);

  std::vector<unsigned char> head(std::min(file_size, kPreambleBytes + kMaxHeaderLen));
  head.resize(fd.read_at(head.data(), head.size(), 0));
  if (head.empty()) throw InputError(path, "empty file (0 bytes), not a NumPy .npy file");
  const Header h = parse_header(path, head.data(), head.size());

  Array a;
  a.dtype = h.dtype;
  a.shape = h.shape;
  const std::size_t expected = a.elements() * item_bytes(a.dtype);  // parse_header checked it
  const std::size_t actual = file_size - h.data_offset;
  if (actual != expected)
    throw InputError(path, std::string(actual < expected ? "truncated" : "oversized") +
                               " .npy data: shape " + shape_repr(a.shape) + " of '" + a.dtype +
                               "' needs " + std::to_string(expected) + " bytes after the " +
                               std::to_string(h.data_offset) + "-byte header, the file has " +
                               std::to_string(actual));
  a.bytes.resize(expected);
  if (fd.read_at(a.bytes.data(), expected, h.data_offset) != expected)
    throw InputError(path, "truncated .npy data: the file shrank while it was read");
  return a;
}

}  // namespace prt::npy

namespace prt {

std::vector<NpyExport> write_npy_set(
    const std::string& dir,
    const std::function<std::vector<NpyExport>(const std::string&)>& write) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir, "cannot create directory: " + ec.message());
  // Staging directories of exports that died part way (SIGKILL, a crash) go first.
  const std::string stem = ".prt-export.tmp.";
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, stem.size(), stem) != 0) continue;
    char* rest = nullptr;
    const long pid = std::strtol(name.c_str() + stem.size(), &rest, 10);
    std::error_code ignored;
    if (rest && *rest == 0 && process_gone(pid)) fs::remove_all(it->path(), ignored);
  }
  ec.clear();
  const fs::path staging = fs::path(dir) / (stem + std::to_string(::getpid()));
  fs::remove_all(staging, ec);
  if (!fs::create_directory(staging, ec) || ec)
    throw InputError(dir, "cannot create a staging directory in it: " + ec.message());
  const auto final_path = [&](const std::string& p) {
    return (fs::path(dir) / fs::path(p).filename()).string();
  };
  try {
    std::vector<NpyExport> written = write(staging.string());
    for (NpyExport& e : written) {
      const std::string to = final_path(e.path);
      fs::rename(e.path, to, ec);
      if (ec) throw InputError(to, "cannot move into place: " + ec.message());
      e.path = to;
    }
    fs::remove(staging, ec);
    return written;
  } catch (const InputError& e) {
    fs::remove_all(staging, ec);
    const std::string subject = e.subject();
    if (fs::path(subject).parent_path() == staging)
      throw InputError(final_path(subject), e.problem());
    throw;
  } catch (...) {
    fs::remove_all(staging, ec);
    throw;
  }
}

}  // namespace prt
