#include "host/io/binary_format.h"

#include <sys/stat.h>
#include <zlib.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>
#include <utility>

#include "host/io/atomic_file.h"
#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/io/npy.h"
#include "host/core/sh.h"

namespace prt {
namespace {

// FNV-1a 64 parameters (Fowler, Noll, Vo: http://www.isthe.com/chongo/tech/comp/fnv/).
constexpr std::uint64_t kFnvOffsetBasis = 0xcbf29ce484222325ull;
constexpr std::uint64_t kFnvPrime = 0x100000001b3ull;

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

}  // namespace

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

}  // namespace prt

namespace prt::binfmt {

// ---- Text -------------------------------------------------------------------------------------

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

std::string bytes_text(std::uint64_t n) { return std::to_string(n) + " bytes"; }

std::string vertex_text(std::size_t v) { return "vertex " + std::to_string(v); }

std::string first_bytes_hex(const unsigned char* p, std::size_t n) {
  std::string out;
  char byte[4];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(byte, sizeof byte, i ? " %02x" : "%02x", p[i]);
    out += byte;
  }
  return out;
}

// ---- Bytes ------------------------------------------------------------------------------------

std::uint32_t crc_update(std::uint32_t crc, const void* data, std::size_t size) {
  if (size == 0) return crc;
  return static_cast<std::uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

std::uint32_t crc_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t bytes_b) {
  static_assert(sizeof(z_off_t) >= sizeof(std::uint64_t), "z_off_t must hold a 64-bit length");
  return static_cast<std::uint32_t>(crc32_combine(crc_a, crc_b, static_cast<z_off_t>(bytes_b)));
}

