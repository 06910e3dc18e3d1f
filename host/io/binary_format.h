// Shared machinery of prt's versioned binary files: the bake file (.prtb, host/io/bake_file.h) and
// the compressed transfer file (.cpca, host/io/cpca_file.h). Internal to prt_io: the consumers of
// those files see only bake_file.h and cpca_file.h.
//
// Both files share one frame (docs/file-formats.md):
//   prefix          magic (8 bytes, NUL included), version (uint32), header section size H
//   header section  H bytes: fixed fields, length-prefixed strings, zero padding so that the
//                   payload starts at a multiple of kPayloadAlign
//   header CRC      CRC-32 of the prefix and the header section
//   payload         arrays written straight from memory, the mesh's five first
//   payload CRC     CRC-32 of the payload
// Every integer is little-endian. What differs between the formats (magic, version, the fixed
// fields, the payload arrays after the mesh, the wording of messages) is described by a Format;
// the rest lives here, so that both readers report the same problem with the same words (only
// the format's name changes).
//
// Errors: functions named check_* / read_* and ByteReader throw InputError(path, problem) with
// the problem texts quoted below (the tests of both formats check them); *_problem functions
// return the first problem as text, or "" when there is none, so that a writer can throw
// InternalError and a reader InputError with the same words.
#pragma once

#include <Eigen/Core>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "host/core/transfer.h"
#include "host/io/npy.h"
#include "host/mesh/mesh.h"

namespace prt {

class ReadOnlyFd;  // host/io/atomic_file.h

// Longest string field accepted in a header (material, projection, options_json): 1 MiB, far
// above any bake option list, and a bound on what a corrupted length can make the reader allocate.
inline constexpr std::uint32_t kMaxBakeStringBytes = 1u << 20;

// 64-bit checksum of the positions and triangles (bit patterns), stable across platforms.
// It is FNV-1a 64 (Fowler, Noll, Vo; offset basis 0xcbf29ce484222325, prime 0x100000001b3) over
// the little-endian bytes of: the vertex count and triangle count (uint64 each), every position's
// x, y, z float bit patterns, every triangle's three uint32 indices. Bit patterns, not values:
// 0.0 and -0.0 differ. Normals and frames are not included (they derive from these).
std::uint64_t mesh_checksum(const Mesh& mesh);

namespace binfmt {

// The payload arrays are written and read as the host's bytes; the formats are little-endian.
static_assert(std::endian::native == std::endian::little,
              "the .prtb and .cpca files store host floats as little-endian: a big-endian host "
              "needs byte swaps in host/io/binary_format.cpp");
// The mesh arrays are written straight from memory: three floats or indices, no padding.
static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t));

// ---- Layout -----------------------------------------------------------------------------------

inline constexpr std::size_t kMagicBytes = 8;  // "PRTBAKE\0", "PRTCPCA\0"
// magic (8), version (4), header section size H (4).
inline constexpr std::size_t kPrefixBytes = 16;
inline constexpr std::size_t kVersionOffset = 8;
inline constexpr std::size_t kHeaderSizeOffset = 12;
// A CRC-32 (zlib's crc32: ISO 3309 / ITU-T V.42 polynomial 0x04C11DB7, reflected) is 4 bytes.
inline constexpr std::size_t kCrcBytes = 4;
// The payload starts at a multiple of this (zero padding at the end of the header section), so
// that a memory-mapped payload has every float aligned, and SSE loads of the positions too.
inline constexpr std::size_t kPayloadAlign = 16;
// Bytes of the mesh's payload arrays: per vertex (positions, normals, tangents, bitangents, three
// floats each) and per triangle (three uint32 indices).
inline constexpr std::uint64_t kBytesPerVector = 3 * sizeof(float);
inline constexpr std::uint64_t kMeshBytesPerVertex = 4 * kBytesPerVector;
inline constexpr std::uint64_t kBytesPerTriangle = 3 * sizeof(std::uint32_t);

// Smallest header section: the fixed fields and one uint32 length per string.
constexpr std::size_t min_header_bytes(std::size_t fixed_bytes, std::size_t string_count) {
  return fixed_bytes + string_count * 4;
}
// Largest header section: every string at kMaxBakeStringBytes, and the most padding.
constexpr std::size_t max_header_bytes(std::size_t fixed_bytes, std::size_t string_count) {
  return min_header_bytes(fixed_bytes, string_count) +
         string_count * std::size_t{kMaxBakeStringBytes} + kPayloadAlign - 1;
}

