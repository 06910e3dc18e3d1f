#include "host/bake_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>

#include "host/atomic_file.h"
#include "host/error.h"
#include "host/npy.h"
#include "host/sh.h"

namespace prt {

// The payload arrays are written and read as the host's bytes; the format is little-endian.
static_assert(std::endian::native == std::endian::little,
              "bake_file.cpp stores host floats as little-endian: a big-endian host needs byte "
              "swaps here");
// The mesh arrays are written straight from memory: three floats or indices, no padding.
static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
static_assert(sizeof(std::array<std::uint32_t, 3>) == 3 * sizeof(std::uint32_t));

namespace {

// ---- Layout (docs/file-formats.md has the table) --------------------------------------------

// magic (8), version (4), header section size H (4).
constexpr std::size_t kPrefixBytes = 16;
constexpr std::size_t kVersionOffset = 8;
constexpr std::size_t kHeaderSizeOffset = 12;
// A CRC-32 (zlib's crc32: ISO 3309 / ITU-T V.42 polynomial 0x04C11DB7, reflected) is 4 bytes.
constexpr std::size_t kCrcBytes = 4;
// Fixed fields of the header section: 3 uint64 (payload size, seed, mesh checksum) and 11 uint32
// (kind, vertices, triangles, channels, light order, exit order, rows, cols, rays, bounces,
// shadows), then three uint32 string lengths.
constexpr std::size_t kFixedHeaderBytes = 3 * 8 + 11 * 4;
constexpr std::size_t kStringCount = 3;
constexpr std::size_t kMinHeaderBytes = kFixedHeaderBytes + kStringCount * 4;
// The payload starts at a multiple of this (zero padding at the end of the header section), so
// that a memory-mapped payload has every float aligned, and SSE loads of the positions too.
constexpr std::size_t kPayloadAlign = 16;
constexpr std::size_t kMaxHeaderBytes =
    kMinHeaderBytes + kStringCount * std::size_t{kMaxBakeStringBytes} + kPayloadAlign - 1;
// Bytes of payload per vertex outside the transfer: positions, normals, tangents, bitangents.
constexpr std::uint64_t kMeshBytesPerVertex = 4 * 3 * sizeof(float);
constexpr std::uint64_t kBytesPerTriangle = 3 * sizeof(std::uint32_t);

// A frame read from a file is accepted when every length is within this of 1, every pair of axes
// has a dot product below it, and (tangent x bitangent) is within it of the normal. compute_frames
// (host/mesh_frames.h) produces frames exact to float rounding (~1e-7); 1e-4 leaves a thousandfold
// margin and still rejects anything that was not normalised.
constexpr float kFrameTolerance = 1e-4f;

// FNV-1a 64 parameters (Fowler, Noll, Vo: http://www.isthe.com/chongo/tech/comp/fnv/).
constexpr std::uint64_t kFnvOffsetBasis = 0xcbf29ce484222325ull;
constexpr std::uint64_t kFnvPrime = 0x100000001b3ull;

std::string system_error_text(int err) { return std::strerror(err); }

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::string hex64(std::uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
  return buf;
}

std::uint32_t crc_update(std::uint32_t crc, const void* data, std::size_t size) {
  if (size == 0) return crc;
  return static_cast<std::uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

struct Fnv1a {
  std::uint64_t h = kFnvOffsetBasis;
  void byte(unsigned char b) { h = (h ^ b) * kFnvPrime; }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) byte(static_cast<unsigned char>(v >> (8 * i)));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) byte(static_cast<unsigned char>(v >> (8 * i)));
  }
};

// ---- Little-endian serialisation of the header section --------------------------------------

