#include "host/io/bake_file.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <memory>

#include "host/io/atomic_file.h"
#include "host/io/binary_format.h"
#include "host/core/error.h"
#include "host/io/npy.h"

namespace prt {

using namespace binfmt;

namespace {

// ---- Layout (docs/file-formats.md has the table; the frame is host/io/binary_format.h's) --------

// Fixed fields of the header section: 3 uint64 (payload size, seed, mesh checksum) and 13 uint32
// (kind, vertices, triangles, channels, light order, exit order, rows, cols, rays, bounces,
// shadows, up, albedo), then three uint32 string lengths. Version 2 has no albedo field (12
// uint32), version 1 not the up field either (11 uint32).
constexpr std::size_t kFixedHeaderBytes = 3 * 8 + 13 * 4;
constexpr std::size_t kFixedHeaderBytesV1 = kFixedHeaderBytes - 2 * 4;
constexpr std::size_t kStringCount = 3;

static_assert(kBakeMagicBytes == kMagicBytes);
constexpr Format kFormat{".prtb",
                         ".prtb bake file",
                         kBakeMagic,
                         kBakeVersion,
                         kOldestBakeVersion,
                         min_header_bytes(kFixedHeaderBytesV1, kStringCount),
                         max_header_bytes(kFixedHeaderBytes, kStringCount),
                         nullptr,
                         nullptr};

// ---- Validation shared by the writer (InternalError) and the reader (InputError) ------------

// The first problem of a header, or "" when it is valid (see BakeHeader in bake_file.h).
std::string header_problem(const BakeHeader& h) {
  if (std::string p = transfer_fields_problem(h.kind, h.channels, h.light_order, h.exit_order);
      !p.empty())
    return p;
  if (std::string p = up_problem(h.up); !p.empty()) return p;
  const NamedString strings[] = {
      {"material", &h.material}, {"projection", &h.projection}, {"options", &h.options_json}};
  return strings_problem(strings);
}

// The count of non-finite values among the n transfer values at x, which are values
// [offset, offset + n) of the file's transfer, and where the first is, or "" when all are finite.
std::string transfer_problem(const BakeHeader& h, const float* x, std::size_t n,
                             std::size_t offset) {
  std::size_t bad = 0, first = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) {
      if (bad++ == 0) first = offset + i;
    }
  if (bad == 0) return "";
  const std::size_t cols = h.cols(), rows = h.rows();
  const std::size_t col = first % cols, row = first / cols % rows;
  const std::size_t channel = first / cols / rows % h.channels,
                    vertex = first / cols / rows / h.channels;
  return std::to_string(bad) + " of " + std::to_string(n) +
         " transfer values are NaN or infinite (the first at vertex " + std::to_string(vertex) +
         ", channel " + std::to_string(channel) + ", row " + std::to_string(row) + ", col " +
         std::to_string(col) + ")";
}
std::string transfer_problem(const BakeHeader& h, const std::vector<float>& transfer) {
  return transfer_problem(h, transfer.data(), transfer.size(), 0);
}

std::uint64_t transfer_count(const BakeHeader& h) {
  return std::uint64_t{h.vertices} * h.channels * h.rows() * h.cols();
}

// Checks what write_bake and export_npy need of an in-memory BakeFile (its transfer too unless
// `with_transfer` is false: a streamed file's arrives later); InternalError otherwise.
void check_consistent(const char* who, const BakeFile& f, bool with_transfer = true) {
  const std::string problem = header_problem(f.header);
  if (!problem.empty()) throw InternalError(std::string(who) + ": invalid header: " + problem);
  if (const std::string p = mesh_size_problem(f.mesh, f.header.vertices, f.header.triangles);
      !p.empty())
    throw InternalError(std::string(who) + ": " + p);
  if (!f.mesh.has_frames() && !f.mesh.positions.empty())
    throw InternalError(std::string(who) +
                        ": the mesh has no normals, tangents and bitangents (compute_frames "
                        "must run before the bake is stored)");
  if (f.header.albedo != f.mesh.has_albedo())
    throw InternalError(std::string(who) + ": the header's albedo flag is " +
                        (f.header.albedo ? "set" : "clear") + " but the mesh " +
                        (f.mesh.has_albedo() ? "has" : "has no") + " per-vertex albedo");
  if (with_transfer && f.transfer.size() != transfer_count(f.header))
    throw InternalError(std::string(who) + ": " + std::to_string(f.transfer.size()) +
                        " transfer values, the header needs " +
                        std::to_string(transfer_count(f.header)) + " (vertices x channels x " +
                        std::to_string(f.header.rows()) + " x " + std::to_string(f.header.cols()) +
                        ")");
}

}  // namespace

// ---- Public API -------------------------------------------------------------------------------

std::uint32_t BakeHeader::rows() const {
  return transfer_rows(kind, light_order, exit_order, "BakeHeader::rows");
}

std::uint32_t BakeHeader::cols() const { return transfer_cols(light_order); }