// What tells one format from the other. Every pointer names a string literal (static lifetime).
struct Format {
  const char* extension;  // ".prtb": "truncated .prtb file", "inconsistent .prtb header", ...
  const char* noun;       // ".prtb bake file": "not a .prtb bake file", "is a directory, not a ..."
  const char* magic;      // kMagicBytes bytes: the printable name and its NUL ("PRTBAKE")
  std::uint32_t version;  // the version written, and the newest read
  std::uint32_t oldest_version;  // the oldest version read
  // The bounds on H (see above) over every version read: the oldest's smallest header to the
  // newest's largest.
  std::size_t min_header_bytes, max_header_bytes;
  // Optionally another format's magic (kMagicBytes bytes) and the problem to report for it in
  // place of "not a <noun> (it starts ...)"; both null when there is none.
  const char* foreign_magic;
  const char* foreign_problem;
};

// ---- Text -------------------------------------------------------------------------------------

std::string system_error_text(int err);   // strerror(err)
std::string hex32(std::uint32_t v);       // "0x%08x": "0x0000abcd"
std::string hex64(std::uint64_t v);       // "0x%016llx"
std::string bytes_text(std::uint64_t n);  // "<n> bytes"
std::string vertex_text(std::size_t v);   // "vertex <v>"
// The first n bytes at p as two-digit lower-case hex separated by spaces ("50 52 54"); "" for 0.
std::string first_bytes_hex(const unsigned char* p, std::size_t n);

// ---- Bytes ------------------------------------------------------------------------------------

// zlib's crc32 of size bytes at data, continuing crc (start with 0). data may be null when size
// is 0 (crc is returned unchanged).
std::uint32_t crc_update(std::uint32_t crc, const void* data, std::size_t size);
// The crc32 of A followed by B from crc_a (of A) and crc_b (of B alone, started with 0) and B's
// length (zlib's crc32_combine): what crc_update over A then B returns.
std::uint32_t crc_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t bytes_b);

// Little-endian loads of 4 and 8 bytes at p (which must hold that many).
std::uint32_t load_u32(const unsigned char* p);
std::uint64_t load_u64(const unsigned char* p);

// Builds a header section in memory: little-endian integers, float64 bit patterns, raw bytes,
// length-prefixed strings (uint32 length, no NUL). Never throws but for allocation failure.
class ByteWriter {
 public:
  void u32(std::uint32_t v);
  void u64(std::uint64_t v);
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void raw(const void* data, std::size_t size);
  // Precondition: s.size() fits in a uint32 (headers check kMaxBakeStringBytes first).
  void string(const std::string& s);
  void zeros(std::size_t n);
  std::size_t size() const { return bytes_.size(); }
  std::vector<unsigned char>& bytes() { return bytes_; }
  const std::vector<unsigned char>& bytes() const { return bytes_; }

 private:
  std::vector<unsigned char> bytes_;
};

// Reads a header section (the bytes after the prefix, without the CRC) field by field. Every
// problem throws InputError(path, prefix + problem), the prefix being the format's
// "inconsistent .prtb header: " or "inconsistent .cpca header: ". path and bytes are held by
// reference and must outlive the reader. Byte positions in messages count from the start of the
// file (kPrefixBytes + the position in the section).
class ByteReader {
 public:
  ByteReader(const std::string& path, const std::vector<unsigned char>& bytes, std::string prefix);
  // A field past the end: "a 4-byte field at byte N runs past the end of the M-byte header
  // section" (likewise "an 8-byte field").
  std::uint32_t u32();
  std::uint64_t u64();
  double f64() { return std::bit_cast<double>(u64()); }
  // A length-prefixed string; name (e.g. "the material") names it in the problems: "<name> is N
  // bytes long, more than the kMaxBakeStringBytes allowed", "<name> at byte N runs past the end
  // of the M-byte header section".
  std::string string(const char* name);
  // The zero padding that ends the section: "N unexpected bytes after the strings" for
  // kPayloadAlign or more bytes left, "nonzero padding byte at N" for one that is not zero.
  void padding();
  std::size_t remaining() const { return bytes_.size() - pos_; }
  std::size_t pos() const { return pos_; }
  [[noreturn]] void fail(const std::string& problem) const;

