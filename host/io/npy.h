// NumPy .npy (format version 1.0) writer and reader for float32 and uint32 arrays.
//
// Format (numpy.lib.format, "A Simple File Format for NumPy Arrays", NEP 1):
//   bytes 0-5   magic "\x93NUMPY"
//   bytes 6-7   format version: major 1, minor 0
//   bytes 8-9   HEADER_LEN, little-endian uint16
//   HEADER_LEN  ASCII Python dict literal, e.g.
//               {'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }
//               padded with spaces and ended by '\n'
//   then        the array data, C order (last index fastest), little-endian.
// The writer pads the header so that the data start at a multiple of kHeaderAlign = 64 bytes, as
// current NumPy does (ARRAY_ALIGN = 64 in numpy/lib/format.py; the format itself requires 16, and
// 64 keeps memory-mapped data cache-line aligned). It pads minimally (0 to 63 spaces), where
// NumPy adds a few more; both are valid headers. docs/file-formats.md describes the layout.
#pragma once

#include <cstddef>
#include <functional>
#include <cstdint>
#include <string>
#include <vector>

namespace prt::npy {

// Size of the fixed part (magic, version, HEADER_LEN) and the alignment of the data offset.
inline constexpr std::size_t kPreambleBytes = 10;
inline constexpr std::size_t kHeaderAlign = 64;

// The dtypes this module writes and reads (NumPy's descr strings), little-endian: float32 and
// uint32 for prt's own exports, float64 and int64 for the PIFu files (NumPy's defaults, what
// their script writes: docs/datasets.md), uint8 for the bytes of the .npz JSON header.
inline constexpr const char* kFloat32 = "<f4";
inline constexpr const char* kUint32 = "<u4";
inline constexpr const char* kFloat64 = "<f8";
inline constexpr const char* kInt64 = "<i8";
inline constexpr const char* kUint8 = "|u1";

// Bytes per element of a dtype above; 0 for any other string.
std::size_t item_bytes(const std::string& dtype);

// Writes a C-order array of the given shape atomically (host/io/atomic_file.h): data holds the
// product of shape elements (an empty shape is a 0-d array of one element; a zero extent makes an
// empty array, and data may then be null). InputError(path, ...) on I/O failure; InternalError
// when the byte size overflows size_t.
void write_f32(const std::string& path, const float* data, const std::vector<std::size_t>& shape);
void write_u32(const std::string& path, const std::uint32_t* data,
               const std::vector<std::size_t>& shape);
void write_f64(const std::string& path, const double* data, const std::vector<std::size_t>& shape);
void write_i64(const std::string& path, const std::int64_t* data,
               const std::vector<std::size_t>& shape);

// Writes an array of any dtype above (the functions above call it). Same contract.
void write(const std::string& path, const std::string& dtype, const void* data,
           const std::vector<std::size_t>& shape);

// The bytes of a whole .npy file (header block, then data) for an array of a dtype above: what
// the writers write, and a member of a .npz archive (host/io/npz.h). InternalError for another
// dtype or a byte size that overflows size_t.
std::string encode(const std::string& dtype, const void* data,
                   const std::vector<std::size_t>& shape);

// The complete header block (magic through the '\n') for an array: its length is a multiple of
// kHeaderAlign. Precondition: dtype is one of the dtypes above (InternalError otherwise).
std::string format_header(const std::string& dtype, const std::vector<std::size_t>& shape);

// A parsed header: dtype, shape and the offset of the first data byte.
struct Header {
  std::string dtype;
  std::vector<std::size_t> shape;
  std::size_t data_offset = 0;
};
// Parses the header at the start of bytes[0, size). Accepts any header NumPy 1.0 format allows
// for our dtypes: keys in any order, either quote style, any spacing, trailing commas.
// Throws InputError(subject, ...) for a wrong magic, another format version, a truncated or
// malformed header, a dtype other than the ones above, Fortran order, or a shape whose byte size
// overflows.
Header parse_header(const std::string& subject, const unsigned char* bytes, std::size_t size);

// Reads back a file written by the above (for tests and tools): one of the dtypes above,
// shape, and the raw little-endian data. InputError(path, ...) on anything else, including a
// data section shorter (truncated) or longer than the shape says.
struct Array {
  std::string dtype;
  std::vector<std::size_t> shape;
  std::vector<unsigned char> bytes;

  std::size_t elements() const;  // product of shape (1 for a 0-d array)
  // The data as values. Precondition: dtype matches (InternalError otherwise).
  std::vector<float> f32() const;
  std::vector<std::uint32_t> u32() const;
  std::vector<double> f64() const;
  std::vector<std::int64_t> i64() const;
};
Array read(const std::string& path);

}  // namespace prt::npy

namespace prt {

// One .npy file written by an export (host/io/bake_file.h export_npy, host/io/cpca_file.h).
struct NpyExport {
  std::string path;
  std::string dtype;  // one of npy's dtypes ("<f4", "<u4", "<f8", "<i8", "|u1")
  std::vector<std::size_t> shape;
};

// One array of an export in memory: its file name ("positions.npy"), dtype, shape and data,
// borrowed (valid while its owner lives).
struct NpyArray {
  std::string name;
  std::string dtype;
  std::vector<std::size_t> shape;
  const void* data = nullptr;
};

// Writes a set of .npy files into `dir` (created when missing) all or nothing: `write` writes
// them into a fresh staging directory inside `dir` (its argument) and returns them; only once
// every one is complete are they renamed into `dir`. On any failure (a full disk part way) the
// staging directory is removed and `dir` keeps what it had; an InputError from `write` is
// rethrown naming the file's final path. Staging directories left in `dir` by exports whose
// process is gone (process_gone, host/io/atomic_file.h) are removed first.
std::vector<NpyExport> write_npy_set(
    const std::string& dir, const std::function<std::vector<NpyExport>(const std::string&)>& write);

}  // namespace prt