class ByteWriter {
 public:
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) bytes_.push_back(static_cast<unsigned char>(v >> (8 * i)));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) bytes_.push_back(static_cast<unsigned char>(v >> (8 * i)));
  }
  void raw(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    bytes_.insert(bytes_.end(), p, p + size);
  }
  void string(const std::string& s) {
    u32(static_cast<std::uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void zeros(std::size_t n) { bytes_.insert(bytes_.end(), n, 0); }
  std::size_t size() const { return bytes_.size(); }
  std::vector<unsigned char>& bytes() { return bytes_; }

 private:
  std::vector<unsigned char> bytes_;
};

std::uint32_t load_u32(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

std::uint64_t load_u64(const unsigned char* p) {
  return std::uint64_t{load_u32(p)} | std::uint64_t{load_u32(p + 4)} << 32;
}

// Reads the header section; every problem throws InputError(path, "inconsistent header: ...").
class ByteReader {
 public:
  ByteReader(const std::string& path, const std::vector<unsigned char>& bytes)
      : path_(path), bytes_(bytes) {}
  std::uint32_t u32() {
    need(4, "a 4-byte field");
    const std::uint32_t v = load_u32(bytes_.data() + pos_);
    pos_ += 4;
    return v;
  }
  std::uint64_t u64() {
    need(8, "an 8-byte field");
    const std::uint64_t v = load_u64(bytes_.data() + pos_);
    pos_ += 8;
    return v;
  }
  std::string string(const char* name) {
    const std::uint32_t n = u32();
    if (n > kMaxBakeStringBytes)
      fail(std::string(name) + " is " + std::to_string(n) + " bytes long, more than the " +
           std::to_string(kMaxBakeStringBytes) + " allowed");
    need(n, name);
    std::string s(reinterpret_cast<const char*>(bytes_.data() + pos_), n);
    pos_ += n;
    return s;
  }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  std::size_t pos() const { return pos_; }
  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(path_, "inconsistent .prtb header: " + problem);
  }

 private:
  void need(std::size_t n, const std::string& what) const {
    if (remaining() < n)
      fail(what + " at byte " + std::to_string(kPrefixBytes + pos_) + " runs past the end of the " +
           std::to_string(bytes_.size()) + "-byte header section");
  }
  const std::string& path_;
  const std::vector<unsigned char>& bytes_;
  std::size_t pos_ = 0;
};

// ---- Validation shared by the writer (InternalError) and the reader (InputError) ------------

bool known_kind(TransferKind kind) {
  return kind == TransferKind::Diffuse || kind == TransferKind::Exit ||
         kind == TransferKind::Incident;
}

// The first problem of a header, or "" when it is valid (see BakeHeader in bake_file.h).
std::string header_problem(const BakeHeader& h) {
  const auto max_order = static_cast<std::uint32_t>(sh::kMaxOrder);
  if (!known_kind(h.kind))
    return "unknown transfer kind " + std::to_string(static_cast<std::uint32_t>(h.kind)) +
           " (0 diffuse, 1 exit, 2 incident)";
  if (h.channels != 1 && h.channels != 3)
    return "channels is " + std::to_string(h.channels) + ", not 1 or 3";
  if (h.light_order < 1 || h.light_order > max_order)
    return "light order " + std::to_string(h.light_order) + " is outside [1, " +
           std::to_string(max_order) + "]";
  if (h.kind == TransferKind::Exit && (h.exit_order < 1 || h.exit_order > max_order))
    return "exit order " + std::to_string(h.exit_order) + " of an exit bake is outside [1, " +
           std::to_string(max_order) + "]";
  if (h.kind != TransferKind::Exit && h.exit_order != 0)
    return "exit order " + std::to_string(h.exit_order) + " of a " + to_string(h.kind) +
           " bake must be 0";
  const std::pair<const char*, const std::string*> strings[] = {
      {"material", &h.material}, {"projection", &h.projection}, {"options", &h.options_json}};
  for (const auto& [name, s] : strings) {
    if (s->size() > kMaxBakeStringBytes)
      return std::string(name) + " is " + std::to_string(s->size()) + " bytes, more than the " +
             std::to_string(kMaxBakeStringBytes) + " allowed";
    if (s->find('\0') != std::string::npos) return std::string(name) + " contains a NUL byte";
  }
  return "";
}

std::string vertex_text(std::size_t v) { return "vertex " + std::to_string(v); }

bool finite(const Eigen::Vector3f& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

// The first problem of a mesh with frames (see Mesh in host/mesh.h), or "" when it is valid.
std::string mesh_problem(const Mesh& m) {
  const std::size_t n = m.positions.size();
  for (std::size_t v = 0; v < n; ++v)
    if (!finite(m.positions[v])) return "the position of " + vertex_text(v) + " is not finite";
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (std::uint32_t i : m.triangles[t])
      if (i >= n)
        return "triangle " + std::to_string(t) + " has vertex index " + std::to_string(i) +
               ", not below the " + std::to_string(n) + " vertices";
  for (std::size_t v = 0; v < n; ++v) {
    const Eigen::Vector3f& nn = m.normals[v];
    const Eigen::Vector3f& t = m.tangents[v];
    const Eigen::Vector3f& b = m.bitangents[v];
    if (!finite(nn) || !finite(t) || !finite(b))
      return "the frame of " + vertex_text(v) + " is not finite";
    const bool unit = std::abs(nn.norm() - 1) <= kFrameTolerance &&
                      std::abs(t.norm() - 1) <= kFrameTolerance &&
                      std::abs(b.norm() - 1) <= kFrameTolerance;
    const bool orthogonal = std::abs(nn.dot(t)) <= kFrameTolerance &&
                            std::abs(nn.dot(b)) <= kFrameTolerance &&
                            std::abs(t.dot(b)) <= kFrameTolerance;
    const bool right_handed = (t.cross(b) - nn).norm() <= kFrameTolerance;
    if (!unit || !orthogonal || !right_handed)
      return "the frame (tangent, bitangent, normal) of " + vertex_text(v) +
             " is not a right-handed orthonormal frame";
  }
  return "";
}

// The count of non-finite transfer values and where the first is, or "" when all are finite.
std::string transfer_problem(const BakeHeader& h, const std::vector<float>& transfer) {
  std::size_t bad = 0, first = 0;
  for (std::size_t i = 0; i < transfer.size(); ++i)
    if (!std::isfinite(transfer[i])) {
      if (bad++ == 0) first = i;
    }
  if (bad == 0) return "";
  const std::size_t cols = h.cols(), rows = h.rows();
  const std::size_t col = first % cols, row = first / cols % rows;
  const std::size_t channel = first / cols / rows % h.channels,
                    vertex = first / cols / rows / h.channels;
  return std::to_string(bad) + " of " + std::to_string(transfer.size()) +
         " transfer values are NaN or infinite (the first at vertex " + std::to_string(vertex) +
         ", channel " + std::to_string(channel) + ", row " + std::to_string(row) + ", col " +
         std::to_string(col) + ")";
}

std::uint64_t transfer_count(const BakeHeader& h) {
  return std::uint64_t{h.vertices} * h.channels * h.rows() * h.cols();
}

// Checks what write_bake and export_npy need of an in-memory BakeFile; InternalError otherwise.
void check_consistent(const char* who, const BakeFile& f) {
  const std::string problem = header_problem(f.header);
  if (!problem.empty()) throw InternalError(std::string(who) + ": invalid header: " + problem);
  if (f.mesh.positions.size() != f.header.vertices || f.mesh.triangles.size() != f.header.triangles)
    throw InternalError(std::string(who) + ": the header says " +
                        std::to_string(f.header.vertices) + " vertices and " +
                        std::to_string(f.header.triangles) + " triangles, the mesh has " +
                        std::to_string(f.mesh.positions.size()) + " and " +
                        std::to_string(f.mesh.triangles.size()));
  if (!f.mesh.has_frames() && !f.mesh.positions.empty())
    throw InternalError(std::string(who) +
                        ": the mesh has no normals, tangents and bitangents (compute_frames "
                        "must run before the bake is stored)");
  if (f.transfer.size() != transfer_count(f.header))
    throw InternalError(std::string(who) + ": " + std::to_string(f.transfer.size()) +
                        " transfer values, the header needs " +
                        std::to_string(transfer_count(f.header)) + " (vertices x channels x " +
                        std::to_string(f.header.rows()) + " x " + std::to_string(f.header.cols()) +
                        ")");
}

const float* floats(const std::vector<Eigen::Vector3f>& v) {
  return v.empty() ? nullptr : v.front().data();
}
const std::uint32_t* indices(const std::vector<std::array<std::uint32_t, 3>>& t) {
  return t.empty() ? nullptr : t.front().data();
}

// ---- Reading --------------------------------------------------------------------------------

// Reads exactly size bytes at offset (the caller has checked the file size); a short read means
// the file shrank while it was read.
void read_exact(const std::string& path, const ReadOnlyFd& fd, void* out, std::size_t size,
                std::uint64_t offset) {
  const std::size_t got = fd.read_at(out, size, offset);
  if (got != size)
    throw InputError(path, "truncated .prtb file: it shrank while it was read (at byte " +
                               std::to_string(offset + got) + ")");
}

std::string first_bytes_hex(const unsigned char* p, std::size_t n) {
  std::string out;
  char byte[4];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(byte, sizeof byte, i ? " %02x" : "%02x", p[i]);
    out += byte;
  }
  return out;
}

std::string bytes_text(std::uint64_t n) { return std::to_string(n) + " bytes"; }

}  // namespace

