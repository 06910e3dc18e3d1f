// The bake file (.prtb): per-vertex transfer with the mesh it belongs to.
// The byte layout is documented in docs/file-formats.md (versioned, little-endian, checksummed).
//
// In short: magic "PRTBAKE\0", version, header section (fixed fields and length-prefixed
// strings) with a CRC-32, payload (positions, normals, tangents, bitangents, triangles, transfer)
// with a CRC-32. Every size is explicit, so that read_bake tells truncation (with expected and
// actual sizes), corruption (a checksum mismatch) and inconsistent values apart.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "host/core/transfer.h"
#include "host/io/atomic_file.h"
#include "host/io/binary_format.h"
#include "host/io/npy.h"
#include "host/mesh/mesh.h"

namespace prt {

// The first 8 bytes of every .prtb file: "PRTBAKE" and a NUL (sizeof is 8).
inline constexpr char kBakeMagic[] = "PRTBAKE";
inline constexpr std::size_t kBakeMagicBytes = sizeof kBakeMagic;
// The format version this build writes, and the oldest it reads: version 1 has no up axis field
// (a version 1 file reads as up = 'z', the only axis prt used before version 2); versions 1 and
// 2 have no albedo flag and no per-vertex albedo (they read as none: unit albedo at run time).
inline constexpr std::uint32_t kBakeVersion = 3;
inline constexpr std::uint32_t kFirstBakeVersionWithAlbedo = 3;
inline constexpr std::uint32_t kOldestBakeVersion = 1;

// Valid headers (write_bake requires, read_bake checks):
//  - kind is a TransferKind (host/core/transfer.h); channels is 1 or 3;
//  - 1 <= light_order <= sh::kMaxOrder (host/core/sh.h);
//  - exit_order is 0 for Diffuse and Incident (the exit side is not in the file), and in
//    [1, sh::kMaxOrder] for Exit;
//  - material, projection and options_json are at most kMaxBakeStringBytes each and contain no
//    NUL byte (their meaning is checked by their consumers: host/core/brdf.h parses the material);
//  - mesh_checksum equals mesh_checksum() of the file's mesh;
//  - up is 'x', 'y' or 'z'.
struct BakeHeader {
  std::uint32_t version = kBakeVersion;  // set by read_bake; write_bake writes kBakeVersion
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t vertices = 0, triangles = 0;
  std::uint32_t channels = 1;     // 1 (grey) or 3 (RGB)
  std::uint32_t light_order = 0;  // N_l = light_order^2 columns
  std::uint32_t exit_order = 0;   // N_r = exit_order^2 rows (0 for diffuse: one row)
  std::uint32_t rays = 0, bounces = 0;
  bool shadows = true;
  char up = 'z';  // the scene's up axis (version 1 files: 'z')
  // The mesh carries a per-vertex albedo alpha_p (Mesh::albedo), stored after the transfer; the
  // transfer then leaves each vertex's own albedo to the renderer (docs/bake.md). Versions 1
  // and 2: false.
  bool albedo = false;
  std::uint64_t seed = 0;
  std::uint64_t mesh_checksum = 0;  // of the baked mesh's positions and triangles
  std::string material;             // spec as host/core/brdf.h's parse_material takes it
  std::string projection;           // ls, plain, odd, even
  std::string options_json;         // every bake option, for reproducibility
  // Diffuse: 1; Exit: exit_order^2; Incident: light_order^2. InternalError for an unknown kind.
  std::uint32_t rows() const;
  std::uint32_t cols() const;  // light_order^2
  // Every field equal.
  bool operator==(const BakeHeader&) const = default;
};

struct BakeFile {
  BakeHeader header;
  Mesh mesh;  // positions, triangles, normals, tangents, bitangents, albedo (header.albedo)
  std::vector<float> transfer;  // vertices x channels x rows x cols, row-major
};

// Byte size of the payload for a header: 48 V + 12 T + 4 V channels rows cols (+ 12 V for the
// per-vertex albedo). Precondition: a
// valid header (InternalError otherwise).
std::uint64_t bake_payload_bytes(const BakeHeader& header);

// Writes atomically (temporary file in the same directory, then rename); on failure nothing is
// left at `path`. Throws InputError(path, ...) for I/O failures, InternalError for a BakeFile
// whose sizes disagree with its header. Rejects NaN or infinite transfer (InputError).
// Also InternalError: an invalid header (see BakeHeader), a mesh without normals, tangents and
// bitangents (the bake always fills them), non-finite or non-unit frames, non-finite positions,
// a triangle index >= vertices, a header mesh_checksum that is not mesh_checksum(file.mesh).
void write_bake(const std::string& path, const BakeFile& file);

// A .prtb written while its transfer is computed: the header and the mesh first (the
// constructor), then the transfer in blocks of whole vertices, in any order and from several
// threads at once, each written to its place in the file as it arrives (so that no one holds
// the whole transfer), then the albedo and the payload checksum, the blocks' CRCs combined in
// file order (commit). The file is byte for byte write_bake's of the same header, mesh and
// transfer (write_bake is this writer given one block), and as atomic: nothing is at `path`
// until commit() returns, and a writer destroyed before that leaves nothing.
class BakeStreamWriter {
 public:
  // `file`'s header and mesh, checked as write_bake checks them (InternalError); its transfer
  // is not read. The writer keeps a reference to `file`, which must outlive it. InputError(path,
  // ...) for I/O failures here and in put() and commit().
  BakeStreamWriter(const std::string& path, const BakeFile& file);
  ~BakeStreamWriter();
  BakeStreamWriter(const BakeStreamWriter&) = delete;
  BakeStreamWriter& operator=(const BakeStreamWriter&) = delete;