std::uint32_t load_u32(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

std::uint64_t load_u64(const unsigned char* p) {
  return std::uint64_t{load_u32(p)} | std::uint64_t{load_u32(p + 4)} << 32;
}

void ByteWriter::u32(std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes_.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

void ByteWriter::u64(std::uint64_t v) {
  for (int i = 0; i < 8; ++i) bytes_.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

void ByteWriter::raw(const void* data, std::size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  bytes_.insert(bytes_.end(), p, p + size);
}

void ByteWriter::string(const std::string& s) {
  u32(static_cast<std::uint32_t>(s.size()));
  raw(s.data(), s.size());
}

void ByteWriter::zeros(std::size_t n) { bytes_.insert(bytes_.end(), n, 0); }

ByteReader::ByteReader(const std::string& path, const std::vector<unsigned char>& bytes,
                       std::string prefix)
    : path_(path), bytes_(bytes), prefix_(std::move(prefix)) {}

std::uint32_t ByteReader::u32() {
  need(4, "a 4-byte field");
  const std::uint32_t v = load_u32(bytes_.data() + pos_);
  pos_ += 4;
  return v;
}

std::uint64_t ByteReader::u64() {
  need(8, "an 8-byte field");
  const std::uint64_t v = load_u64(bytes_.data() + pos_);
  pos_ += 8;
  return v;
}

std::string ByteReader::string(const char* name) {
  const std::uint32_t n = u32();
  if (n > kMaxBakeStringBytes)
    fail(std::string(name) + " is " + std::to_string(n) + " bytes long, more than the " +
         std::to_string(kMaxBakeStringBytes) + " allowed");
  need(n, name);
  std::string s(reinterpret_cast<const char*>(bytes_.data() + pos_), n);
  pos_ += n;
  return s;
}

void ByteReader::padding() {
  if (remaining() >= kPayloadAlign)
    fail(std::to_string(remaining()) + " unexpected bytes after the strings");
  for (std::size_t i = pos_; i < bytes_.size(); ++i)
    if (bytes_[i] != 0) fail("nonzero padding byte at " + std::to_string(kPrefixBytes + i));
  pos_ = bytes_.size();
}

void ByteReader::fail(const std::string& problem) const {
  throw InputError(path_, prefix_ + problem);
}

void ByteReader::need(std::size_t n, const std::string& what) const {
  if (remaining() < n)
    fail(what + " at byte " + std::to_string(kPrefixBytes + pos_) + " runs past the end of the " +
         std::to_string(bytes_.size()) + "-byte header section");
}

// ---- Writing ----------------------------------------------------------------------------------

ByteWriter begin_header(const Format& format) {
  ByteWriter w;
  w.raw(format.magic, kMagicBytes);
  w.u32(format.version);
  w.u32(0);  // header section size H, patched by end_header
  return w;
}

void end_header(ByteWriter& w) {
  w.zeros((kPayloadAlign - (w.size() + kCrcBytes) % kPayloadAlign) % kPayloadAlign);
  PRT_CHECK(w.size() - kPrefixBytes <= std::numeric_limits<std::uint32_t>::max());
  const auto header_bytes = static_cast<std::uint32_t>(w.size() - kPrefixBytes);
  for (std::size_t i = 0; i < 4; ++i)
    w.bytes()[kHeaderSizeOffset + i] = static_cast<unsigned char>(header_bytes >> (8 * i));
  w.u32(crc_update(0, w.bytes().data(), w.size()));
  PRT_CHECK(w.size() % kPayloadAlign == 0);
}

void write_file(const std::string& path, const ByteWriter& header,
                std::span<const ConstBlock> payload, std::uint64_t payload_bytes) {
  std::uint64_t total = 0;
  for (const ConstBlock& b : payload) total += b.bytes;
  PRT_CHECK(total == payload_bytes);
  const std::vector<unsigned char>& head = header.bytes();
  AtomicFile out(path);
  out.write(head.data(), head.size());
  std::uint32_t crc = 0;
  for (const auto& [data, size] : payload) {
    out.write(data, size);
    crc = crc_update(crc, data, size);
  }
  ByteWriter trailer;
  trailer.u32(crc);
  out.write(trailer.bytes().data(), trailer.size());
  out.commit();
}

namespace {

// read_payload's buffer for a block it does not keep.
constexpr std::uint64_t kSkipChunkBytes = std::uint64_t{4} << 20;

// The five mesh blocks of a Mesh (B = ConstBlock) or a mutable one (B = Block).
template <class B, class M>
std::vector<B> blocks_of(M& mesh, std::uint64_t vertices, std::uint64_t triangles) {
  const auto first = [](auto& v) { return v.empty() ? nullptr : v.front().data(); };
  return {{first(mesh.positions), kBytesPerVector * vertices},
          {first(mesh.normals), kBytesPerVector * vertices},
          {first(mesh.tangents), kBytesPerVector * vertices},
          {first(mesh.bitangents), kBytesPerVector * vertices},
          {first(mesh.triangles), kBytesPerTriangle * triangles}};
}

}  // namespace

std::vector<ConstBlock> mesh_blocks(const Mesh& mesh, std::uint64_t vertices,
                                    std::uint64_t triangles) {
  return blocks_of<ConstBlock>(mesh, vertices, triangles);
}

// ---- Reading ----------------------------------------------------------------------------------

void read_exact(const std::string& path, const Format& format, const ReadOnlyFd& fd, void* out,
                std::size_t size, std::uint64_t offset) {
  const std::size_t got = fd.read_at(out, size, offset);
  if (got != size)
    throw InputError(path, std::string("truncated ") + format.extension +
                               " file: it shrank while it was read (at byte " +
                               std::to_string(offset + got) + ")");
}

HeaderSection read_header_section(const std::string& path, const ReadOnlyFd& fd,
                                  const Format& format) {
  const std::string ext = format.extension, noun = format.noun;
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0)
    throw InputError(path, "cannot stat: " + system_error_text(errno));
  if (S_ISDIR(st.st_mode)) throw InputError(path, "is a directory, not a " + noun);
  if (!S_ISREG(st.st_mode)) throw InputError(path, "not a regular file");
  HeaderSection s;
  const std::uint64_t size = s.file_size = static_cast<std::uint64_t>(st.st_size);

  // Prefix: magic, version, header size.
  std::vector<unsigned char> head(
      static_cast<std::size_t>(std::min<std::uint64_t>(size, kPrefixBytes)));
  read_exact(path, format, fd, head.data(), head.size(), 0);
  if (size == 0) throw InputError(path, "empty file (0 bytes): a truncated or missing " + noun);
  const std::size_t magic_seen = std::min(head.size(), kMagicBytes);
  if (std::memcmp(head.data(), format.magic, magic_seen) != 0) {
    if (format.foreign_magic != nullptr && magic_seen == kMagicBytes &&
        std::memcmp(head.data(), format.foreign_magic, kMagicBytes) == 0)
      throw InputError(path, format.foreign_problem);
    throw InputError(path, "not a " + noun + " (it starts " +
                               first_bytes_hex(head.data(), magic_seen) + ", not \"" +
                               format.magic + "\\0\")");
  }
  if (size < kMagicBytes)
    throw InputError(path, "truncated " + ext + " file: " + bytes_text(size) + ", inside the " +
                               std::to_string(kMagicBytes) + "-byte magic");
  if (size < kPrefixBytes)
    throw InputError(path, "truncated " + ext + " file: " + bytes_text(size) + ", inside the " +
                               std::to_string(kPrefixBytes) +
                               "-byte prefix (magic, version, header size)");
  s.version = load_u32(head.data() + kVersionOffset);
  if (s.version < format.oldest_version || s.version > format.version)
    throw InputError(path, "unsupported " + ext + " version " + std::to_string(s.version) +
                               " (this build reads versions " +
                               std::to_string(format.oldest_version) + " to " +
                               std::to_string(format.version) +
                               (s.version > format.version ? "; written by a newer prt?)" : ")"));
  const std::uint32_t header_bytes = load_u32(head.data() + kHeaderSizeOffset);
  if (header_bytes < format.min_header_bytes || header_bytes > format.max_header_bytes ||
      (kPrefixBytes + header_bytes + kCrcBytes) % kPayloadAlign != 0)
    throw InputError(
        path, "corrupted " + ext + " file: header size " + std::to_string(header_bytes) +
                  " is impossible (at least " + std::to_string(format.min_header_bytes) +
                  ", at most " + std::to_string(format.max_header_bytes) +
                  ", and aligning the payload to " + std::to_string(kPayloadAlign) + " bytes)");
  s.payload_offset = kPrefixBytes + header_bytes + kCrcBytes;
  if (size < s.payload_offset)
    throw InputError(
        path, "truncated " + ext + " file inside the header: expected at least " +
                  bytes_text(s.payload_offset) + " (the " + std::to_string(header_bytes) +
                  "-byte header section and its checksum), the file has " + bytes_text(size));

  // Header section and its checksum (over the prefix too).
  s.bytes.resize(std::size_t{header_bytes} + kCrcBytes);
  read_exact(path, format, fd, s.bytes.data(), s.bytes.size(), kPrefixBytes);
  const std::uint32_t stored_crc = load_u32(s.bytes.data() + header_bytes);
  s.bytes.resize(header_bytes);
  const std::uint32_t crc =
      crc_update(crc_update(0, head.data(), kPrefixBytes), s.bytes.data(), s.bytes.size());
  if (crc != stored_crc)
    throw InputError(path, "corrupted " + ext + " file: header checksum mismatch (stored " +
                               hex32(stored_crc) + ", computed " + hex32(crc) + ")");
  return s;
}

void check_file_size(const std::string& path, const Format& format, const HeaderSection& section,
                     std::uint64_t payload_bytes) {
  const std::string ext = format.extension;
  const std::uint64_t size = section.file_size, payload_offset = section.payload_offset;
  const std::uint64_t payload_end = payload_offset + payload_bytes;
  const std::uint64_t expected = payload_end + kCrcBytes;
  if (size < expected)
    throw InputError(path, "truncated " + ext + " file inside the " +
                               (size < payload_end ? "payload" : "payload checksum") +
                               ": expected " + bytes_text(expected) + ", the file has " +
                               bytes_text(size) + " (the payload of " + bytes_text(payload_bytes) +
                               " starts at byte " + std::to_string(payload_offset) + ")");
  if (size > expected)
    throw InputError(path, "corrupted " + ext + " file: expected " + bytes_text(expected) +
                               ", the file has " + bytes_text(size) + " (" +
                               std::to_string(size - expected) +
                               " unexpected bytes after the payload checksum)");
}

std::vector<Block> resize_mesh(Mesh& mesh, std::uint32_t vertices, std::uint32_t triangles) {
  for (std::vector<Eigen::Vector3f>* v :
       {&mesh.positions, &mesh.normals, &mesh.tangents, &mesh.bitangents})
    v->resize(vertices);
  mesh.triangles.resize(triangles);
  return blocks_of<Block>(mesh, vertices, triangles);
}

void read_payload(const std::string& path, const Format& format, const ReadOnlyFd& fd,
                  const HeaderSection& section, std::span<const Block> payload) {
  std::uint64_t offset = section.payload_offset;
  std::uint32_t crc = 0;
  std::vector<unsigned char> skip;  // the bounded buffer of the blocks not kept
  for (const auto& [data, bytes] : payload) {
    if (data == nullptr && bytes > 0) {
      skip.resize(static_cast<std::size_t>(std::min<std::uint64_t>(bytes, kSkipChunkBytes)));
      for (std::uint64_t done = 0; done < bytes;) {
        const std::uint64_t n = std::min<std::uint64_t>(bytes - done, skip.size());
        read_exact(path, format, fd, skip.data(), n, offset + done);
        crc = crc_update(crc, skip.data(), n);
        done += n;
      }
    } else {
      read_exact(path, format, fd, data, bytes, offset);
      crc = crc_update(crc, data, bytes);
    }
    offset += bytes;
  }
  unsigned char stored[kCrcBytes];
  read_exact(path, format, fd, stored, kCrcBytes, offset);
  if (crc != load_u32(stored))
    throw InputError(path, std::string("corrupted ") + format.extension +
                               " file: payload checksum mismatch (stored " +
                               hex32(load_u32(stored)) + ", computed " + hex32(crc) + ")");
}

// ---- NumPy export ---------------------------------------------------------------------------

std::string path_in(const std::string& dir, const char* name) {
  return (std::filesystem::path(dir) / name).string();
}

std::vector<NpyArray> mesh_npy_arrays(const Mesh& mesh, std::size_t vertices,
                                      std::size_t triangles) {
  std::vector<NpyArray> arrays;
  const std::pair<const char*, const std::vector<Eigen::Vector3f>*> vectors[] = {
      {"positions.npy", &mesh.positions},
      {"normals.npy", &mesh.normals},
      {"tangents.npy", &mesh.tangents},
      {"bitangents.npy", &mesh.bitangents}};
  for (const auto& [name, data] : vectors)
    arrays.push_back(
        {name, npy::kFloat32, {vertices, 3}, data->empty() ? nullptr : data->front().data()});
  arrays.push_back({"indices.npy", npy::kUint32, {triangles, 3},
                    mesh.triangles.empty() ? nullptr : mesh.triangles.front().data()});
  return arrays;
}

std::vector<NpyExport> write_npy_arrays(const std::vector<NpyArray>& arrays,
                                        const std::string& dir) {
  std::vector<NpyExport> written;
  for (const NpyArray& a : arrays) {
    written.push_back({path_in(dir, a.name.c_str()), a.dtype, a.shape});
    npy::write(written.back().path, a.dtype, a.data, a.shape);
  }
  return written;
}

std::vector<NpyExport> export_mesh_npy(const Mesh& mesh, std::size_t vertices,
                                       std::size_t triangles, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError(dir, "cannot create directory: " + ec.message());
  if (!std::filesystem::is_directory(dir, ec)) throw InputError(dir, "not a directory");
  return write_npy_arrays(mesh_npy_arrays(mesh, vertices, triangles), dir);
}

// ---- Validation -------------------------------------------------------------------------------

bool finite(const Eigen::Vector3f& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

std::string mesh_problem(const Mesh& m) {
  const std::size_t n = m.positions.size();
  for (std::size_t v = 0; v < n; ++v)
    if (!finite(m.positions[v])) return "the position of " + vertex_text(v) + " is not finite";
  for (std::size_t t = 0; t < m.triangles.size(); ++t)
    for (std::uint32_t i : m.triangles[t])
      if (i >= n)
        return "triangle " + std::to_string(t) + " has vertex index " + std::to_string(i) +
               ", not below the " + std::to_string(n) + " vertices";
  if (!m.albedo.empty() && m.albedo.size() != n)
    return "the albedo has " + std::to_string(m.albedo.size()) + " entries for " +
           std::to_string(n) + " vertices";
  for (std::size_t v = 0; v < m.albedo.size(); ++v)
    if (!finite(m.albedo[v]) || m.albedo[v].minCoeff() < 0 || m.albedo[v].maxCoeff() > 1)
      return "the albedo of " + vertex_text(v) + " is not finite or not in [0, 1]";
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

std::string mesh_size_problem(const Mesh& mesh, std::uint32_t vertices, std::uint32_t triangles) {
  if (mesh.positions.size() == vertices && mesh.triangles.size() == triangles) return "";
  return "the header says " + std::to_string(vertices) + " vertices and " +
         std::to_string(triangles) + " triangles, the mesh has " +
         std::to_string(mesh.positions.size()) + " and " + std::to_string(mesh.triangles.size());
}

std::string mesh_checksum_problem(std::uint64_t header_checksum, std::uint64_t actual) {
  if (header_checksum == actual) return "";
  return "header mesh_checksum " + hex64(header_checksum) + " is not the mesh's " + hex64(actual);
}

void check_mesh_checksum(const std::string& path, const Format& format, const Mesh& mesh,
                         std::uint64_t stored) {
  const std::uint64_t checksum = mesh_checksum(mesh);
  if (checksum != stored)
    throw InputError(path, std::string("inconsistent ") + format.extension +
                               " file: the header's mesh checksum " + hex64(stored) +
                               " is not that of the stored mesh (" + hex64(checksum) + ")");
}

// ---- The bake fields ----------------------------------------------------------------------------

bool known_kind(TransferKind kind) {
  return kind == TransferKind::Diffuse || kind == TransferKind::Exit ||
         kind == TransferKind::Incident;
}

std::string scene_fields_problem(std::uint32_t vertices, std::uint32_t triangles,
                                 std::uint32_t rays, std::uint32_t bounces,
                                 const std::string& material, const std::string& projection) {
  if (vertices > 0 && triangles == 0)
    return "a mesh of " + std::to_string(vertices) + " vertices and no triangles";
  if (rays < 1 || rays > kStoredMaxRays)
    return "rays is " + std::to_string(rays) + ", not in [1, " + std::to_string(kStoredMaxRays) +
           "]";
  if (bounces > kStoredMaxBounces)
    return "bounces is " + std::to_string(bounces) + ", more than " +
           std::to_string(kStoredMaxBounces);
  try {
    (void)parse_material(material, Eigen::Vector3f::Ones());
  } catch (const InputError& e) {
    return "the material '" + material + "' does not parse (" + e.problem() + ")";
  }
  try {
    (void)parse_projection(projection);
  } catch (const InputError& e) {
    return "the projection '" + projection + "' does not parse (" + e.problem() + ")";
  }
  return "";
}

std::string transfer_fields_problem(TransferKind kind, std::uint32_t channels,
                                    std::uint32_t light_order, std::uint32_t exit_order) {
  const auto max_order = static_cast<std::uint32_t>(sh::kMaxOrder);
  if (!known_kind(kind))
    return "unknown transfer kind " + std::to_string(static_cast<std::uint32_t>(kind)) +
           " (0 diffuse, 1 exit, 2 incident)";
  if (channels != 1 && channels != 3)
    return "channels is " + std::to_string(channels) + ", not 1 or 3";
  if (light_order < 1 || light_order > max_order)
    return "light order " + std::to_string(light_order) + " is outside [1, " +
           std::to_string(max_order) + "]";
  if (kind == TransferKind::Exit && (exit_order < 1 || exit_order > max_order))
    return "exit order " + std::to_string(exit_order) + " of an exit bake is outside [1, " +
           std::to_string(max_order) + "]";
  if (kind != TransferKind::Exit && exit_order != 0)
    return "exit order " + std::to_string(exit_order) + " of a " + to_string(kind) +
           " bake must be 0";
  return "";
}

std::uint32_t transfer_rows(TransferKind kind, std::uint32_t light_order, std::uint32_t exit_order,
                            const char* who) {
  switch (kind) {
    case TransferKind::Diffuse: return 1;
    case TransferKind::Exit: return exit_order * exit_order;
    case TransferKind::Incident: return light_order * light_order;
  }
  throw InternalError(std::string(who) + ": unknown transfer kind " +
                      std::to_string(static_cast<std::uint32_t>(kind)));
}

std::uint32_t up_code(char up) {
  switch (up) {
    case 'x': return 0;
    case 'y': return 1;
    case 'z': return 2;
  }
  throw InternalError("up_code: " + up_problem(up));
}

char up_axis(std::uint32_t code) {
  constexpr char kAxes[kUpAxisCodes] = {'x', 'y', 'z'};
  return code < kUpAxisCodes ? kAxes[code] : '\0';
}

std::string up_problem(char up) {
  if (valid_up_axis(up)) return "";
  const auto code = static_cast<unsigned char>(up);
  return "up axis " + (std::isgraph(code) ? "'" + std::string(1, up) + "' " : std::string()) +
         "(code " + std::to_string(code) + ") is not x, y or z";
}

ConstBlock albedo_block(const Mesh& mesh) {
  return {mesh.albedo.data(), kBytesPerVector * mesh.albedo.size()};
}

Block resize_albedo(Mesh& mesh, bool present, std::uint32_t vertices) {
  mesh.albedo.assign(present ? vertices : 0, Eigen::Vector3f::Zero());
  return {mesh.albedo.data(), kBytesPerVector * mesh.albedo.size()};
}

bool read_albedo_flag(ByteReader& r, std::uint32_t version, std::uint32_t first_version) {
  if (version < first_version) return false;
  const std::uint32_t flag = r.u32();
  if (flag > 1) r.fail("albedo is " + std::to_string(flag) + ", not 0 or 1");
  return flag == 1;
}

char read_up(ByteReader& r, std::uint32_t version) {
  constexpr std::uint32_t kFirstVersionWithUp = 2;
  if (version < kFirstVersionWithUp) return 'z';
  const std::uint32_t code = r.u32();
  const char up = up_axis(code);
  if (up == '\0') r.fail("up axis " + std::to_string(code) + " is not 0 (x), 1 (y) or 2 (z)");
  return up;
}

std::string strings_problem(std::span<const NamedString> strings) {
  for (const auto& [name, s] : strings) {
    if (s->size() > kMaxBakeStringBytes)
      return std::string(name) + " is " + std::to_string(s->size()) + " bytes, more than the " +
             std::to_string(kMaxBakeStringBytes) + " allowed";
    if (s->find('\0') != std::string::npos) return std::string(name) + " contains a NUL byte";
  }
  return "";
}

}  // namespace prt::binfmt