// ---- Public API -------------------------------------------------------------------------------

const char* to_string(TransferKind kind) {
  switch (kind) {
    case TransferKind::Diffuse: return "diffuse";
    case TransferKind::Exit: return "exit";
    case TransferKind::Incident: return "incident";
  }
  return "unknown";
}

TransferKind parse_transfer_kind(const std::string& name) {
  for (TransferKind k : {TransferKind::Diffuse, TransferKind::Exit, TransferKind::Incident})
    if (name == to_string(k)) return k;
  throw InputError(name, "unknown transfer kind (one of diffuse, exit, incident)");
}

std::uint32_t BakeHeader::rows() const {
  switch (kind) {
    case TransferKind::Diffuse: return 1;
    case TransferKind::Exit: return exit_order * exit_order;
    case TransferKind::Incident: return light_order * light_order;
  }
  throw InternalError("BakeHeader::rows: unknown transfer kind " +
                      std::to_string(static_cast<std::uint32_t>(kind)));
}

std::uint32_t BakeHeader::cols() const { return light_order * light_order; }

std::uint64_t mesh_checksum(const Mesh& mesh) {
  Fnv1a h;
  h.u64(mesh.positions.size());
  h.u64(mesh.triangles.size());
  for (const Eigen::Vector3f& p : mesh.positions)
    for (int i = 0; i < 3; ++i) h.u32(std::bit_cast<std::uint32_t>(p[i]));
  for (const auto& t : mesh.triangles)
    for (std::uint32_t i : t) h.u32(i);
  return h.h;
}