  // Thread-safe: the transfer of vertices [first, first + count), count x channels x rows x
  // cols floats at data in the file's layout. InputError(path, "refusing to write a bake file:
  // ...") for a NaN or infinite value (naming the vertex as write_bake does); InternalError
  // for a range outside the mesh.
  void put(std::uint64_t first, std::uint64_t count, const float* data);
  // InternalError when the blocks put do not cover every vertex exactly once (nothing is then
  // left at path); else the file is complete and in place.
  void commit();

 private:
  struct Piece {
    std::uint64_t first, count;
    std::uint32_t crc;  // of the piece's bytes alone
  };
  std::string path_;
  const BakeFile& file_;
  std::uint64_t width_ = 0;            // floats per vertex
  std::uint64_t transfer_offset_ = 0;  // of vertex 0's transfer in the file
  std::uint32_t mesh_crc_ = 0;         // the payload's CRC up to the transfer
  std::unique_ptr<AtomicFile> out_;
  std::mutex mutex_;
  std::vector<Piece> pieces_;
};

// What read_bake keeps of the payload. But for Header, every byte is read and checksummed
// whichever it is; the value checks are those of the parts kept.
enum class BakeParts {
  All,       // header, mesh and transfer
  Transfer,  // header and transfer; the mesh is empty (no positions, triangles, frames, albedo)
  Mesh,      // header and mesh; the transfer is empty
  Header,    // the header alone, checked, and the file's size; the payload is not read
};

// Reads and verifies magic, version (kOldestBakeVersion to kBakeVersion), sizes and checksums.
// Throws InputError(path, problem) naming what is wrong: not a bake file, unsupported version,
// truncated (expected and actual size), checksum mismatch (corrupted), inconsistent header (an
// unknown up axis code among them).
// Every check write_bake makes is repeated (header values, NaN or infinite values anywhere in the
// payload, index range, unit frames, the mesh checksum), so a file read without error satisfies
// every invariant of BakeFile. Trailing bytes after the payload checksum are an error too.
// With `parts` other than All the result holds only those parts, checked as above.
BakeFile read_bake(const std::string& path, BakeParts parts = BakeParts::All);

// Reads the mesh of the .prtb that `bake` was read from with BakeParts::Transfer (read_bake's
// errors) into bake.mesh. InputError(path, "changed while it was read: ...") when the file's
// header is no longer bake.header (so the mesh is the one the transfer was baked on: the header
// holds its checksum, which the read checks).
void read_bake_mesh(const std::string& path, BakeFile& bake);

// Writes NumPy .npy files into dir (created if needed): positions (V x 3 float32), normals,
// tangents, bitangents (V x 3 float32), indices (T x 3 uint32), transfer (float32,
// V x channels x rows x cols), and with a per-vertex albedo albedo.npy (V x 3 float32), each
// written atomically.
// Files: positions.npy, normals.npy, tangents.npy, bitangents.npy, indices.npy, transfer.npy,
// albedo.npy, returned in that order. InputError(dir or file, ...) on I/O failure; InternalError for a
// BakeFile whose sizes disagree with its header or whose mesh has no frames.
std::vector<NpyExport> export_npy(const BakeFile& file, const std::string& dir);

// The arrays export_npy writes, in memory and in that order (for the .npz export); they borrow
// file's data. Same InternalError cases.
std::vector<NpyArray> bake_npy_arrays(const BakeFile& file);

// Statistics of the transfer of a consistent BakeFile (InternalError if transfer.size() is not
// vertices x channels x rows x cols). With no vertices every field is zero (coeff0_mean zeros).
struct TransferStats {
  std::uint64_t values = 0;         // transfer.size()
  double min = 0, max = 0;          // over every value
  double mean = 0, rms = 0;         // mean and root mean square over every value
  std::vector<double> coeff0_mean;  // per channel: mean over vertices of element (0, 0)
  std::uint64_t zero_vertices = 0;  // vertices whose transfer is exactly 0 in every channel
};
TransferStats transfer_stats(const BakeFile& file);

}  // namespace prt