 private:
  void need(std::size_t n, const std::string& what) const;
  const std::string& path_;
  const std::vector<unsigned char>& bytes_;
  std::string prefix_;
  std::size_t pos_ = 0;
};

// ---- Writing ----------------------------------------------------------------------------------

// A payload array: `bytes` bytes at `data` (null only when bytes is 0, except that read_payload
// takes a null Block of any size as bytes to read and checksum without keeping).
struct ConstBlock {
  const void* data;
  std::uint64_t bytes;
};
struct Block {
  void* data;
  std::uint64_t bytes;
};

// A ByteWriter holding the prefix: magic, version, and a zero header size that end_header
// patches. The caller then writes the fixed fields and strings.
ByteWriter begin_header(const Format& format);
// Pads the header section with zeros so that the payload starts at a multiple of kPayloadAlign,
// stores H in the prefix and appends the header CRC (of the prefix and the section).
// Precondition: w came from begin_header; InternalError (PRT_CHECK) for a section over 4 GiB.
void end_header(ByteWriter& w);

// Writes the header (from end_header) and the payload blocks, in order, then the payload CRC,
// atomically (host/io/atomic_file.h: nothing is left at path on failure). InternalError (PRT_CHECK,
// before anything is committed) when the blocks do not add up to payload_bytes; InputError(path,
// ...) for I/O failures.
void write_file(const std::string& path, const ByteWriter& header,
                std::span<const ConstBlock> payload, std::uint64_t payload_bytes);

// The mesh's five payload arrays, in file order: positions, normals, tangents, bitangents
// (kBytesPerVector x vertices bytes each), triangles (kBytesPerTriangle x triangles bytes).
// Precondition: the mesh has those many entries in each array (an empty frame array is allowed
// only when vertices is 0).
std::vector<ConstBlock> mesh_blocks(const Mesh& mesh, std::uint64_t vertices,
                                    std::uint64_t triangles);

// The per-vertex albedo (Mesh::albedo) at the end of the payload, when the header's albedo flag
// says it is there: vertices x 3 floats (kBytesPerVector x vertices bytes), or no bytes.
ConstBlock albedo_block(const Mesh& mesh);
// Resizes mesh.albedo to `vertices` entries when `present`, else empties it; its block to read.
Block resize_albedo(Mesh& mesh, bool present, std::uint32_t vertices);
// The header's albedo flag (0 or 1) in versions from `first_version` on; older files have none
// (they read as no per-vertex albedo: unit albedo at run time). ByteReader::fail for another
// value.
bool read_albedo_flag(ByteReader& r, std::uint32_t version, std::uint32_t first_version);

// ---- Reading ----------------------------------------------------------------------------------

// The prefix and header section of a file, verified.
struct HeaderSection {
  std::uint32_t version = 0;         // in [format.oldest_version, format.version]
  std::uint64_t file_size = 0;       // of the whole file
  std::uint64_t payload_offset = 0;  // kPrefixBytes + H + kCrcBytes
  std::vector<unsigned char> bytes;  // the H bytes of the section, without the CRC
};

// Reads exactly size bytes at offset (the caller has checked the file size); a short read means
// the file shrank while it was read: InputError(path, "truncated <ext> file: it shrank while it
// was read (at byte N)"). Read errors: ReadOnlyFd::read_at's InputError.
void read_exact(const std::string& path, const Format& format, const ReadOnlyFd& fd, void* out,
                std::size_t size, std::uint64_t offset);

// Stats fd (opened on path), reads and checks the prefix, then reads the header section and
// checks its CRC. InputError(path, problem), in this order: "cannot stat: ...", "is a directory,
// not a <noun>", "not a regular file", "empty file (0 bytes): a truncated or missing <noun>",
// format.foreign_problem for the foreign magic, "not a <noun> (it starts <hex>, not
// \"MAGIC\\0\")", "truncated <ext> file: N bytes, inside the 8-byte magic" (or "the 16-byte
// prefix"), "unsupported <ext> version N" (outside [oldest_version, version]), "corrupted
// <ext> file: header size H is impossible", "truncated <ext> file inside the header",
// "corrupted <ext> file: header checksum mismatch".
HeaderSection read_header_section(const std::string& path, const ReadOnlyFd& fd,
                                  const Format& format);