std::uint64_t bake_payload_bytes(const BakeHeader& header) {
  const std::string problem = header_problem(header);
  if (!problem.empty()) throw InternalError("bake_payload_bytes: invalid header: " + problem);
  // No overflow: with vertices < 2^32, channels <= 3 and rows, cols <= 64^2 = 2^12 the total is
  // below 2^32 * 3 * 2^24 * 4 < 2^60.
  return kMeshBytesPerVertex * header.vertices + kBytesPerTriangle * header.triangles +
         sizeof(float) * transfer_count(header);
}

void write_bake(const std::string& path, const BakeFile& file) {
  check_consistent("write_bake", file);
  const BakeHeader& h = file.header;
  if (const std::string p = mesh_problem(file.mesh); !p.empty())
    throw InternalError("write_bake: invalid mesh: " + p);
  const std::uint64_t checksum = mesh_checksum(file.mesh);
  if (h.mesh_checksum != checksum)
    throw InternalError("write_bake: header mesh_checksum " + hex64(h.mesh_checksum) +
                        " is not the mesh's " + hex64(checksum));
  if (const std::string p = transfer_problem(h, file.transfer); !p.empty())
    throw InputError(path, "refusing to write a bake file: " + p);

  // Header section: fixed fields, strings, zero padding up to the payload alignment.
  ByteWriter w;
  w.raw(kBakeMagic, kBakeMagicBytes);
  w.u32(kBakeVersion);
  w.u32(0);  // header section size H, patched below
  w.u64(bake_payload_bytes(h));
  w.u64(h.seed);
  w.u64(h.mesh_checksum);
  for (std::uint32_t v :
       {static_cast<std::uint32_t>(h.kind), h.vertices, h.triangles, h.channels, h.light_order,
        h.exit_order, h.rows(), h.cols(), h.rays, h.bounces, std::uint32_t{h.shadows}})
    w.u32(v);
  w.string(h.material);
  w.string(h.projection);
  w.string(h.options_json);
  w.zeros((kPayloadAlign - (w.size() + kCrcBytes) % kPayloadAlign) % kPayloadAlign);
  const auto header_bytes = static_cast<std::uint32_t>(w.size() - kPrefixBytes);
  for (std::size_t i = 0; i < 4; ++i)
    w.bytes()[kHeaderSizeOffset + i] = static_cast<unsigned char>(header_bytes >> (8 * i));
  w.u32(crc_update(0, w.bytes().data(), w.size()));
  PRT_CHECK(w.size() % kPayloadAlign == 0);

  // Payload, written straight from memory, then its CRC.
  const std::pair<const void*, std::uint64_t> arrays[] = {
      {floats(file.mesh.positions), 12 * std::uint64_t{h.vertices}},
      {floats(file.mesh.normals), 12 * std::uint64_t{h.vertices}},
      {floats(file.mesh.tangents), 12 * std::uint64_t{h.vertices}},
      {floats(file.mesh.bitangents), 12 * std::uint64_t{h.vertices}},
      {indices(file.mesh.triangles), kBytesPerTriangle * h.triangles},
      {file.transfer.data(), sizeof(float) * file.transfer.size()}};
  AtomicFile out(path);
  out.write(w.bytes().data(), w.size());
  std::uint32_t crc = 0;
  for (const auto& [data, size] : arrays) {
    out.write(data, size);
    crc = crc_update(crc, data, size);
  }
  ByteWriter trailer;
  trailer.u32(crc);
  out.write(trailer.bytes().data(), trailer.size());
  out.commit();
}