std::uint64_t bake_payload_bytes(const BakeHeader& header) {
  const std::string problem = header_problem(header);
  if (!problem.empty()) throw InternalError("bake_payload_bytes: invalid header: " + problem);
  // No overflow: with vertices < 2^32, channels <= 3 and rows, cols <= 64^2 = 2^12 the total is
  // below 2^32 * 3 * 2^24 * 4 < 2^60.
  return kMeshBytesPerVertex * header.vertices + kBytesPerTriangle * header.triangles +
         sizeof(float) * transfer_count(header) +
         (header.albedo ? kBytesPerVector * header.vertices : 0);
}

void write_bake(const std::string& path, const BakeFile& file) {
  check_consistent("write_bake", file);
  BakeStreamWriter out(path, file);
  out.put(0, file.header.vertices, file.transfer.data());
  out.commit();
}

BakeStreamWriter::BakeStreamWriter(const std::string& path, const BakeFile& file)
    : path_(path), file_(file) {
  check_consistent("write_bake", file, false);
  const BakeHeader& h = file.header;
  if (const std::string p = mesh_problem(file.mesh); !p.empty())
    throw InternalError("write_bake: invalid mesh: " + p);
  if (const std::string p = mesh_checksum_problem(h.mesh_checksum, mesh_checksum(file.mesh));
      !p.empty())
    throw InternalError("write_bake: " + p);

  // Header section: fixed fields, strings, zero padding up to the payload alignment.
  const std::uint64_t payload_bytes = bake_payload_bytes(h);
  ByteWriter w = begin_header(kFormat);
  w.u64(payload_bytes);
  w.u64(h.seed);
  w.u64(h.mesh_checksum);
  write_bake_fields(w, h);
  for (std::uint32_t v :
       {h.rays, h.bounces, std::uint32_t{h.shadows}, up_code(h.up), std::uint32_t{h.albedo}})
    w.u32(v);
  w.string(h.material);
  w.string(h.projection);
  w.string(h.options_json);
  end_header(w);

  // The header and the mesh now; the transfer where put() places it, the albedo at commit().
  width_ = std::uint64_t{h.channels} * h.rows() * h.cols();
  out_ = std::make_unique<AtomicFile>(path);
  out_->write(w.bytes().data(), w.size());
  std::uint64_t mesh_bytes = 0;
  for (const auto& [data, size] : mesh_blocks(file.mesh, h.vertices, h.triangles)) {
    out_->write(data, size);
    mesh_crc_ = crc_update(mesh_crc_, data, size);
    mesh_bytes += size;
  }
  transfer_offset_ = w.size() + mesh_bytes;
  PRT_CHECK(payload_bytes ==
            mesh_bytes + sizeof(float) * transfer_count(h) + albedo_block(file.mesh).bytes);
}

BakeStreamWriter::~BakeStreamWriter() = default;

void BakeStreamWriter::put(std::uint64_t first, std::uint64_t count, const float* data) {
  const std::uint64_t vertices = file_.header.vertices;
  if (first > vertices || count > vertices - first)
    throw InternalError("BakeStreamWriter::put: vertices [" + std::to_string(first) + ", " +
                        std::to_string(first + count) + ") outside the mesh's " +
                        std::to_string(vertices));
  if (count == 0) return;
  const std::size_t n = count * width_;
  if (const std::string p = transfer_problem(file_.header, data, n, first * width_); !p.empty())
    throw InputError(path_, "refusing to write a bake file: " + p);
  const std::uint64_t bytes = sizeof(float) * n;
  const std::uint32_t crc = crc_update(0, data, bytes);
  std::lock_guard<std::mutex> lock(mutex_);
  out_->write_at(data, bytes, transfer_offset_ + sizeof(float) * first * width_);
  pieces_.push_back({first, count, crc});
}

void BakeStreamWriter::commit() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::sort(pieces_.begin(), pieces_.end(),
            [](const Piece& a, const Piece& b) { return a.first < b.first; });
  std::uint32_t crc = mesh_crc_;
  std::uint64_t next = 0;
  for (const Piece& p : pieces_) {
    if (p.first != next)
      throw InternalError("BakeStreamWriter::commit: the transfer's blocks " +
                          std::string(p.first > next ? "miss" : "overlap at") + " vertex " +
                          std::to_string(std::min(p.first, next)));
    crc = crc_combine(crc, p.crc, sizeof(float) * p.count * width_);
    next += p.count;
  }
  if (next != file_.header.vertices)
    throw InternalError("BakeStreamWriter::commit: the transfer's blocks end at vertex " +
                        std::to_string(next) + " of " + std::to_string(file_.header.vertices));
  const std::uint64_t end = transfer_offset_ + sizeof(float) * next * width_;
  const ConstBlock albedo = albedo_block(file_.mesh);
  out_->write_at(albedo.data, albedo.bytes, end);
  crc = crc_update(crc, albedo.data, albedo.bytes);
  ByteWriter trailer;
  trailer.u32(crc);
  out_->write_at(trailer.bytes().data(), trailer.size(), end + albedo.bytes);
  out_->commit();
}