// Checks that the file is exactly the payload of payload_bytes and its CRC after the header:
// InputError(path, "truncated <ext> file inside the payload" (or "payload checksum") ...) when it
// is shorter, "corrupted <ext> file: expected N bytes, ... unexpected bytes after the payload
// checksum" when it is longer. Precondition: payload_offset + payload_bytes + kCrcBytes does not
// overflow 64 bits.
void check_file_size(const std::string& path, const Format& format, const HeaderSection& section,
                     std::uint64_t payload_bytes);

// Resizes the mesh's arrays to vertices and triangles entries and returns their blocks, as
// mesh_blocks does, to read into.
std::vector<Block> resize_mesh(Mesh& mesh, std::uint32_t vertices, std::uint32_t triangles);

// Reads the payload blocks in order from section.payload_offset (a block with null data is read
// through a bounded buffer and only checksummed), then the payload CRC, and compares:
// InputError(path, "corrupted <ext> file: payload checksum mismatch (stored X, computed Y)").
// Precondition: check_file_size passed for these blocks; read_exact's errors.
void read_payload(const std::string& path, const Format& format, const ReadOnlyFd& fd,
                  const HeaderSection& section, std::span<const Block> payload);

// ---- NumPy export ---------------------------------------------------------------------------

// Creates dir (and its parents) when needed, then writes the mesh into it as positions.npy,
// normals.npy, tangents.npy, bitangents.npy (vertices x 3 float32) and indices.npy (triangles x 3
// uint32), each atomically; returns them in that order. InputError(dir, "cannot create
// directory: ...") or (dir, "not a directory"), host/io/npy.h's errors for the files.
// Precondition: the mesh has vertices and triangles entries, frames included.
std::vector<NpyExport> export_mesh_npy(const Mesh& mesh, std::size_t vertices,
                                       std::size_t triangles, const std::string& dir);

// The same five arrays in memory, in that order, borrowing the mesh's data (for the .npz
// export, host/io/npz.h). Same precondition.
std::vector<NpyArray> mesh_npy_arrays(const Mesh& mesh, std::size_t vertices,
                                      std::size_t triangles);

// Writes each array as dir/<name> (host/io/npy.h npy::write) and returns what it wrote.
std::vector<NpyExport> write_npy_arrays(const std::vector<NpyArray>& arrays,
                                        const std::string& dir);

// dir / name, as a string.
std::string path_in(const std::string& dir, const char* name);

// ---- Validation -------------------------------------------------------------------------------

// A frame read from a file is accepted when every length is within this of 1, every pair of axes
// has a dot product below it, and (tangent x bitangent) is within it of the normal. compute_frames
// (host/mesh/mesh_frames.h) produces frames exact to float rounding (~1e-7); 1e-4 leaves a thousandfold
// margin and still rejects anything that was not normalised.
inline constexpr float kFrameTolerance = 1e-4f;

bool finite(const Eigen::Vector3f& v);  // every component finite

// The first problem of a mesh with frames (see Mesh in host/mesh/mesh.h), or "": a non-finite
// position, a triangle index >= vertices, a non-finite frame, a frame that is not right-handed
// orthonormal to kFrameTolerance, an albedo that is neither empty nor one per vertex, or has a
// component that is not finite or outside [0, 1]. Precondition: normals, tangents and bitangents have at least
// positions.size() entries.
std::string mesh_problem(const Mesh& mesh);

// "the header says V vertices and T triangles, the mesh has A and B" when the mesh's position or
// triangle count is not the header's, else "".
std::string mesh_size_problem(const Mesh& mesh, std::uint32_t vertices, std::uint32_t triangles);

// "header mesh_checksum X is not the mesh's Y" when they differ, else "" (for writers).
std::string mesh_checksum_problem(std::uint64_t header_checksum, std::uint64_t actual);

// For readers: InputError(path, "inconsistent <ext> file: the header's mesh checksum X is not
// that of the stored mesh (Y)") when mesh_checksum(mesh) (host/io/bake_file.h) is not stored.
void check_mesh_checksum(const std::string& path, const Format& format, const Mesh& mesh,
                         std::uint64_t stored);