BakeFile read_bake(const std::string& path) {
  ReadOnlyFd fd(path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0)
    throw InputError(path, "cannot stat: " + system_error_text(errno));
  if (S_ISDIR(st.st_mode)) throw InputError(path, "is a directory, not a .prtb bake file");
  if (!S_ISREG(st.st_mode)) throw InputError(path, "not a regular file");
  const auto size = static_cast<std::uint64_t>(st.st_size);

  // Prefix: magic, version, header size.
  std::vector<unsigned char> head(
      static_cast<std::size_t>(std::min<std::uint64_t>(size, kPrefixBytes)));
  read_exact(path, fd, head.data(), head.size(), 0);
  if (size == 0)
    throw InputError(path, "empty file (0 bytes): a truncated or missing .prtb bake file");
  const std::size_t magic_seen = std::min(head.size(), kBakeMagicBytes);
  if (std::memcmp(head.data(), kBakeMagic, magic_seen) != 0)
    throw InputError(path, "not a .prtb bake file (it starts " +
                               first_bytes_hex(head.data(), magic_seen) + ", not \"PRTBAKE\\0\")");
  if (size < kBakeMagicBytes)
    throw InputError(path, "truncated .prtb file: " + bytes_text(size) + ", inside the " +
                               std::to_string(kBakeMagicBytes) + "-byte magic");
  if (size < kPrefixBytes)
    throw InputError(path, "truncated .prtb file: " + bytes_text(size) + ", inside the " +
                               std::to_string(kPrefixBytes) +
                               "-byte prefix (magic, version, header size)");
  const std::uint32_t version = load_u32(head.data() + kVersionOffset);
  if (version != kBakeVersion)
    throw InputError(path, "unsupported .prtb version " + std::to_string(version) +
                               " (this build reads version " + std::to_string(kBakeVersion) +
                               (version > kBakeVersion ? "; written by a newer prt?)" : ")"));
  const std::uint32_t header_bytes = load_u32(head.data() + kHeaderSizeOffset);
  if (header_bytes < kMinHeaderBytes || header_bytes > kMaxHeaderBytes ||
      (kPrefixBytes + header_bytes + kCrcBytes) % kPayloadAlign != 0)
    throw InputError(path, "corrupted .prtb file: header size " + std::to_string(header_bytes) +
                               " is impossible (at least " + std::to_string(kMinHeaderBytes) +
                               ", at most " + std::to_string(kMaxHeaderBytes) +
                               ", and aligning the payload to " + std::to_string(kPayloadAlign) +
                               " bytes)");
  const std::uint64_t payload_offset = kPrefixBytes + header_bytes + kCrcBytes;
  if (size < payload_offset)
    throw InputError(
        path, "truncated .prtb file inside the header: expected at least " +
                  bytes_text(payload_offset) + " (the " + std::to_string(header_bytes) +
                  "-byte header section and its checksum), the file has " + bytes_text(size));

  // Header section and its checksum (over the prefix too).
  std::vector<unsigned char> section(header_bytes + kCrcBytes);
  read_exact(path, fd, section.data(), section.size(), kPrefixBytes);
  const std::uint32_t stored_header_crc = load_u32(section.data() + header_bytes);
  section.resize(header_bytes);
  const std::uint32_t header_crc =
      crc_update(crc_update(0, head.data(), kPrefixBytes), section.data(), section.size());
  if (header_crc != stored_header_crc)
    throw InputError(path, "corrupted .prtb file: header checksum mismatch (stored " +
                               hex32(stored_header_crc) + ", computed " + hex32(header_crc) + ")");

  BakeFile f;
  BakeHeader& h = f.header;
  h.version = version;
  ByteReader r(path, section);
  const std::uint64_t payload_bytes = r.u64();
  h.seed = r.u64();
  h.mesh_checksum = r.u64();
  h.kind = static_cast<TransferKind>(r.u32());
  h.vertices = r.u32();
  h.triangles = r.u32();
  h.channels = r.u32();
  h.light_order = r.u32();
  h.exit_order = r.u32();
  const std::uint32_t rows = r.u32(), cols = r.u32();
  h.rays = r.u32();
  h.bounces = r.u32();
  const std::uint32_t shadows = r.u32();
  h.material = r.string("the material");
  h.projection = r.string("the projection");
  h.options_json = r.string("the options");
  if (r.remaining() >= kPayloadAlign)
    r.fail(std::to_string(r.remaining()) + " unexpected bytes after the strings");
  for (std::size_t i = r.pos(); i < section.size(); ++i)
    if (section[i] != 0) r.fail("nonzero padding byte at " + std::to_string(kPrefixBytes + i));
  if (shadows > 1) r.fail("shadows is " + std::to_string(shadows) + ", not 0 or 1");
  h.shadows = shadows != 0;
  if (const std::string p = header_problem(h); !p.empty()) r.fail(p);
  if (rows != h.rows() || cols != h.cols())
    r.fail("a " + std::string(to_string(h.kind)) + " bake of light order " +
           std::to_string(h.light_order) + " and exit order " + std::to_string(h.exit_order) +
           " has " + std::to_string(h.rows()) + " x " + std::to_string(h.cols()) +
           " matrices, the header says " + std::to_string(rows) + " x " + std::to_string(cols));
  if (payload_bytes != bake_payload_bytes(h))
    r.fail("payload size " + std::to_string(payload_bytes) + " disagrees with the " +
           std::to_string(bake_payload_bytes(h)) + " bytes the counts need");

  // Payload: sizes first (so that a corrupted count never allocates more than the file holds).
  const std::uint64_t payload_end = payload_offset + payload_bytes;
  const std::uint64_t expected = payload_end + kCrcBytes;
  if (size < expected)
    throw InputError(path, std::string("truncated .prtb file inside the ") +
                               (size < payload_end ? "payload" : "payload checksum") +
                               ": expected " + bytes_text(expected) + ", the file has " +
                               bytes_text(size) + " (the payload of " + bytes_text(payload_bytes) +
                               " starts at byte " + std::to_string(payload_offset) + ")");
  if (size > expected)
    throw InputError(path, "corrupted .prtb file: expected " + bytes_text(expected) +
                               ", the file has " + bytes_text(size) + " (" +
                               std::to_string(size - expected) +
                               " unexpected bytes after the payload checksum)");
  Mesh& m = f.mesh;
  m.positions.resize(h.vertices);
  m.normals.resize(h.vertices);
  m.tangents.resize(h.vertices);
  m.bitangents.resize(h.vertices);
  m.triangles.resize(h.triangles);
  f.transfer.resize(transfer_count(h));
  const std::pair<void*, std::uint64_t> arrays[] = {
      {m.positions.data(), 12 * std::uint64_t{h.vertices}},
      {m.normals.data(), 12 * std::uint64_t{h.vertices}},
      {m.tangents.data(), 12 * std::uint64_t{h.vertices}},
      {m.bitangents.data(), 12 * std::uint64_t{h.vertices}},
      {m.triangles.data(), kBytesPerTriangle * h.triangles},
      {f.transfer.data(), sizeof(float) * f.transfer.size()}};
  std::uint64_t offset = payload_offset;
  std::uint32_t crc = 0;
  for (const auto& [data, bytes] : arrays) {
    read_exact(path, fd, data, bytes, offset);
    crc = crc_update(crc, data, bytes);
    offset += bytes;
  }
  unsigned char stored[kCrcBytes];
  read_exact(path, fd, stored, kCrcBytes, offset);
  if (crc != load_u32(stored))
    throw InputError(path, "corrupted .prtb file: payload checksum mismatch (stored " +
                               hex32(load_u32(stored)) + ", computed " + hex32(crc) + ")");

  // Values: the checksums prove the bytes are what was written, these prove it was valid.
  if (const std::string p = mesh_problem(m); !p.empty())
    throw InputError(path, "invalid .prtb payload: " + p);
  if (const std::string p = transfer_problem(h, f.transfer); !p.empty())
    throw InputError(path, "invalid .prtb payload: " + p);
  const std::uint64_t checksum = mesh_checksum(m);
  if (checksum != h.mesh_checksum)
    throw InputError(path, "inconsistent .prtb file: the header's mesh checksum " +
                               hex64(h.mesh_checksum) + " is not that of the stored mesh (" +
                               hex64(checksum) + ")");
  return f;
}