BakeFile read_bake(const std::string& path, BakeParts parts) {
  ReadOnlyFd fd(path);
  const HeaderSection section = read_header_section(path, fd, kFormat);

  BakeFile f;
  BakeHeader& h = f.header;
  h.version = section.version;
  ByteReader r(path, section.bytes, "inconsistent .prtb header: ");
  const std::uint64_t payload_bytes = r.u64();
  h.seed = r.u64();
  h.mesh_checksum = r.u64();
  const auto [rows, cols] = read_bake_fields(r, h);
  h.rays = r.u32();
  h.bounces = r.u32();
  const std::uint32_t shadows = r.u32();
  h.up = read_up(r, h.version);
  h.albedo = read_albedo_flag(r, h.version, kFirstBakeVersionWithAlbedo);
  h.material = r.string("the material");
  h.projection = r.string("the projection");
  h.options_json = r.string("the options");
  r.padding();
  if (shadows > 1) r.fail("shadows is " + std::to_string(shadows) + ", not 0 or 1");
  h.shadows = shadows != 0;
  if (const std::string p = header_problem(h); !p.empty()) r.fail(p);
  if (const std::string p = scene_fields_problem(h.vertices, h.triangles, h.rays, h.bounces,
                                                 h.material, h.projection);
      !p.empty())
    r.fail(p);
  if (rows != h.rows() || cols != h.cols())
    r.fail("a " + std::string(to_string(h.kind)) + " bake of light order " +
           std::to_string(h.light_order) + " and exit order " + std::to_string(h.exit_order) +
           " has " + std::to_string(h.rows()) + " x " + std::to_string(h.cols()) +
           " matrices, the header says " + std::to_string(rows) + " x " + std::to_string(cols));
  if (payload_bytes != bake_payload_bytes(h))
    r.fail("payload size " + std::to_string(payload_bytes) + " disagrees with the " +
           std::to_string(bake_payload_bytes(h)) + " bytes the counts need");

  // Payload: sizes first (so that a corrupted count never allocates more than the file holds).
  check_file_size(path, kFormat, section, payload_bytes);
  if (parts == BakeParts::Header) return f;
  // A part not kept is read as null blocks of its size: checksummed, not stored.
  const bool mesh = parts != BakeParts::Transfer, transfer = parts != BakeParts::Mesh;
  Mesh& m = f.mesh;
  std::vector<Block> payload;
  if (mesh)
    payload = resize_mesh(m, h.vertices, h.triangles);
  else
    for (const ConstBlock& b : mesh_blocks(Mesh{}, h.vertices, h.triangles))
      payload.push_back({nullptr, b.bytes});
  if (transfer) f.transfer.resize(transfer_count(h));
  payload.push_back({transfer ? f.transfer.data() : nullptr, sizeof(float) * transfer_count(h)});
  payload.push_back(mesh ? resize_albedo(m, h.albedo, h.vertices)
                         : Block{nullptr, h.albedo ? kBytesPerVector * h.vertices : 0});
  read_payload(path, kFormat, fd, section, payload);

  // Values: the checksums prove the bytes are what was written, these prove it was valid.
  if (mesh) {
    if (const std::string p = mesh_problem(m); !p.empty())
      throw InputError(path, "invalid .prtb payload: " + p);
    check_mesh_checksum(path, kFormat, m, h.mesh_checksum);
  }
  if (transfer)
    if (const std::string p = transfer_problem(h, f.transfer); !p.empty())
      throw InputError(path, "invalid .prtb payload: " + p);
  return f;
}

void read_bake_mesh(const std::string& path, BakeFile& bake) {
  BakeFile meshed = read_bake(path, BakeParts::Mesh);
  if (meshed.header != bake.header)
    throw InputError(path,
                     "changed while it was read: its header is no longer the one read first "
                     "(the mesh would not be the transfer's)");
  bake.mesh = std::move(meshed.mesh);
}

std::vector<NpyArray> bake_npy_arrays(const BakeFile& file) {
  check_consistent("bake_npy_arrays", file);
  const BakeHeader& h = file.header;
  std::vector<NpyArray> arrays = mesh_npy_arrays(file.mesh, h.vertices, h.triangles);
  arrays.push_back({"transfer.npy",
                    npy::kFloat32,
                    {h.vertices, h.channels, h.rows(), h.cols()},
                    file.transfer.empty() ? nullptr : file.transfer.data()});
  if (h.albedo)
    arrays.push_back({"albedo.npy", npy::kFloat32, {h.vertices, 3}, file.mesh.albedo.front().data()});
  return arrays;
}

std::vector<NpyExport> export_npy(const BakeFile& file, const std::string& out_dir) {
  check_consistent("export_npy", file);
  return write_npy_set(out_dir, [&](const std::string& dir) {
    return write_npy_arrays(bake_npy_arrays(file), dir);
  });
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