// ---- The bake fields (the rules of BakeHeader in host/io/bake_file.h, on the fields) -------------
// A CpcaHeader carries a bake's kind, channels and orders too; these are the one place of the
// rules, used by BakeHeader and CpcaHeader alike.

bool known_kind(TransferKind kind);  // Diffuse, Exit or Incident

// The first problem of the transfer fields, or "": an unknown kind, channels not 1 or 3, a light
// order outside [1, sh::kMaxOrder], an exit order outside it for Exit or not 0 for the others.
std::string transfer_fields_problem(TransferKind kind, std::uint32_t channels,
                                    std::uint32_t light_order, std::uint32_t exit_order);

// Bounds of the scene fields a stored file may hold: what `prt bake` can write (host/bake/bake.h).
inline constexpr std::uint32_t kStoredMaxRays = 1u << 24, kStoredMaxBounces = 16;

// The first problem of the scene fields a reader gets, or "": a mesh with vertices and no
// triangles, rays outside [1, kStoredMaxRays], bounces above kStoredMaxBounces, a material or a
// projection that does not parse (host/core/brdf.h). Checked on read (a file whose checksum is
// right but whose fields are absurd), not on the in-memory structs tests build.
std::string scene_fields_problem(std::uint32_t vertices, std::uint32_t triangles,
                                 std::uint32_t rays, std::uint32_t bounces,
                                 const std::string& material, const std::string& projection);

// Rows of one transfer matrix: Diffuse 1, Exit exit_order^2, Incident light_order^2.
// InternalError("<who>: unknown transfer kind N") for another kind.
std::uint32_t transfer_rows(TransferKind kind, std::uint32_t light_order, std::uint32_t exit_order,
                            const char* who);
// Columns: light_order^2.
inline std::uint32_t transfer_cols(std::uint32_t light_order) { return light_order * light_order; }

// The bake's description with which both header sections begin their uint32 fields, in file
// order: kind, vertices, triangles, channels, light order, exit order, rows, cols. H is
// BakeHeader or CpcaHeader (any type with those members and rows(), cols()).
// write_bake_fields: precondition, a valid header (rows() throws InternalError for an unknown
// kind). read_bake_fields: stores the six fields in h and returns the stored rows and cols, for
// the caller to compare with h.rows(), h.cols() once the header is known valid; ByteReader's
// errors.
template <class H>
void write_bake_fields(ByteWriter& w, const H& h) {
  for (std::uint32_t v : {static_cast<std::uint32_t>(h.kind), h.vertices, h.triangles, h.channels,
                          h.light_order, h.exit_order, h.rows(), h.cols()})
    w.u32(v);
}
struct StoredShape {
  std::uint32_t rows, cols;
};
template <class H>
StoredShape read_bake_fields(ByteReader& r, H& h) {
  h.kind = static_cast<TransferKind>(r.u32());
  h.vertices = r.u32();
  h.triangles = r.u32();
  h.channels = r.u32();
  h.light_order = r.u32();
  h.exit_order = r.u32();
  const std::uint32_t rows = r.u32();
  return {rows, r.u32()};
}

// The up axis (BakeHeader::up, host/io/bake_file.h), shared by both headers: stored as a uint32,
// 0 x, 1 y, 2 z. up_code: precondition valid_up_axis(up) (InternalError otherwise). up_axis:
// the axis of a stored code, or 0 (the NUL character) for an unknown code. up_problem: "up
// axis 'q' (code 113) is not x, y or z" for an invalid axis (the letter only when printable),
// else "".
inline constexpr std::uint32_t kUpAxisCodes = 3;
std::uint32_t up_code(char up);
char up_axis(std::uint32_t code);
std::string up_problem(char up);
// Reads the stored code for a header of `version` (the up field exists from version 2 on: older
// versions read as 'z' without consuming a field); an unknown code fails the reader with
// "up axis N is not 0 (x), 1 (y) or 2 (z)".
char read_up(ByteReader& r, std::uint32_t version);

// A header string and the name its problems use ("material", "options", ...).
struct NamedString {
  const char* name;
  const std::string* value;
};
// The first string over kMaxBakeStringBytes ("<name> is N bytes, more than the M allowed") or
// with a NUL byte ("<name> contains a NUL byte"), or "".
std::string strings_problem(std::span<const NamedString> strings);

}  // namespace binfmt
}  // namespace prt