std::vector<NpyExport> export_npy(const BakeFile& file, const std::string& dir) {
  check_consistent("export_npy", file);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError(dir, "cannot create directory: " + ec.message());
  if (!std::filesystem::is_directory(dir, ec)) throw InputError(dir, "not a directory");
  const BakeHeader& h = file.header;
  const std::size_t v = h.vertices, t = h.triangles;
  const auto in_dir = [&](const char* name) {
    return (std::filesystem::path(dir) / name).string();
  };
  std::vector<NpyExport> written;
  const std::pair<const char*, const std::vector<Eigen::Vector3f>*> vectors[] = {
      {"positions.npy", &file.mesh.positions},
      {"normals.npy", &file.mesh.normals},
      {"tangents.npy", &file.mesh.tangents},
      {"bitangents.npy", &file.mesh.bitangents}};
  for (const auto& [name, data] : vectors) {
    written.push_back({in_dir(name), npy::kFloat32, {v, 3}});
    npy::write_f32(written.back().path, floats(*data), written.back().shape);
  }
  written.push_back({in_dir("indices.npy"), npy::kUint32, {t, 3}});
  npy::write_u32(written.back().path, indices(file.mesh.triangles), written.back().shape);
  written.push_back({in_dir("transfer.npy"), npy::kFloat32, {v, h.channels, h.rows(), h.cols()}});
  npy::write_f32(written.back().path, file.transfer.data(), written.back().shape);
  return written;
}

TransferStats transfer_stats(const BakeFile& file) {
  const BakeHeader& h = file.header;
  if (const std::string p = header_problem(h); !p.empty())
    throw InternalError("transfer_stats: invalid header: " + p);
  if (file.transfer.size() != transfer_count(h))
    throw InternalError("transfer_stats: " + std::to_string(file.transfer.size()) +
                        " transfer values, the header needs " + std::to_string(transfer_count(h)));
  TransferStats s;
  s.values = file.transfer.size();
  s.coeff0_mean.assign(h.channels, 0.0);
  if (s.values == 0) return s;
  const std::size_t block = std::size_t{h.rows()} * h.cols();  // one channel of one vertex
  double sum = 0, sum_sq = 0;
  s.min = s.max = file.transfer[0];
  for (std::size_t v = 0; v < h.vertices; ++v) {
    bool all_zero = true;
    for (std::size_t c = 0; c < h.channels; ++c) {
      const float* x = file.transfer.data() + (v * h.channels + c) * block;
      s.coeff0_mean[c] += x[0];
      for (std::size_t i = 0; i < block; ++i) {
        const double value = x[i];
        sum += value;
        sum_sq += value * value;
        s.min = std::min(s.min, value);
        s.max = std::max(s.max, value);
        all_zero &= x[i] == 0.0f;
      }
    }
    s.zero_vertices += all_zero;
  }
  for (double& c : s.coeff0_mean) c /= h.vertices;
  s.mean = sum / static_cast<double>(s.values);
  s.rms = std::sqrt(sum_sq / static_cast<double>(s.values));
  return s;
}

}  // namespace prt
